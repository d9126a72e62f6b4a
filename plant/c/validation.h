/*
 * The parameter rules of plant/validation.py in C (docs/native-twins.md): the same checks in the same
 * order, and the same ParameterError message,
 *
 *   "parameter NAME = VALUE is out of range: allowed ALLOWED"
 *
 * with VALUE as Python's repr of what the FMU holds: a float for Real parameters (cm_repr), an int for
 * Integer ones (cm_repr_int: p, mode, delay_steps, substeps).  Every function returns CM_OK or
 * CM_FAULT_PARAMETER with that message in `why` (may be NULL).
 *
 * Numbers of macro steps (N_T, N_T0 of check_schedule) are doubles holding an integer: Python's
 * round() of a double is that double's exact integer value, which a double always holds.
 *
 * C99, no globals, no allocation, no I/O.
 */
#ifndef COMANIP_VALIDATION_H
#define COMANIP_VALIDATION_H

#include "comanip_c.h"

/* require_integer's `maximum` when there is none ("an integer >= minimum") */
#define CM_NO_MAXIMUM (-1LL - 0x7fffffffffffffffLL)

/* ParameterError(name, value, allowed) with VALUE already written as Python writes it (value_repr); `allowed` is a
 * printf format for the rest. Returns CM_FAULT_PARAMETER. */
cm_fault cm_parameter_error(cm_message *why, const char *name, const char *value_repr, const char *allowed, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

cm_fault cm_require_finite(const char *name, double value, cm_message *why);      /* a finite real number */
cm_fault cm_require_positive(const char *name, double value, cm_message *why);    /* > 0 */
cm_fault cm_require_nonnegative(const char *name, double value, cm_message *why); /* >= 0 */
/* an integer in [minimum, maximum] (maximum CM_NO_MAXIMUM: >= minimum); the value is an FMU Integer */
cm_fault cm_require_integer(const char *name, long long value, long long minimum, long long maximum, cm_message *why);
/* value [s] a whole number n >= 1 of macro steps h [s] (h > 0 checked before); *n = that number (an integer) */
cm_fault cm_require_multiple_of_step(const char *name, double value, double h, double *n, cm_message *why);

cm_fault cm_check_step(double h, cm_message *why); /* macro step h [s] > 0 */
/* lengths [m], masses [kg], inertias [kg m^2] > 0; names prefixed with `prefix` ("" in the models) */
cm_fault cm_check_arm(double l1, double l2, double m1, double m2, double J1, double J2, const char *prefix,
                      cm_message *why);
cm_fault cm_check_mass_range(double M_min, double M_max, cm_message *why); /* 0 < M_min <= M_max [kg] */
cm_fault cm_check_cycle(double T, double T0, double Phi, cm_message *why); /* 0 < T0 < T [s], Phi >= 0 */
/* check_cycle with T and T0 whole multiples of h [s] (h checked first); N_T, N_T0 in steps (integers) */
cm_fault cm_check_schedule(double T, double T0, double Phi, double h, double *n_T, double *n_T0, cm_message *why);
/* gains K_0..K_p of eq. 11 (p + 1 values, p >= 1): K_i >= 0 for i < p, M_min + K_p > 0, K_0 != 0 */
cm_fault cm_check_gains(const double *gains, int p, double M_min, double M_max, cm_message *why);
/* H(s) = K (T_z s + 1)/(T_p s + 1): K > 0 [N/m], T_z >= 0, T_p > 0 [s], F_max > 0 [N], t_move >= 0 [s] */
cm_fault cm_check_human(double K, double T_z, double T_p, double F_max, double t_move, cm_message *why);

#endif
