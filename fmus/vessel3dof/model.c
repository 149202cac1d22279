/*
 * 3-DOF surface vessel in a constant inertial current (eq. 5 of the paper):
 *
 *   eta_dot      = J(psi) nu_r + nu_c
 *   M nu_r_dot   = tau - C(nu_r) nu_r + Phi(nu_r) phi
 *
 * with M = diag(m_u, m_v, I_r), C = [[0, -m_v r, 0], [m_u r, 0, 0], [0, 0, 0]] and
 * the hydrodynamic regressor Phi written out row by row below.
 */
#include <math.h>

#include "model.h"

/* The model is only meant for speeds a surface vessel can reach; beyond them the
 * quadratic damping terms make an explicit integrator blow up silently, so stop
 * loudly instead and name the culprit. */
static bool check_validity(const ModelData *d, Instance *log)
{
    static const size_t state_slots[] = {R_x, R_y, R_psi, R_u_r, R_v_r, R_r};
    static const char *state_names[] = {"x", "y", "psi", "u_r", "v_r", "r"};
    for (size_t i = 0; i < sizeof state_slots / sizeof state_slots[0]; i++) {
        if (!isfinite(d->real[state_slots[i]])) {
            fmu_log_error(log, "state %s = %g is not finite at t = %.15g s",
                          state_names[i], d->real[state_slots[i]], d->time);
            return false;
        }
    }
    const double limit = d->real[R_max_speed];
    if (fabs(d->real[R_u_r]) > limit) {
        fmu_log_error(log, "u_r = %.15g m/s exceeds the validity limit max_speed = %g m/s at t = %.15g s",
                      d->real[R_u_r], limit, d->time);
        return false;
    }
    if (fabs(d->real[R_v_r]) > limit) {
        fmu_log_error(log, "v_r = %.15g m/s exceeds the validity limit max_speed = %g m/s at t = %.15g s",
                      d->real[R_v_r], limit, d->time);
        return false;
    }
    return true;
}

bool model_evaluate(ModelData *d, Instance *log)
{
    if (!check_validity(d, log)) {
        return false;
    }
    double *v = d->real;
    const double psi = v[R_psi], u_r = v[R_u_r], v_r = v[R_v_r], r = v[R_r];
    const double c = cos(psi), s = sin(psi);
    const double u_c = v[R_u_c], v_c = v[R_v_c];

    /* Kinematics: the current is inertial, so it adds to the rotated relative velocity. */
    v[R_der_x] = c * u_r - s * v_r + u_c;
    v[R_der_y] = s * u_r + c * v_r + v_c;
    v[R_der_psi] = r;

    /* Kinetics: tau - C(nu_r) nu_r + Phi(nu_r) phi, divided by the diagonal of M. */
    const double surge = v[R_tau_u] + v[R_m_v] * r * v_r
                       + v[R_X_u] * u_r + v[R_X_uu] * fabs(u_r) * u_r;
    const double sway = v[R_tau_v] - v[R_m_u] * r * u_r
                      + v[R_Y_uv] * u_r * v_r + v[R_Y_ur] * u_r * r;
    const double yaw = v[R_tau_r] + v[R_N_r] * r + v[R_N_rr] * fabs(r) * r;
    v[R_der_u_r] = surge / v[R_m_u];
    v[R_der_v_r] = sway / v[R_m_v];
    v[R_der_r] = yaw / v[R_I_r];

    /* Absolute body-frame velocity nu = nu_r + J(psi)^T nu_c, what a log sensor would show. */
    v[R_u] = u_r + c * u_c + s * v_c;
    v[R_v] = v_r - s * u_c + c * v_c;
    return true;
}

void model_event_indicators(const ModelData *d, double indicators[])
{
    (void)d;
    (void)indicators; /* the vessel has no discontinuities */
}

bool model_exit_initialization(ModelData *d, Instance *log)
{
    return check_validity(d, log);
}

bool model_event_update(ModelData *d, EventInfo *info, Instance *log)
{
    (void)d;
    (void)log;
    *info = (EventInfo){0};
    return true;
}
