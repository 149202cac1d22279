/*
 * Staircase: dx/dt = level + u_held + v, where level steps through level_0 .. level_3 at the
 * time events t = step_time, 2 step_time, 3 step_time (announced as nextEventTime) and
 * u_held is the discrete input u as taken at the last event; v is a continuous input. With
 * inputs held over macro steps x is piecewise linear, so its exact value is a sum of slopes
 * times durations. The FMU exists to exercise an importer:
 * time events that fall next to macro-step ends, and a discrete input, which FMI allows to
 * change in Event Mode only. Like strict FMUs of other tools, it fails the next evaluation
 * in Continuous-Time Mode if u was changed there.
 */
#include "instance.h" /* the mode: to catch a discrete input changed outside Event Mode */

static double level_of(const ModelData *d, int stage)
{
    switch (stage) {
    case 0: return d->real[R_level_0];
    case 1: return d->real[R_level_1];
    case 2: return d->real[R_level_2];
    default: return d->real[R_level_3];
    }
}

/* The stage at the model's time, never going back: events at k step_time, k = 1, 2, 3. */
static void take_events(ModelData *d)
{
    while (d->integer[I_stage] < 3 && d->time >= (d->integer[I_stage] + 1) * d->real[R_step_time]) {
        d->integer[I_stage] += 1;
    }
    d->real[R_level] = level_of(d, d->integer[I_stage]);
    d->real[R_u_held] = d->real[R_u];
}

bool model_evaluate(ModelData *d, Instance *instance)
{
    double *v = d->real;
    if (instance->mode == MODE_CONTINUOUS_TIME && !(v[R_u] == v[R_u_held])) {
        fmu_log_error(instance,
                      "discrete input u was set to %g in Continuous-Time Mode (held value %g) at t = %.15g s: "
                      "a discrete input may change in Event Mode only",
                      v[R_u], v[R_u_held], d->time);
        return false;
    }
    v[R_der_x] = v[R_level] + v[R_u_held] + v[R_v];
    return true;
}

void model_event_indicators(const ModelData *d, double indicators[])
{
    (void)d;
    (void)indicators; /* time events only */
}

bool model_exit_initialization(ModelData *d, Instance *log)
{
    (void)log;
    d->integer[I_stage] = 0;
    take_events(d);
    return true;
}

bool model_event_update(ModelData *d, EventInfo *info, Instance *log)
{
    const int before = d->integer[I_stage];
    const double u_before = d->real[R_u_held];
    *info = (EventInfo){0};
    take_events(d);
    if (d->integer[I_stage] != before) {
        fmu_log_event(log, "stair %d at t = %.15g s: level %g", (int)d->integer[I_stage], d->time, d->real[R_level]);
    }
    if (d->real[R_u_held] != u_before) {
        fmu_log_event(log, "input u taken at t = %.15g s: %g", d->time, d->real[R_u_held]);
    }
    info->next_event_time_defined = d->integer[I_stage] < 3;
    info->next_event_time = (d->integer[I_stage] + 1) * d->real[R_step_time];
    return true;
}
