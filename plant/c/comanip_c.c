/*
 * What every C twin of comanip's models shares (comanip_c.h): the faults' names (plant/faults.py FAULTS),
 * failure messages, and Python's repr/format of numbers, with which the Python models write their messages.
 *
 * C99, standard library only, no globals (constant tables only), no allocation, no I/O.
 */
#include "comanip_c.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *cm_fault_name(cm_fault fault)
{
    static const char *const names[] = {"ok", "diverged", "parameter", "step", "call", "input", "failed"};
    return (fault >= CM_OK && fault <= CM_FAULT_FAILED) ? names[fault] : "failed";
}

cm_fault cm_fail(cm_message *why, cm_fault fault, const char *format, ...)
{
    if (why != NULL) {
        va_list args;
        va_start(args, format);
        vsnprintf(why->text, sizeof why->text, format, args);
        va_end(args);
    }
    return fault;
}

/* bounded copy of s into buf (size > 0) */
static char *put(char *buf, size_t size, const char *s)
{
    if (size > 0) {
        size_t n = strlen(s);
        if (n >= size) {
            n = size - 1;
        }
        memcpy(buf, s, n);
        buf[n] = '\0';
    }
    return buf;
}

/* d1 d2 ... dn (n digits, d1 != 0) times 10^(e - n + 1) with d as digits[0..n-1]: its value, read back by strtod */
static double read_back(const char *digits, int n, int e)
{
    char text[40];
    snprintf(text, sizeof text, "%c.%.*se%d", digits[0], n - 1, digits + 1, e);
    return strtod(text, NULL);
}

/* add `delta` (+1 or -1) to the last of n decimal digits (d1 != 0): the neighbouring n-digit decimal; *n and *e
 * follow a carry into a new digit (999 + 1 = 1000: one digit more, e + 1) or a borrow out of the first
 * (100 - 1 = 99: one digit fewer, e - 1) */
static void neighbour(char *digits, int *n, int *e, int delta)
{
    int i = *n - 1;
    if (delta > 0) {
        while (i >= 0 && digits[i] == '9') {
            digits[i--] = '0';
        }
        if (i >= 0) {
            digits[i] += 1;
        } else { /* 99..9 + 1 = 100..0 */
            memmove(digits + 1, digits, (size_t)*n);
            digits[0] = '1';
            *n += 1;
            *e += 1;
        }
    } else {
        while (i >= 0 && digits[i] == '0') {
            digits[i--] = '9';
        }
        digits[i] -= 1;
        if (digits[0] == '0') { /* 10..0 - 1 = 9..9 */
            memmove(digits, digits + 1, (size_t)(*n - 1));
            *n -= 1;
            *e -= 1;
        }
    }
    digits[*n] = '\0';
}

/* The shortest decimal digits that read back as x (finite, > 0), the nearest to x among them (what Python's repr
 * takes from David Gay's dtoa, mode 0): digits d1..dn (d1 != 0, no trailing zero), x ~ d1.d2..dn 10^e.
 * printf's %.*e (correctly rounded, as glibc's is) gives the nearest p-digit decimal; where it does not read
 * back, its neighbour on the other side of x may (x a power of 2: the gap below it is half the gap above). */
static void shortest_digits(double x, char digits[24], int *n, int *e)
{
    for (int p = 1; p <= 17; p++) {
        char text[40];
        snprintf(text, sizeof text, "%.*e", p - 1, x);
        /* text: d[.ddd]e<sign>xx */
        int k = 0;
        for (const char *c = text; *c != 'e'; c++) {
            if (*c != '.') {
                digits[k++] = *c;
            }
        }
        digits[k] = '\0';
        *n = k;
        *e = atoi(strchr(text, 'e') + 1);
        if (read_back(digits, *n, *e) == x) {
            break;
        }
        if (p == 17) {
            break; /* 17 digits always read back */
        }
        double nearest = read_back(digits, *n, *e);
        neighbour(digits, n, e, nearest < x ? +1 : -1);
        if (read_back(digits, *n, *e) == x) {
            break;
        }
    }
    while (*n > 1 && digits[*n - 1] == '0') {
        digits[--*n] = '\0';
    }
}

char *cm_repr(char *buf, size_t size, double x)
{
    if (isnan(x)) {
        return put(buf, size, "nan"); /* also a NaN with its sign bit set */
    }
    if (isinf(x)) {
        return put(buf, size, x > 0 ? "inf" : "-inf");
    }
    if (x == 0.0) {
        return put(buf, size, signbit(x) ? "-0.0" : "0.0");
    }
    char digits[24];
    int n, e;
    shortest_digits(fabs(x), digits, &n, &e);
    char text[48];
    char *out = text;
    if (x < 0) {
        *out++ = '-';
    }
    int decpt = e + 1; /* x = 0.d1..dn 10^decpt */
    if (decpt <= -4 || decpt > 16) { /* d.ddde+XX (Python's float_repr_style 'short') */
        *out++ = digits[0];
        if (n > 1) {
            *out++ = '.';
            memcpy(out, digits + 1, (size_t)(n - 1));
            out += n - 1;
        }
        snprintf(out, sizeof text - (size_t)(out - text), "e%c%02d", e < 0 ? '-' : '+', e < 0 ? -e : e);
    } else if (decpt <= 0) { /* 0.000ddd */
        *out++ = '0';
        *out++ = '.';
        for (int i = 0; i < -decpt; i++) {
            *out++ = '0';
        }
        memcpy(out, digits, (size_t)n);
        out[n] = '\0';
    } else if (decpt >= n) { /* ddd000.0 */
        memcpy(out, digits, (size_t)n);
        out += n;
        for (int i = n; i < decpt; i++) {
            *out++ = '0';
        }
        memcpy(out, ".0", 3);
    } else { /* dd.ddd */
        memcpy(out, digits, (size_t)decpt);
        out += decpt;
        *out++ = '.';
        memcpy(out, digits + decpt, (size_t)(n - decpt));
        out[n - decpt] = '\0';
    }
    return put(buf, size, text);
}

char *cm_repr_int(char *buf, size_t size, long long n)
{
    snprintf(buf, size, "%lld", n);
    return buf;
}

char *cm_format_g(char *buf, size_t size, double x, int precision)
{
    if (isnan(x)) {
        return put(buf, size, "nan"); /* Python drops a NaN's sign, C's printf writes "-nan" */
    }
    /* otherwise printf's %.Pg is Python's format(x, ".Pg"): exponent for e < -4 or e >= P, at least two exponent
     * digits, trailing zeros removed, "inf", "-inf", "-0" */
    snprintf(buf, size, "%.*g", precision, x);
    return buf;
}

double cm_round_half_even(double x)
{
    /* CPython's double_round for round(x) without ndigits (Objects/floatobject.c) */
    double rounded = round(x);
    if (fabs(x - rounded) == 0.5) {
        rounded = 2.0 * round(x / 2.0); /* halfway: round to even */
    }
    return rounded;
}
