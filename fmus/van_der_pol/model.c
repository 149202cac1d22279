/*
 * Van der Pol oscillator, x0'' - mu (1 - x0^2) x0' + x0 = 0, as the first-order system
 *
 *   der(x0) = x1
 *   der(x1) = mu (1 - x0^2) x1 - x0
 *
 * Smooth and event-free, so an integrator's accuracy can be measured against a tight
 * reference solution; for large mu it is stiff and explicit methods blow up.
 * The expressions are written in the order Python evaluates the same formulas, so a
 * Python reimplementation gives the same bits.
 */
#include "model.h"

bool model_evaluate(ModelData *d, Instance *log)
{
    (void)log;
    double *v = d->real;
    const double x0 = v[R_x0], x1 = v[R_x1];
    v[R_der_x0] = x1;
    v[R_der_x1] = v[R_mu] * (1.0 - x0 * x0) * x1 - x0;
    return true;
}

void model_event_indicators(const ModelData *d, double indicators[])
{
    (void)d;
    (void)indicators; /* no discontinuities */
}

bool model_exit_initialization(ModelData *d, Instance *log)
{
    (void)d;
    (void)log;
    return true;
}

bool model_event_update(ModelData *d, EventInfo *info, Instance *log)
{
    (void)d;
    (void)log;
    *info = (EventInfo){0};
    return true;
}
