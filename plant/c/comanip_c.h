/*
 * What every C twin of comanip's models shares (docs/native-twins.md): the kinds of fault
 * (plant/faults.py), the message a failed call leaves (the Python exception's str), and
 * Python's repr of a float, with which the Python models write their messages.
 *
 * C99, standard library only, no globals, no allocation, no I/O.
 */
#ifndef COMANIP_C_H
#define COMANIP_C_H

#include <stddef.h>

/* Bit for bit (docs/native-twins.md): no fused multiply-add.  Every source file includes this header first, so a
 * compiler that honours C99's pragma (clang, Zig) keeps a * b + c two roundings even when the host compiles the
 * FMU's sources/ without -ffp-contract=off; GCC ignores the pragma (and warns with -Wall), but contracts nothing
 * in an ISO C mode (-std=c99) or with -ffp-contract=off, which the build and the docs give. */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/* plant/faults.py FAULTS, in its order; CM_OK (0) is no fault */
typedef enum {
    CM_OK = 0,
    CM_FAULT_DIVERGED, /* "diverged": a bound of the controller, a non-finite state, a singular Jacobian */
    CM_FAULT_PARAMETER, /* "parameter": a parameter value refused (ParameterError) */
    CM_FAULT_STEP,     /* "step": a communication step or point refused */
    CM_FAULT_CALL,     /* "call": a call refused in the FMU's state, or naming no variable */
    CM_FAULT_INPUT,    /* "input": a non-finite input */
    CM_FAULT_FAILED    /* "failed": anything else */
} cm_fault;

/* "diverged", "parameter", ...: the part after "comanip." of the FMI log category (faults.log_category) */
const char *cm_fault_name(cm_fault fault);

/* Why a call failed: the text of the exception the Python model raises in the same case. */
#define CM_MESSAGE_SIZE 1024
typedef struct {
    char text[CM_MESSAGE_SIZE];
} cm_message;

/* Write into `why` (if not NULL) as snprintf does, truncating; returns `fault` (for `return cm_fail(...)`). */
cm_fault cm_fail(cm_message *why, cm_fault fault, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Python's repr(float) of x into buf (at most size bytes, NUL-terminated): the shortest digits that read
 * back as x, fixed notation for decimal exponents -4 <= e < 16 ("0.0001", "100.0", "1e+16", "1e-05",
 * "inf", "-inf", "nan").  Returns buf. */
char *cm_repr(char *buf, size_t size, double x);

/* Python's repr(int) of n ("-3"). Returns buf. */
char *cm_repr_int(char *buf, size_t size, long long n);

/* Python's format(x, spec) for spec "g" or ".6g" (precision 6), as f-strings write them ("1e+06", "inf",
 * "nan": C's printf but NaN always "nan").  Returns buf. */
char *cm_format_g(char *buf, size_t size, double x, int precision);

/* round(x) as Python rounds a float to an integer (half to even), as a double (x finite). */
double cm_round_half_even(double x);

#endif
