/*
 * plant/validation.py in C (validation.h): each function mirrors the Python rule of the same name, its checks in
 * the same order and its ParameterError message "parameter NAME = VALUE is out of range: allowed ALLOWED".
 */
#include "validation.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>

#define REPR_SIZE 40 /* a float's repr: at most 24 characters */

cm_fault cm_parameter_error(cm_message *why, const char *name, const char *value_repr, const char *allowed, ...)
{
    if (why != NULL) {
        int used = snprintf(why->text, sizeof why->text, "parameter %s = %s is out of range: allowed ", name,
                            value_repr);
        if (used >= 0 && (size_t)used < sizeof why->text) {
            va_list args;
            va_start(args, allowed);
            vsnprintf(why->text + used, sizeof why->text - (size_t)used, allowed, args);
            va_end(args);
        }
    }
    return CM_FAULT_PARAMETER;
}

/* ParameterError(name, value, allowed) for a Real parameter (VALUE: repr of the float) */
static cm_fault real_error(cm_message *why, const char *name, double value, const char *allowed)
{
    char r[REPR_SIZE];
    return cm_parameter_error(why, name, cm_repr(r, sizeof r, value), "%s", allowed);
}

cm_fault cm_require_finite(const char *name, double value, cm_message *why)
{
    if (!isfinite(value)) {
        return real_error(why, name, value, "a finite real number");
    }
    return CM_OK;
}

cm_fault cm_require_positive(const char *name, double value, cm_message *why)
{
    cm_fault f = cm_require_finite(name, value, why);
    if (f != CM_OK) {
        return f;
    }
    if (!(value > 0.0)) {
        return real_error(why, name, value, "> 0");
    }
    return CM_OK;
}

cm_fault cm_require_nonnegative(const char *name, double value, cm_message *why)
{
    cm_fault f = cm_require_finite(name, value, why);
    if (f != CM_OK) {
        return f;
    }
    if (!(value >= 0.0)) {
        return real_error(why, name, value, ">= 0");
    }
    return CM_OK;
}

cm_fault cm_require_integer(const char *name, long long value, long long minimum, long long maximum, cm_message *why)
{
    /* an FMU Integer is always finite and integral: only the range is left to check */
    if (value < minimum || (maximum != CM_NO_MAXIMUM && value > maximum)) {
        char r[REPR_SIZE];
        cm_repr_int(r, sizeof r, value);
        if (maximum == CM_NO_MAXIMUM) {
            return cm_parameter_error(why, name, r, "an integer >= %lld", minimum);
        }
        return cm_parameter_error(why, name, r, "an integer in [%lld, %lld]", minimum, maximum);
    }
    return CM_OK;
}

cm_fault cm_require_multiple_of_step(const char *name, double value, double h, double *n, cm_message *why)
{
    char r[REPR_SIZE], hr[REPR_SIZE];
    double ratio = value / h;
    if (!isfinite(ratio)) { /* 1e308 / 1e-4: round() would raise OverflowError, which names no parameter */
        return cm_parameter_error(why, name, cm_repr(r, sizeof r, value),
                                  "a whole multiple of the macro step h = %s s (a finite number of steps)",
                                  cm_repr(hr, sizeof hr, h));
    }
    double steps = cm_round_half_even(ratio); /* Python's int round(ratio), exactly (a double's integer value) */
    double larger = fabs(value) < h ? h : fabs(value); /* max(abs(value), h) */
    if (steps < 1.0 || fabs(steps * h - value) > 1e-9 * larger) {
        return cm_parameter_error(why, name, cm_repr(r, sizeof r, value), "a whole multiple of the macro step h = %s s",
                                  cm_repr(hr, sizeof hr, h));
    }
    if (n != NULL) {
        *n = steps;
    }
    return CM_OK;
}

cm_fault cm_check_step(double h, cm_message *why)
{
    return cm_require_positive("h", h, why);
}

cm_fault cm_check_arm(double l1, double l2, double m1, double m2, double J1, double J2, const char *prefix,
                      cm_message *why)
{
    static const char *const names[6] = {"l1", "l2", "m1", "m2", "J1", "J2"};
    const double values[6] = {l1, l2, m1, m2, J1, J2};
    for (int i = 0; i < 6; i++) {
        char name[64];
        snprintf(name, sizeof name, "%s%s", prefix, names[i]);
        cm_fault f = cm_require_positive(name, values[i], why);
        if (f != CM_OK) {
            return f;
        }
    }
    return CM_OK;
}

cm_fault cm_check_mass_range(double M_min, double M_max, cm_message *why)
{
    cm_fault f = cm_require_positive("M_min", M_min, why);
    if (f == CM_OK) {
        f = cm_require_finite("M_max", M_max, why);
    }
    if (f == CM_OK && !(M_max >= M_min)) {
        char r[REPR_SIZE], lo[REPR_SIZE];
        f = cm_parameter_error(why, "M_max", cm_repr(r, sizeof r, M_max), ">= M_min = %s",
                               cm_repr(lo, sizeof lo, M_min));
    }
    return f;
}

cm_fault cm_check_cycle(double T, double T0, double Phi, cm_message *why)
{
    cm_fault f = cm_require_positive("T", T, why);
    if (f == CM_OK) {
        f = cm_require_positive("T0", T0, why);
    }
    if (f == CM_OK && !(T0 < T)) {
        char r[REPR_SIZE], tr[REPR_SIZE];
        f = cm_parameter_error(why, "T0", cm_repr(r, sizeof r, T0), "0 < T0 < T = %s s", cm_repr(tr, sizeof tr, T));
    }
    if (f == CM_OK) {
        f = cm_require_nonnegative("Phi", Phi, why);
    }
    return f;
}

cm_fault cm_check_schedule(double T, double T0, double Phi, double h, double *n_T, double *n_T0, cm_message *why)
{
    cm_fault f = cm_check_step(h, why);
    if (f == CM_OK) {
        f = cm_check_cycle(T, T0, Phi, why);
    }
    if (f == CM_OK) {
        f = cm_require_multiple_of_step("T", T, h, n_T, why);
    }
    if (f == CM_OK) {
        f = cm_require_multiple_of_step("T0", T0, h, n_T0, why);
    }
    return f;
}

cm_fault cm_check_gains(const double *gains, int p, double M_min, double M_max, cm_message *why)
{
    char name[16], r[REPR_SIZE], b[REPR_SIZE];
    if (p < 1) {
        char pr[REPR_SIZE];
        return cm_parameter_error(why, "p", cm_repr_int(pr, sizeof pr, p),
                                  "an integer >= 1 (gains K_0..K_p need at least two values)");
    }
    cm_fault f = cm_check_mass_range(M_min, M_max, why);
    if (f != CM_OK) {
        return f;
    }
    for (int i = 0; i < p; i++) {
        snprintf(name, sizeof name, "K_%d", i);
        f = cm_require_finite(name, gains[i], why);
        if (f != CM_OK) {
            return f;
        }
        if (gains[i] < 0.0) {
            return real_error(why, name, gains[i], ">= 0 (K_i >= 0 for i < p)");
        }
    }
    snprintf(name, sizeof name, "K_%d", p);
    f = cm_require_finite(name, gains[p], why);
    if (f != CM_OK) {
        return f;
    }
    if (!(M_min + gains[p] > 0.0)) {
        return cm_parameter_error(why, name, cm_repr(r, sizeof r, gains[p]),
                                  "> -M_min = %s (m + K_p > 0 for all m in [M_min, M_max])",
                                  cm_repr(b, sizeof b, -M_min));
    }
    if (gains[0] == 0.0) {
        return real_error(why, "K_0", gains[0], "> 0 (the estimate is K_0 * eta)");
    }
    return CM_OK;
}

cm_fault cm_check_human(double K, double T_z, double T_p, double F_max, double t_move, cm_message *why)
{
    cm_fault f = cm_require_positive("K", K, why);
    if (f == CM_OK) {
        f = cm_require_nonnegative("T_z", T_z, why);
    }
    if (f == CM_OK) {
        f = cm_require_positive("T_p", T_p, why);
    }
    if (f == CM_OK) {
        f = cm_require_positive("F_max", F_max, why);
    }
    if (f == CM_OK) {
        f = cm_require_nonnegative("t_move", t_move, why);
    }
    return f;
}
