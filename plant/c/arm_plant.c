/*
 * plant/integrator.py ArmPlant, plant/mass_laws.py's laws and plant/parameters.py make_plant in C
 * (arm_plant.h), operation for operation.
 *
 * Each RK4 stage solves eq. 6 with P_M = J^T (J q'' + J' q') moved to the left:
 *
 *     A(q, m) q'' = b,   A = [[M11 + m l1^2, k_m cd], [k_m cd, M22 + m l2^2]],
 *     b = tau + J^T F_H + k_m sd (theta2'^2, -theta1'^2),   k_m = k + m l1 l2,
 *
 * sd, cd = sin, cos(theta2 - theta1), M11, M22, k of eq. 32.  C's libm does not raise: where Python's math.sin,
 * math.cos, math.exp or a float division raises (ValueError "math domain error", OverflowError "math range error",
 * ZeroDivisionError "float division by zero"), the helpers below say so at the same place, and the step turns it
 * into PlantDiverged's message as Python does.
 */
#include "arm_plant.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>

#include "validation.h"

/* Python's exceptions of math.sin/cos/exp and float division, by the text of their str() */
typedef enum { PY_OK = 0, PY_DOMAIN, PY_RANGE, PY_ZERO_DIVISION } py_error;

static const char *py_error_text(py_error e)
{
    switch (e) {
    case PY_DOMAIN:
        return "math domain error";
    case PY_RANGE:
        return "math range error";
    case PY_ZERO_DIVISION:
        return "float division by zero";
    default:
        return "";
    }
}

/* math.sin: a NaN out of a non-NaN (an infinity) is ValueError("math domain error"); the first error sticks */
static double py_sin(double x, py_error *err)
{
    double r = sin(x);
    if (isnan(r) && !isnan(x) && *err == PY_OK) {
        *err = PY_DOMAIN;
    }
    return r;
}

static double py_cos(double x, py_error *err)
{
    double r = cos(x);
    if (isnan(r) && !isnan(x) && *err == PY_OK) {
        *err = PY_DOMAIN;
    }
    return r;
}

/* math.exp: an infinity out of a finite x is OverflowError("math range error") */
static double py_exp(double x, py_error *err)
{
    double r = exp(x);
    if (isinf(r) && isfinite(x) && *err == PY_OK) {
        *err = PY_RANGE;
    }
    return r;
}

/* a / b for floats: b == 0 is ZeroDivisionError("float division by zero") */
static double py_div(double a, double b, py_error *err)
{
    if (b == 0.0) {
        if (*err == PY_OK) {
            *err = PY_ZERO_DIVISION;
        }
        return NAN;
    }
    return a / b;
}

/* SquareWaveMass.function(): m_a before m_start and while the fractional part of (t - m_start) / m_period is
 * < 0.5, else m_b [kg].  Python's x % 1.0 is fmod(x, 1.0) for x >= 0 (and a NaN for an infinite or NaN x: m_b). */
static double square_mass(const cm_arm_plant *p, double t)
{
    if (t < p->m_start) {
        return p->m_a;
    }
    return fmod((t - p->m_start) / p->m_period, 1.0) < 0.5 ? p->m_a : p->m_b;
}

/* PiecewiseLinearMass.__call__: linear between the breakpoints, constant beyond the ends (a NaN t: the last) */
static double table_mass(const cm_arm_plant *p, double t)
{
    const double *ts = p->m_t, *ms = p->m_m;
    const int n = p->m_points;
    if (t <= ts[0]) {
        return ms[0];
    }
    if (!(t < ts[n - 1])) {
        return ms[n - 1];
    }
    int i = 1; /* bisect.bisect_right: the first breakpoint after t */
    while (!(t < ts[i])) {
        i++;
    }
    double t0 = ts[i - 1], t1 = ts[i];
    return ms[i - 1] + (ms[i] - ms[i - 1]) * (t - t0) / (t1 - t0);
}

/* the law's function: ExponentialMass.function() m(t) = m_final + m_delta exp(-t / m_tau) [kg] (m_delta == 0:
 * m_final), or the square wave's, or the table's */
static double mass_function(const cm_arm_plant *p, double t, py_error *err)
{
    if (p->m_law == CM_MASS_SQUARE) {
        return square_mass(p, t);
    }
    if (p->m_law == CM_MASS_TABLE) {
        return table_mass(p, t);
    }
    if (p->m_delta == 0.0) {
        return p->m_final;
    }
    return p->m_final + p->m_delta * py_exp(-t / p->m_tau, err);
}

/* ExponentialMass.__init__ */
static cm_fault exponential_mass(double m_final, double m_delta, double m_tau, cm_message *why)
{
    cm_fault f = cm_require_positive("m_final", m_final, why);
    if (f == CM_OK) {
        f = cm_require_finite("m_delta", m_delta, why);
    }
    if (f == CM_OK) {
        f = cm_require_positive("m_tau", m_tau, why);
    }
    if (f == CM_OK && m_final + (m_delta < 0.0 ? m_delta : 0.0) <= 0.0) { /* m_final + min(m_delta, 0.0) */
        char r[40], b[40];
        f = cm_parameter_error(why, "m_delta", cm_repr(r, sizeof r, m_delta), "> -m_final = %s (mass stays positive)",
                               cm_repr(b, sizeof b, -m_final));
    }
    return f;
}

/* mass_law_of's checks after the exponential's: m_law, SquareWaveMass, the table's breakpoints */
static cm_fault other_mass_laws(const cm_plant_params *v, cm_message *why)
{
    cm_fault f = cm_require_integer("m_law", v->m_law, 0, 2, why);
    if (f == CM_OK) {
        f = cm_require_positive("m_a", v->m_a, why);
    }
    if (f == CM_OK) {
        f = cm_require_positive("m_b", v->m_b, why);
    }
    if (f == CM_OK) {
        f = cm_require_positive("m_period", v->m_period, why);
    }
    if (f == CM_OK) {
        f = cm_require_finite("m_start", v->m_start, why);
    }
    if (f == CM_OK) {
        f = cm_require_integer("m_points", v->m_points, 1, CM_MAX_MASS_POINTS, why);
    }
    for (int k = 0; f == CM_OK && k < CM_MAX_MASS_POINTS; k++) {
        char t_name[12], m_name[12];
        snprintf(t_name, sizeof t_name, "m_t%d", k);
        snprintf(m_name, sizeof m_name, "m_m%d", k);
        f = cm_require_nonnegative(t_name, v->m_t[k], why);
        if (f == CM_OK) {
            f = cm_require_positive(m_name, v->m_m[k], why);
        }
        if (f == CM_OK && 0 < k && k < v->m_points && !(v->m_t[k] > v->m_t[k - 1])) {
            char r[40], b[40];
            f = cm_parameter_error(why, t_name, cm_repr(r, sizeof r, v->m_t[k]),
                                   "> m_t%d = %s (strictly increasing times)", k - 1,
                                   cm_repr(b, sizeof b, v->m_t[k - 1]));
        }
    }
    return f;
}

cm_fault cm_arm_plant_init(cm_arm_plant *p, const cm_plant_params *v, cm_message *why)
{
    /* make_plant: ArmParams(...) checks the arm, then ExponentialMass, then ArmPlant its substeps and q0 */
    cm_fault f = cm_check_arm(v->l1, v->l2, v->m1, v->m2, v->J1, v->J2, "", why);
    if (f == CM_OK) {
        f = exponential_mass(v->m_final, v->m_delta, v->m_tau, why);
    }
    if (f == CM_OK) {
        f = other_mass_laws(v, why);
    }
    if (f == CM_OK) {
        f = cm_require_integer("substeps", v->substeps, 1, CM_MAX_SUBSTEPS, why);
    }
    if (f == CM_OK) {
        f = cm_require_finite("q1_0", v->q1_0, why);
    }
    if (f == CM_OK) {
        f = cm_require_finite("q2_0", v->q2_0, why);
    }
    if (f != CM_OK) {
        return f;
    }
    double l1 = v->l1, l2 = v->l2;
    /* arm_constants (eq. 32): M11 = J1 + m1 l1^2 / 4 + m2 l1^2, M22 = J2 + m2 l2^2 / 4, k = m2 l1 l2 / 2 */
    p->l1 = l1;
    p->l2 = l2;
    p->m11 = v->J1 + 0.25 * v->m1 * l1 * l1 + v->m2 * l1 * l1;
    p->m22 = v->J2 + 0.25 * v->m2 * l2 * l2;
    p->k = 0.5 * v->m2 * l1 * l2;
    p->l11 = l1 * l1;
    p->l22 = l2 * l2;
    p->l12 = l1 * l2;
    p->m_final = v->m_final;
    p->m_delta = v->m_delta;
    p->m_tau = v->m_tau;
    p->m_law = v->m_law;
    p->m_a = v->m_a;
    p->m_b = v->m_b;
    p->m_period = v->m_period;
    p->m_start = v->m_start;
    p->m_points = v->m_points;
    for (int k = 0; k < CM_MAX_MASS_POINTS; k++) {
        p->m_t[k] = v->m_t[k];
        p->m_m[k] = v->m_m[k];
    }
    p->substeps = v->substeps;
    p->q1_0 = v->q1_0;
    p->q2_0 = v->q2_0;
    p->dq1_0 = 0.0;
    p->dq2_0 = 0.0;
    cm_arm_plant_reset(p);
    return CM_OK;
}

void cm_arm_plant_reset(cm_arm_plant *p)
{
    cm_arm_plant_set_state(p, p->q1_0, p->q2_0, p->dq1_0, p->dq2_0);
    p->has_outputs = 0;
}

void cm_arm_plant_set_state(cm_arm_plant *p, double th1, double th2, double dth1, double dth2)
{
    double l1 = p->l1, l2 = p->l2;
    double s1 = sin(th1), c1 = cos(th1), s2 = sin(th2), c2 = cos(th2);
    /* q, q', the pose's sines and cosines, the load's position (x, y) and velocity x' = J q' (eq. 35) */
    p->th1 = th1;
    p->th2 = th2;
    p->dth1 = dth1;
    p->dth2 = dth2;
    p->s1 = s1;
    p->c1 = c1;
    p->s2 = s2;
    p->c2 = c2;
    p->x = l1 * c1 + l2 * c2;
    p->y = l1 * s1 + l2 * s2;
    p->vx = -l1 * s1 * dth1 - l2 * s2 * dth2;
    p->vy = l1 * c1 * dth1 + l2 * c2 * dth2;
    p->known = 0; /* _mass_next = None */
}

cm_fault cm_arm_plant_mass(const cm_arm_plant *p, double t, double *m, cm_message *why)
{
    py_error err = PY_OK;
    *m = mass_function(p, t, &err);
    if (err != PY_OK) {
        return cm_fail(why, CM_FAULT_FAILED, "%s", py_error_text(err));
    }
    return CM_OK;
}

void cm_arm_plant_outputs(const cm_arm_plant *p, double t, double out[9])
{
    py_error err = PY_OK;
    out[0] = p->th1;
    out[1] = p->th2;
    out[2] = p->dth1;
    out[3] = p->dth2;
    out[4] = p->x;
    out[5] = p->y;
    out[6] = mass_function(p, t, &err);
    out[7] = p->has_outputs ? p->outputs[7] : 0.0; /* exerted: (0, 0) before the first step */
    out[8] = p->has_outputs ? p->outputs[8] : 0.0;
}

/* ArmPlant._check_finite: the message when the sum q1 + q2 + w1 + w2 is not finite because one of them is not */
static cm_fault check_finite(double t, double q1, double q2, double w1, double w2, cm_message *why)
{
    if (!(isfinite(q1) && isfinite(q2) && isfinite(w1) && isfinite(w2))) {
        char r[40];
        return cm_fail(why, CM_FAULT_DIVERGED, "plant state is not finite after the step at t = %s s",
                       cm_repr(r, sizeof r, t));
    }
    return CM_OK;
}

/* What is held over the step: tau [N m] and l_i F_H [N m] (J^T F_H = (l1 (c1 fy - s1 fx), l2 (c2 fy - s2 fx))). */
typedef struct {
    double tau1, tau2, l1fx, l1fy, l2fx, l2fy;
} rk4_held;

/* One Runge-Kutta stage of ArmPlant.step: q'' = A^-1 b (eq. 6 with P_M moved to the left) at the pose with sines
 * and cosines s1, c1, s2, c2 and the velocities (y1, y2) [rad/s], with A's mass terms a11, a22, k_m and a11 a22:
 * sd, cd = sin, cos(theta2 - theta1), a12 = k_m cd, b = tau + J^T F_H + k_m sd (y2^2, -y1^2). */
static void rk4_stage(const rk4_held *f, double s1, double c1, double s2, double c2, double y1, double y2,
                      double a11, double a22, double km, double pp, double *u, double *v, py_error *err)
{
    double sd = s2 * c1 - c2 * s1, cd = c2 * c1 + s2 * s1;
    double a12 = km * cd, ks = km * sd;
    double b1 = f->tau1 + c1 * f->l1fy - s1 * f->l1fx + ks * y2 * y2;
    double b2 = f->tau2 + c2 * f->l2fy - s2 * f->l2fx - ks * y1 * y1;
    double inv = py_div(1.0, pp - a12 * a12, err);
    *u = (a22 * b1 - a12 * b2) * inv;
    *v = (a11 * b2 - a12 * b1) * inv;
}

/* The same stage at the angles (x1, x2) [rad]: their sines and cosines first (sin(inf) is Python's ValueError). */
static void rk4_stage_at(const rk4_held *f, double x1, double x2, double y1, double y2, double a11, double a22,
                         double km, double pp, double *u, double *v, py_error *err)
{
    double s1 = py_sin(x1, err);
    double c1 = py_cos(x1, err);
    double s2 = py_sin(x2, err);
    double c2 = py_cos(x2, err);
    if (*err) {
        return;
    }
    rk4_stage(f, s1, c1, s2, c2, y1, y2, a11, a22, km, pp, u, v, err);
}

cm_fault cm_arm_plant_step(cm_arm_plant *p, double t, double h, double tau1, double tau2, double fx, double fy,
                           double out[9], cm_message *why)
{
    const double l1 = p->l1, l2 = p->l2, m11 = p->m11, m22 = p->m22, k = p->k;
    const double l11 = p->l11, l22 = p->l22, l12 = p->l12;
    /* the first stage's pose is the state's */
    double q1 = p->th1, q2 = p->th2, w1 = p->dth1, w2 = p->dth2;
    double s1 = p->s1, c1 = p->c1, s2 = p->s2, c2 = p->c2;
    const double vx0 = p->vx, vy0 = p->vy;
    /* J^T F_H = (l1 (c1 fy - s1 fx), l2 (c2 fy - s2 fx)) */
    const double l1fx = l1 * fx, l1fy = l1 * fy;
    const double l2fx = l2 * fx, l2fy = l2 * fy;
    const rk4_held held = {tau1, tau2, l1fx, l1fy, l2fx, l2fy};
    const int n = p->substeps;
    const double dt = h / (double)n;
    const double half = 0.5 * dt;
    const double sixth = dt / 6.0;
    /* known = self._mass_next */
    int known = p->known;
    double known_t = p->known_t, known_a11 = p->known_a11, known_a22 = p->known_a22, known_km = p->known_km,
           known_p = p->known_p;
    double m_mid = 0.0, m_end = 0.0;
    py_error err = PY_OK;
    char r[40];

    for (int i = 0; i < n; i++) {
        double ts = t + (double)i * dt;
        if (i) {
            s1 = py_sin(q1, &err);
            c1 = py_cos(q1, &err);
            s2 = py_sin(q2, &err);
            c2 = py_cos(q2, &err);
            if (err) {
                goto diverged;
            }
        }
        /* A's entries that depend on m only, a11 = M11 + m l1^2, a22 = M22 + m l2^2, k_m = k + m l1 l2, and
         * a11 a22 of det A = a11 a22 - (k_m cd)^2: at the stage times ts, ts + dt/2, ts + dt */
        double a11, a22, km, pp;
        if (known && known_t == ts) {
            a11 = known_a11;
            a22 = known_a22;
            km = known_km;
            pp = known_p;
        } else {
            double m = mass_function(p, ts, &err);
            if (err) {
                goto diverged;
            }
            a11 = m11 + m * l11;
            a22 = m22 + m * l22;
            km = k + m * l12;
            pp = a11 * a22;
        }
        m_mid = mass_function(p, ts + half, &err);
        if (err) {
            goto diverged;
        }
        double a11h = m11 + m_mid * l11, a22h = m22 + m_mid * l22, kmh = k + m_mid * l12;
        double ph = a11h * a22h;
        m_end = mass_function(p, ts + dt, &err);
        if (err) {
            goto diverged;
        }
        double a11e = m11 + m_end * l11, a22e = m22 + m_end * l22, kme = k + m_end * l12;
        double pe = a11e * a22e;

        /* stage 1 at (q, q'), the state's pose; stages 2 and 3 at (q, q') + dt/2 (q', q'') of the stage before,
         * stage 4 at (q, q') + dt (q', q'')_3 (the mid-point's mass terms for 2 and 3, the end's for 4) */
        double u1, v1, u2, v2, u3, v3, u4, v4;
        rk4_stage(&held, s1, c1, s2, c2, w1, w2, a11, a22, km, pp, &u1, &v1, &err);
        if (err) {
            goto diverged;
        }
        double y1 = w1 + half * u1, y2 = w2 + half * v1;
        rk4_stage_at(&held, q1 + half * w1, q2 + half * w2, y1, y2, a11h, a22h, kmh, ph, &u2, &v2, &err);
        if (err) {
            goto diverged;
        }
        double r1 = w1 + half * u2, r2 = w2 + half * v2;
        rk4_stage_at(&held, q1 + half * y1, q2 + half * y2, r1, r2, a11h, a22h, kmh, ph, &u3, &v3, &err);
        if (err) {
            goto diverged;
        }
        double e1 = w1 + dt * u3, e2 = w2 + dt * v3;
        rk4_stage_at(&held, q1 + dt * r1, q2 + dt * r2, e1, e2, a11e, a22e, kme, pe, &u4, &v4, &err);
        if (err) {
            goto diverged;
        }
        /* y += dt/6 (k1 + 2 k2 + 2 k3 + k4) */
        q1 += sixth * (w1 + 2.0 * (y1 + r1) + e1);
        q2 += sixth * (w2 + 2.0 * (y2 + r2) + e2);
        w1 += sixth * (u1 + 2.0 * (u2 + u3) + u4);
        w2 += sixth * (v1 + 2.0 * (v2 + v3) + v4);
        known = 1;
        known_t = ts + dt;
        known_a11 = a11e;
        known_a22 = a22e;
        known_km = kme;
        known_p = pe;
    }
    if (n > 1) { /* the step's own mid-point and end (the substeps' times are t + i dt) */
        m_mid = mass_function(p, t + 0.5 * h, &err);
        if (!err) {
            m_end = mass_function(p, t + h, &err);
        }
        if (err) {
            goto diverged;
        }
    }
    s1 = py_sin(q1, &err); /* sin(inf) raises ValueError */
    c1 = py_cos(q1, &err);
    s2 = py_sin(q2, &err);
    c2 = py_cos(q2, &err);
    if (err) {
        goto diverged;
    }
    if (!isfinite(q1 + q2 + w1 + w2)) { /* a NaN or an infinity in any of them (or a huge sum) */
        cm_fault f = check_finite(t, q1, q2, w1, w2, why);
        if (f != CM_OK) {
            return f;
        }
    }
    {
        /* the load's position and velocity x' = J q' (eq. 35) */
        double x = l1 * c1 + l2 * c2, y = l1 * s1 + l2 * s2;
        double vx = -l1 * s1 * w1 - l2 * s2 * w2, vy = l1 * c1 * w1 + l2 * c2 * w2;
        p->th1 = q1;
        p->th2 = q2;
        p->dth1 = w1;
        p->dth2 = w2;
        p->s1 = s1;
        p->c1 = c1;
        p->s2 = s2;
        p->c2 = c2;
        p->x = x;
        p->y = y;
        p->vx = vx;
        p->vy = vy;
        p->known = known;
        p->known_t = known_t;
        p->known_a11 = known_a11;
        p->known_a22 = known_a22;
        p->known_km = known_km;
        p->known_p = known_p;
        /* F_arm = m x'' - F_H, the step's mean; h == 0 raises ZeroDivisionError here (not PlantDiverged) */
        if (h == 0.0) {
            return cm_fail(why, CM_FAULT_FAILED, "%s", py_error_text(PY_ZERO_DIVISION));
        }
        double fax = m_mid * (vx - vx0) / h - fx, fay = m_mid * (vy - vy0) / h - fy;
        double o[9] = {q1, q2, w1, w2, x, y, m_end, fax, fay};
        for (int j = 0; j < 9; j++) {
            p->outputs[j] = o[j];
            out[j] = o[j];
        }
        p->has_outputs = 1;
    }
    return CM_OK;

diverged: /* sin(inf), exp overflow, singular inertia */
    return cm_fail(why, CM_FAULT_DIVERGED, "plant state diverged in the step at t = %s s (%s)",
                   cm_repr(r, sizeof r, t), py_error_text(err));
}
