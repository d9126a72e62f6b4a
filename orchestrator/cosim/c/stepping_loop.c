/* The master's fixed-step loop, compiled (stepping_loop.h; the Python twin: orchestrator/cosim/engine.py).
 *
 * Bit for bit the generated Python loop's: the same FMI calls with the same arguments in the same order, the
 * communication point t_k = t0 + k h computed as Python computes it (k converted to double, times h, plus t0),
 * a Real transfer with factor/offset as src * factor + offset (two roundings: no fused multiply-add, built with
 * -ffp-contract=off), the plain transfers as copies of the values. */
#define _POSIX_C_SOURCE 200809L
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#include "stepping_loop.h"

#include <signal.h>
#include <string.h>
#include <time.h>
#if defined(__linux__)
#include <sys/prctl.h>
#endif

typedef int (*fmi2_set_t)(void *, const unsigned int *, size_t, const void *);
typedef int (*fmi2_get_t)(void *, const unsigned int *, size_t, void *);
typedef int (*fmi2_step_t)(void *, double, double, int);
typedef int (*fmi3_set_t)(void *, const unsigned int *, size_t, const void *, size_t);
typedef int (*fmi3_get_t)(void *, const unsigned int *, size_t, void *, size_t);
typedef int (*fmi3_step_t)(void *, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *);

static volatile sig_atomic_t caught = 0;
static struct sigaction saved_int, saved_term;
static int catching = 0;

static void on_signal(int signum)
{
    if (caught == 0)
        caught = signum;
}

int comanip_loop_abi(void) { return CL_ABI; }

int comanip_loop_catch_signals(int on)
{
    if (on && !catching) {
        struct sigaction sa;
        memset(&sa, 0, sizeof sa);
        sa.sa_handler = on_signal;
        sigemptyset(&sa.sa_mask);
        caught = 0;
        if (sigaction(SIGINT, &sa, &saved_int) != 0)
            return -1;
        if (sigaction(SIGTERM, &sa, &saved_term) != 0) {
            sigaction(SIGINT, &saved_int, NULL);
            return -1;
        }
        catching = 1;
    } else if (!on && catching) {
        sigaction(SIGINT, &saved_int, NULL);
        sigaction(SIGTERM, &saved_term, NULL);
        catching = 0;
    }
    return 0;
}

int comanip_loop_signal(void) { return (int)caught; }

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

/* Wait for the deadline ``due`` [ns on CLOCK_MONOTONIC]: sleep (absolute) to spin_ns before it, then spin. */
static double wait_until(double due, int64_t spin_ns)
{
    double now = now_ns();
    if (due - now > (double)spin_ns) {
        double wake = due - (double)spin_ns;
        struct timespec ts;
        ts.tv_sec = (time_t)(wake * 1e-9);
        ts.tv_nsec = (long)(wake - (double)ts.tv_sec * 1e9);
        if (ts.tv_nsec < 0) { ts.tv_nsec += 1000000000L; ts.tv_sec -= 1; }
        if (ts.tv_nsec >= 1000000000L) { ts.tv_nsec -= 1000000000L; ts.tv_sec += 1; }
#if defined(__linux__)
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) != 0) { /* EINTR: again */ }
#else
        {
            double rest = wake - now_ns();
            if (rest > 0) {
                struct timespec r;
                r.tv_sec = (time_t)(rest * 1e-9);
                r.tv_nsec = (long)(rest - (double)r.tv_sec * 1e9);
                nanosleep(&r, NULL);
            }
        }
#endif
        now = now_ns();
    }
    while (now < due)
        now = now_ns();
    return now;
}

static int step_loop(const cl_op *ops, size_t n_ops, cl_run *run, int64_t k_from, int64_t k_to, int last)
{
    const double t0 = run->t0, h = run->h;
    const int64_t every = run->record_every;
    char *rec = run->rec;
    int64_t k;
    for (k = k_from; k < k_to; k++) {
        const double t = t0 + (double)k * h;
        size_t i;
        if (run->pace) {
            const double due = run->wall0_ns + (double)k * run->step_ns;
            run->lateness[k] = (int64_t)(wait_until(due, run->spin_ns) - due);
        }
        for (i = 0; i < n_ops; i++) {
            const cl_op *o = &ops[i];
            int st = 0;
            switch (o->op) {
            case CL_COPY:
                memmove(o->dst, o->src, o->n);
                break;
            case CL_AFFINE:
                *(double *)o->dst = *(const double *)o->src * o->factor + o->offset;
                break;
            case CL_SET:
                st = o->fmi3 ? ((fmi3_set_t)o->fn)(o->comp, (const unsigned int *)o->src, o->n, o->dst, o->n)
                             : ((fmi2_set_t)o->fn)(o->comp, (const unsigned int *)o->src, o->n, o->dst);
                break;
            case CL_STEP:
                st = o->fmi3 ? ((fmi3_step_t)o->fn)(o->comp, t, h, 1, (_Bool *)o->results[0], (_Bool *)o->results[1],
                                                    (_Bool *)o->results[2], (double *)o->results[3])
                             : ((fmi2_step_t)o->fn)(o->comp, t, h, 1);
                break;
            case CL_GET:
                st = o->fmi3 ? ((fmi3_get_t)o->fn)(o->comp, (const unsigned int *)o->src, o->n, o->dst, o->n)
                             : ((fmi2_get_t)o->fn)(o->comp, (const unsigned int *)o->src, o->n, o->dst);
                break;
            case CL_RECORD:
                if (k % every == 0) {
                    memmove(rec, run->row, run->row_bytes);
                    rec += run->row_stride;
                }
                break;
            default:
                break;
            }
            if (st > 1) {
                run->k = k;
                run->where = o->where;
                run->status = st;
                run->rec = rec;
                return CL_FAILED;
            }
        }
        if (caught) {
            run->k = k + 1;
            run->rec = rec;
            return CL_STOPPED;
        }
    }
    if (run->pace && last) /* the last step lasts its h too: a paced run ends at t_n's deadline */
        wait_until(run->wall0_ns + (double)k_to * run->step_ns, 0);
    run->k = k_to;
    run->rec = rec;
    return CL_DONE;
}

/* Paced, the thread's timer slack is 1 ns while it steps (Linux: 50 us by default, which clock_nanosleep adds
 * to every wake-up: most steps would start that late); restored on return. */
int comanip_loop_run(const cl_op *ops, size_t n_ops, cl_run *run, int64_t k_from, int64_t k_to, int last)
{
    int outcome;
#if defined(__linux__) && defined(PR_SET_TIMERSLACK)
    int slack = run->pace ? prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0) : -1;
    if (slack > 0)
        prctl(PR_SET_TIMERSLACK, 1UL, 0, 0, 0);
#endif
    outcome = step_loop(ops, n_ops, run, k_from, k_to, last);
#if defined(__linux__) && defined(PR_SET_TIMERSLACK)
    if (slack > 0)
        prctl(PR_SET_TIMERSLACK, (unsigned long)slack, 0, 0, 0);
#endif
    return outcome;
}
