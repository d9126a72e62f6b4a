/*
 * controller/controller.py EstimateScaleController, controller/estimator.py (psi, IntegratorChainEstimator) and
 * controller/parameters.py controller_params in C (controller.h), operation for operation.
 *
 * At each communication point t_k = t_start + k h: q''_k = (q'_k - q'_{k-1}) / h; tau_lin = M_R(q) q'' + D_R(q, q')
 * with the nominal arm (eq. 7); in E/S mode, in each cycle of N_T steps, estimation over steps 0 .. N_T0 - 1
 * (F_R = F_hat = -sum K_i eta^(i), eqs. 11, 27), amplification over the others (F_R = Psi F_hat_H, eqs. 27, 31);
 * tau = tau_lin + J^T F_R.  delay_steps D^ > 0: the window integrates from step D^ + 1 on, and each sample gets the
 * acceleration its forces in flight will produce, (F_{k-1} - F_{k-1-D^}) / M_min (docs/design.md, "Host delay").
 * The window's samples 0 .. D^ apply -K_0 eta (first_sample skip) or -K_0 eta - K_1 x'' with their stale x''
 * (first_sample stale), the chain frozen.
 *
 * Step numbers.  Python's round((t - t_start) / h) is an exact integer of any size, N_T and N_T0 too (each is the
 * integer value of a double, which a double holds exactly); `round(x) % N_T` is floor-modulo.  The twin keeps
 * them as doubles and takes the modulo with fmod, which is exact; the negative remainder (t before t_start) is
 * moved into [0, N_T) in 64-bit integers, exactly, for N_T < 2^62 steps.  Beyond 2^62 steps per cycle (T / h
 * > 4.6e18, never on the step grid of a real run) a negative remainder is moved in doubles, rounded to the
 * nearest double: the phase there may differ from Python's for t < t_start.  Everything else is exact at any
 * size.
 */
#include "controller.h"

#include <math.h>

#include "validation.h"

#define SINGULARITY_TOLERANCE 1e-6   /* plant/arm.py: |sin(theta2 - theta1)| below it is a singular J */
#define ESTIMATE_BOUND_FACTOR 10.0   /* controller.py: |F_hat| beyond this many times F_H_max is a fault */
#define TWO_TO_62 4611686018427387904.0

/* estimator.py psi: Psi = (Phi T + T0) / (T - T0) of eq. 31 */
static double psi(double T, double T0, double Phi)
{
    return (Phi * T + T0) / (T - T0);
}

cm_fault cm_controller_params_check(const cm_controller_params *v, cm_message *why)
{
    char r[40];
    double n_T, n_T0;
    /* controller_params: p first, then make_arm (ArmParams: check_arm), then ControllerParams.__post_init__ */
    cm_fault f = cm_require_integer("p", v->p, 1, CM_MAX_P, why);
    if (f == CM_OK) {
        f = cm_check_arm(v->l1, v->l2, v->m1, v->m2, v->J1, v->J2, "", why);
    }
    if (f != CM_OK) {
        return f;
    }
    if (v->mode != CM_MODE_BASELINE && v->mode != CM_MODE_ES) {
        return cm_parameter_error(why, "mode", cm_repr_int(r, sizeof r, v->mode),
                                  "0 (compensation only) or 1 (estimate/scale)");
    }
    f = cm_require_integer("delay_steps", v->delay_steps, 0, CM_MAX_DELAY_STEPS, why);
    if (f == CM_OK) {
        f = cm_check_schedule(v->T, v->T0, v->Phi, v->h, &n_T, &n_T0, why);
    }
    if (f != CM_OK) {
        return f;
    }
    if (v->delay_steps >= n_T0) {
        /* n_T0 <= delay_steps <= 4 here: printed as the integer it is */
        return cm_parameter_error(why, "delay_steps", cm_repr_int(r, sizeof r, v->delay_steps),
                                  "< T0 / h = %lld (the window must keep samples to integrate)", (long long)n_T0);
    }
    f = cm_check_gains(v->K, v->p, v->M_min, v->M_max, why);
    if (f == CM_OK) {
        f = cm_require_positive("F_H_max", v->F_H_max, why);
    }
    if (f == CM_OK) {
        f = cm_require_integer("first_sample", v->first_sample, 0, 1, why);
    }
    return f;
}

/* EstimateScaleController.retune's body, for parameters already checked */
static void bind_constants(cm_controller *c, const cm_controller_params *v)
{
    double n_T = 0.0, n_T0 = 0.0;
    cm_check_schedule(v->T, v->T0, v->Phi, v->h, &n_T, &n_T0, NULL); /* checked: only N_T, N_T0 wanted */
    c->params = *v;
    c->psi = psi(v->T, v->T0, v->Phi);
    c->f_bound = ESTIMATE_BOUND_FACTOR * v->F_H_max;                       /* ControllerParams.estimate_bound */
    c->tau_bound = c->f_bound * (1.0 + c->psi) * (v->l1 + v->l2);         /* ControllerParams.torque_bound */
    /* arm_constants (eq. 32): M11 = J1 + m1 l1^2 / 4 + m2 l1^2, M22 = J2 + m2 l2^2 / 4, k = m2 l1 l2 / 2 */
    c->l1 = v->l1;
    c->l2 = v->l2;
    c->m11 = v->J1 + 0.25 * v->m1 * v->l1 * v->l1 + v->m2 * v->l1 * v->l1;
    c->m22 = v->J2 + 0.25 * v->m2 * v->l2 * v->l2;
    c->k = 0.5 * v->m2 * v->l1 * v->l2;
    c->h = v->h;
    c->baseline = v->mode == CM_MODE_BASELINE;
    c->n_T = n_T;
    c->n_T0 = n_T0;
    c->D = v->delay_steps;
    c->M_min = v->M_min;
    c->stale = v->first_sample == CM_FIRST_SAMPLE_STALE;
}

cm_fault cm_controller_init(cm_controller *c, const cm_controller_params *v, double t_start, cm_message *why)
{
    cm_fault f = cm_controller_params_check(v, why);
    if (f != CM_OK) {
        return f;
    }
    /* the estimators: IntegratorChainEstimator(params.gains, params.h) per axis */
    c->p = v->p;
    for (int i = 0; i <= CM_MAX_P; i++) {
        c->gains[i] = i <= v->p ? v->K[i] : 0.0;
    }
    c->est_h = v->h;
    c->t_start = t_start;
    bind_constants(c, v);
    cm_controller_reset(c);
    return CM_OK;
}

cm_fault cm_controller_retune(cm_controller *c, const cm_controller_params *v, cm_message *why)
{
    cm_fault f = cm_controller_params_check(v, why);
    if (f == CM_OK) {
        bind_constants(c, v);
    }
    return f;
}

void cm_controller_reset(cm_controller *c)
{
    for (int i = 0; i < CM_MAX_P; i++) {
        c->eta_x[i] = 0.0;
        c->eta_y[i] = 0.0;
    }
    c->has_prev = 0;
    c->prev_dq1 = 0.0;
    c->prev_dq2 = 0.0;
    c->hold_x = 0.0;
    c->hold_y = 0.0;
    c->n_sent = c->params.delay_steps + 1; /* F_R commanded at steps k-1-D^ .. k-1 */
    for (int i = 0; i <= CM_MAX_DELAY_STEPS; i++) {
        c->sent_x[i] = 0.0;
        c->sent_y[i] = 0.0;
    }
}

/* IntegratorChainEstimator.update: integrate eta^(p) = top over one step (top down, each integrator taking its
 * input's newest value, eta^(i)_k = eta^(i)_{k-1} + h eta^(i+1)_k); returns F_hat of eq. 11 */
static double update(double *eta, const double *K, int p, double h, double top)
{
    double higher = top;
    double force = -K[p] * top;
    for (int i = p - 1; i >= 0; i--) {
        higher = eta[i] + h * higher;
        eta[i] = higher;
        force -= K[i] * higher;
    }
    return force;
}

/* IntegratorChainEstimator.force_frozen: F_hat of eq. 11 with the chain frozen and eta^(p) taken as 0 */
static double force_frozen(const double *eta, const double *K, int p)
{
    double total = 0.0;
    for (int i = 0; i < p; i++) { /* K_0 .. K_{p-1} */
        total += K[i] * eta[i];
    }
    return -total;
}

/* IntegratorChainEstimator.force_stale: F_hat of eq. 11 with the chain frozen and eta^(p) = top (not integrated) */
static double force_stale(const double *eta, const double *K, int p, double top)
{
    double total = 0.0;
    for (int i = 0; i < p; i++) { /* K_0 .. K_{p-1} */
        total += K[i] * eta[i];
    }
    return -K[p] * top - total;
}

/* check_regular (plant/arm.py): J(q) singular when |sin(theta2 - theta1)| < SINGULARITY_TOLERANCE */
static cm_fault check_regular(const cm_controller *c, double th1, double th2, cm_message *why)
{
    double d = th2 - th1;
    double sd = sin(d);
    if (isnan(sd) && !isnan(d)) { /* an infinite difference: math.sin raises ValueError */
        return cm_fail(why, CM_FAULT_FAILED, "math domain error");
    }
    if (fabs(sd) < SINGULARITY_TOLERANCE) {
        double l1 = c->params.l1, l2 = c->params.l2;
        double det = l1 * l2 * sin(d);
        char r1[40], r2[40], g1[40], g2[40];
        return cm_fail(why, CM_FAULT_DIVERGED,
                       "Jacobian J(q) is singular at theta1 = %s rad, theta2 = %s rad (|det J| = %s m^2 < %s; the arm "
                       "is stretched or folded, Assumption 1)",
                       cm_repr(r1, sizeof r1, th1), cm_repr(r2, sizeof r2, th2), cm_format_g(g1, sizeof g1, fabs(det), 3),
                       cm_format_g(g2, sizeof g2, SINGULARITY_TOLERANCE * l1 * l2, 3));
    }
    return CM_OK;
}

/* _check_inputs */
static cm_fault check_inputs(double t, double q1, double q2, double dq1, double dq2, cm_message *why)
{
    if (!(isfinite(q1) && isfinite(q2) && isfinite(dq1) && isfinite(dq2))) {
        char rt[40], r1[40], r2[40], r3[40], r4[40];
        return cm_fail(why, CM_FAULT_INPUT, "non-finite input at t = %s s: q = (%s, %s), dq = (%s, %s)",
                       cm_repr(rt, sizeof rt, t), cm_repr(r1, sizeof r1, q1), cm_repr(r2, sizeof r2, q2),
                       cm_repr(r3, sizeof r3, dq1), cm_repr(r4, sizeof r4, dq2));
    }
    return CM_OK;
}

/* _check_torque */
static cm_fault check_torque(const cm_controller *c, double t, double tau1, double tau2, cm_message *why)
{
    double bound = c->tau_bound;
    if (!(-bound <= tau1 && tau1 <= bound && -bound <= tau2 && tau2 <= bound)) { /* NaN fails too */
        int first = !(-bound <= tau1 && tau1 <= bound);
        char v[40], rt[40], b[40];
        return cm_fail(why, CM_FAULT_DIVERGED,
                       "torque %s = %s N.m at t = %s s is beyond the bound %s N.m = 10 F_H_max (1 + Psi)(l1 + l2) "
                       "(controller diverged)",
                       first ? "tau1" : "tau2", cm_format_g(v, sizeof v, first ? tau1 : tau2, 6),
                       cm_repr(rt, sizeof rt, t), cm_format_g(b, sizeof b, bound, 6));
    }
    return CM_OK;
}

/* Where the step falls in its cycle, i = round((t - t_start) / h) % N_T (floor-modulo), told as the three tests the
 * step makes of it: i <= N_T0, i > D^, i < N_T0.  Exact (see the top of this file) but for t < t_start with
 * N_T >= 2^62.  CM_FAULT_FAILED where Python's round() cannot make an integer of a NaN or an infinity. */
static cm_fault cycle_place(const cm_controller *c, double t, int *in_window, int *integrate, int *estimating,
                            cm_message *why)
{
    double ratio = (t - c->t_start) / c->h;
    if (isnan(ratio)) {
        return cm_fail(why, CM_FAULT_FAILED, "cannot convert float NaN to integer");
    }
    if (isinf(ratio)) {
        return cm_fail(why, CM_FAULT_FAILED, "cannot convert float infinity to integer");
    }
    double k = cm_round_half_even(ratio);
    double n_T = c->n_T, n_T0 = c->n_T0;
    double rem = fmod(k, n_T); /* exact, the sign of k */
    if (rem >= 0.0) {
        *in_window = rem <= n_T0;
        *integrate = rem > (double)c->D;
        *estimating = rem < n_T0;
    } else if (n_T < TWO_TO_62) { /* floor-modulo: rem + N_T, in 64-bit integers */
        long long i = (long long)rem + (long long)n_T, i0 = (long long)n_T0;
        *in_window = i <= i0;
        *integrate = i > c->D;
        *estimating = i < i0;
    } else { /* beyond 2^62 steps per cycle: rem + N_T rounded to a double */
        double i = rem + n_T;
        *in_window = i <= n_T0;
        *integrate = i > (double)c->D;
        *estimating = i < n_T0;
    }
    return CM_OK;
}

cm_fault cm_controller_step(cm_controller *c, double t, double q1, double q2, double dq1, double dq2, double out[7],
                            cm_message *why)
{
    const double l1 = c->l1, l2 = c->l2, m11 = c->m11, m22 = c->m22, k = c->k, h = c->h;
    const int D = c->D, p = c->p;
    const double M_min = c->M_min, K0 = c->gains[0], K1 = c->gains[1];
    const double psi_ = c->psi, f_bound = c->f_bound, tau_bound = c->tau_bound;
    cm_fault f;
    if (!isfinite(q1 + q2 + dq1 + dq2)) { /* a NaN or an infinity in any of them (or a huge sum) */
        f = check_inputs(t, q1, q2, dq1, dq2, why);
        if (f != CM_OK) {
            return f;
        }
    }
    double a1, a2;
    if (!c->has_prev) {
        a1 = a2 = 0.0;
    } else { /* q''_k = (q'_k - q'_{k-1}) / h */
        a1 = (dq1 - c->prev_dq1) / h;
        a2 = (dq2 - c->prev_dq2) / h;
    }
    c->has_prev = 1;
    c->prev_dq1 = dq1;
    c->prev_dq2 = dq2;
    /* the nominal arm at the sampled pose: sd, cd = sin, cos(theta2 - theta1); J of eq. 35 */
    double s1 = sin(q1), c1 = cos(q1), s2 = sin(q2), c2 = cos(q2);
    double sd = s2 * c1 - c2 * s1, cd = c2 * c1 + s2 * s1;
    if (-SINGULARITY_TOLERANCE < sd && sd < SINGULARITY_TOLERANCE) { /* det J = l1 l2 sd */
        f = check_regular(c, q1, q2, why); /* fails with the full message */
        if (f != CM_OK) {
            return f;
        }
    }
    double j11 = -l1 * s1, j12 = -l2 * s2, j21 = l1 * c1, j22 = l2 * c2;
    /* C_lin (eq. 7): tau_lin = M_R q'' + D_R, M_R = [[M11, k cd], [k cd, M22]], D_R = k sd (-theta2'^2, theta1'^2) */
    double m12 = k * cd, ks = k * sd, w1s = dq1 * dq1, w2s = dq2 * dq2;
    double tau1 = m11 * a1 + m12 * a2 - ks * w2s;
    double tau2 = m12 * a1 + m22 * a2 + ks * w1s;
    if (c->baseline) {
        if (!(-tau_bound <= tau1 && tau1 <= tau_bound && -tau_bound <= tau2 && tau2 <= tau_bound)) {
            f = check_torque(c, t, tau1, tau2, why);
            if (f != CM_OK) {
                return f;
            }
        }
        out[0] = tau1;
        out[1] = tau2;
        out[2] = out[3] = out[4] = out[5] = out[6] = 0.0;
        return CM_OK;
    }
    int in_window = 0, integrate = 0, estimating = 0;
    f = cycle_place(c, t, &in_window, &integrate, &estimating, why); /* the step's place in its cycle */
    if (f != CM_OK) {
        return f;
    }
    double fx, fy, frx = 0.0, fry = 0.0, fhx, fhy;
    int phase;
    if (in_window) {
        double ax = 0.0, ay = 0.0;
        if (integrate || c->stale) {
            /* eta^(p) := J^{-T} P_M = the load's acceleration x'' = J q'' + J' q' (eq. 34), with the acceleration
             * still to come from the forces in flight (zero for D^ = 0). */
            ax = j11 * a1 + j12 * a2 - j21 * w1s - j22 * w2s;
            ay = j21 * a1 + j22 * a2 + j11 * w1s + j12 * w2s;
            if (D) {
                ax += (c->sent_x[c->n_sent - 1] - c->sent_x[0]) / M_min;
                ay += (c->sent_y[c->n_sent - 1] - c->sent_y[0]) / M_min;
            }
        }
        if (integrate) {
            /* This sample shows the force commanded D^ + 1 steps ago, an estimation force: integrate it. */
            if (p != 1) { /* p > 1: the chains of eqs. 11-13 */
                fx = update(c->eta_x, c->gains, p, c->est_h, ax);
                fy = update(c->eta_y, c->gains, p, c->est_h, ay);
            } else { /* p = 1 (the paper's), written out: eta_k = eta_{k-1} + h eta'_k, F_hat = -K_1 eta' - K_0 eta */
                double ex = c->eta_x[0] + h * ax, ey = c->eta_y[0] + h * ay;
                c->eta_x[0] = ex;
                c->eta_y[0] = ey;
                fx = -K1 * ax - K0 * ex;
                fy = -K1 * ay - K0 * ey;
            }
        } else if (c->stale) { /* window start, first_sample = stale: eq. 11 with the stale x'', the chain frozen */
            if (p != 1) {
                fx = force_stale(c->eta_x, c->gains, p, ax);
                fy = force_stale(c->eta_y, c->gains, p, ay);
            } else {
                fx = -K1 * ax - K0 * c->eta_x[0];
                fy = -K1 * ay - K0 * c->eta_y[0];
            }
        } else { /* window start: the samples still show the amplification force; the chain stays frozen */
            fx = force_frozen(c->eta_x, c->gains, p);
            fy = force_frozen(c->eta_y, c->gains, p);
        }
        if (estimating) { /* estimation (eq. 27): F_R = F_hat of eq. 11 */
            frx = fx;
            fry = fy;
            fhx = K0 * c->eta_x[0]; /* F_hat_H = K_0 eta (the estimator's estimate) */
            fhy = K0 * c->eta_y[0];
            phase = 0;
        } else { /* the window's last sample is in: hold F_hat_H = K_0 eta for the amplification */
            fhx = K0 * c->eta_x[0];
            fhy = K0 * c->eta_y[0];
            c->hold_x = fhx;
            c->hold_y = fhy;
            phase = 1;
        }
    } else {
        fhx = c->hold_x;
        fhy = c->hold_y;
        phase = 1;
    }
    if (phase) { /* amplification (eqs. 27, 31): F_R = Psi F_hat_H */
        frx = psi_ * fhx;
        fry = psi_ * fhy;
    }
    if (D) { /* sent.append(F_R); del sent[0] */
        for (int i = 0; i + 1 < c->n_sent; i++) {
            c->sent_x[i] = c->sent_x[i + 1];
            c->sent_y[i] = c->sent_y[i + 1];
        }
        c->sent_x[c->n_sent - 1] = frx;
        c->sent_y[c->n_sent - 1] = fry;
    }
    /* tau = tau_lin + J^T F_R */
    tau1 += j11 * frx + j21 * fry;
    tau2 += j12 * frx + j22 * fry;
    if (!(-f_bound <= fhx && fhx <= f_bound && -f_bound <= fhy && fhy <= f_bound)) {
        int first = !(-f_bound <= fhx && fhx <= f_bound);
        char v[40], rt[40], b[40];
        return cm_fail(why, CM_FAULT_DIVERGED,
                       "estimate %s = %s N at t = %s s is beyond the bound %s N = 10 F_H_max (estimator diverged)",
                       first ? "F_hat_x" : "F_hat_y", cm_format_g(v, sizeof v, first ? fhx : fhy, 6),
                       cm_repr(rt, sizeof rt, t), cm_format_g(b, sizeof b, f_bound, 6));
    }
    if (!(-tau_bound <= tau1 && tau1 <= tau_bound && -tau_bound <= tau2 && tau2 <= tau_bound)) { /* NaN fails too */
        f = check_torque(c, t, tau1, tau2, why);
        if (f != CM_OK) {
            return f;
        }
    }
    out[0] = tau1;
    out[1] = tau2;
    out[2] = fhx;
    out[3] = fhy;
    out[4] = frx;
    out[5] = fry;
    out[6] = (double)phase;
    return CM_OK;
}
