/*
 * Bouncing ball: free fall, a state event at every impact (event indicator z = h,
 * falling through zero) and a time event at t_catch, after which the ball is held.
 * It exists to exercise an importer's event handling, not to model anything.
 */
#include <math.h>

#include "model.h"

bool model_evaluate(ModelData *d, Instance *log)
{
    (void)log;
    double *v = d->real;
    const bool caught = d->integer[I_caught] != 0;
    v[R_der_h] = caught ? 0.0 : v[R_v];
    v[R_der_v] = caught ? 0.0 : -v[R_g];
    return true;
}

void model_event_indicators(const ModelData *d, double indicators[])
{
    indicators[0] = d->real[R_h];
}

bool model_exit_initialization(ModelData *d, Instance *log)
{
    (void)log;
    d->integer[I_bounces] = 0;
    d->integer[I_caught] = 0;
    return true;
}

bool model_event_update(ModelData *d, EventInfo *info, Instance *log)
{
    double *v = d->real;
    *info = (EventInfo){0};

    /* The time event first: once caught, the ball can no longer bounce. */
    if (!d->integer[I_caught] && d->time >= v[R_t_catch]) {
        d->integer[I_caught] = 1;
        v[R_v] = 0.0;
        info->values_of_continuous_states_changed = true;
        fmu_log_event(log, "ball caught at t = %.15g s, h = %g m", d->time, v[R_h]);
    }
    /* Only a falling ball bounces; one that left the floor with v >= 0 is rising. */
    if (!d->integer[I_caught] && v[R_h] <= 0.0 && v[R_v] < 0.0) {
        v[R_h] = 0.0;
        v[R_v] = -v[R_e] * v[R_v];
        d->integer[I_bounces] += 1;
        info->values_of_continuous_states_changed = true;
        fmu_log_event(log, "bounce %d at t = %.15g s, rebound speed %g m/s", (int)d->integer[I_bounces], d->time, v[R_v]);
    }
    /* After this pass h >= 0 or the ball is rising or held, so no further iteration is needed. */
    info->discrete_states_need_update = false;
    info->next_event_time_defined = !d->integer[I_caught];
    info->next_event_time = v[R_t_catch];
    return true;
}
