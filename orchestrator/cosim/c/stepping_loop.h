/* The master's fixed-step loop, compiled: the FMUs' FMI calls and the connections as a table of operations
 * (orchestrator/cosim/compiled.py builds it from the same plan as engine.py's generated Python loop, in the same
 * order), so that a run is bit for bit the Python loop's (docs/design.md, "The stepping loop").  C99 + POSIX. */
#ifndef COMANIP_STEPPING_LOOP_H
#define COMANIP_STEPPING_LOOP_H

#include <stddef.h>
#include <stdint.h>

#define CL_ABI 1 /* the layout of cl_op and cl_run; compiled.py checks it */

enum cl_opcode {
    CL_COPY = 0,   /* dst[0:n] = src[0:n]: a run of plain transfers (n bytes) */
    CL_AFFINE = 1, /* dst[0] = src[0] * factor + offset: one Real transfer with factor/offset */
    CL_SET = 2,    /* fmi2Set<Type>(comp, vr = src, n, values = dst) or fmi3Set<Type>(..., n) */
    CL_STEP = 3,   /* fmi2DoStep(comp, t, h, 1) or fmi3DoStep(comp, t, h, 1, results[0..3]) */
    CL_GET = 4,    /* fmi2Get<Type>(comp, vr = src, n, values = dst) or fmi3Get<Type>(..., n) */
    CL_RECORD = 5  /* if k % record_every == 0: the outputs' row into the result, the next row */
};

enum cl_outcome { CL_DONE = 0, CL_STOPPED = 1, CL_FAILED = 2 };

typedef void (*cl_fn)(void); /* an FMI function (the generic function pointer), cast to its own type where called */

typedef struct {
    int32_t op;    /* cl_opcode */
    int32_t fmi3;  /* 1: the FMI 3.0 signature (the values' count again; doStep's four results) */
    int32_t where; /* a failure's index into the caller's list of "Component call" */
    int32_t unused;
    cl_fn fn;      /* the FMU's C function */
    void *comp;    /* its fmi2Component / fmi3Instance */
    void *dst;
    const void *src;
    size_t n;      /* CL_COPY: bytes; CL_SET/CL_GET: values */
    double factor, offset;
    void *results[4]; /* fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime */
} cl_op;

typedef struct {
    double t0, h;             /* t_k = t0 + k h [s] */
    int64_t record_every;     /* a row at every step k with k % record_every == 0 */
    char *rec;                /* in/out: the next result row's first output (the master's numpy buffer) */
    const void *row;          /* the contiguous array of every recorded output */
    size_t row_bytes, row_stride;
    int32_t pace;             /* real time: step k starts at wall0 + k step [ns, CLOCK_MONOTONIC] */
    int32_t unused;
    double wall0_ns, step_ns;
    int64_t spin_ns;          /* sleep until this much before the deadline, then spin (0: sleep to it) */
    int64_t *lateness;        /* each step's start minus its deadline [ns] */
    int64_t k;                /* out: the next step (the failing step on CL_FAILED) */
    int32_t where, status;    /* out on CL_FAILED: the op's where, the FMI status */
} cl_run;

int comanip_loop_abi(void);
/* Steps k_from .. k_to - 1; ``last``: the run ends at k_to (a paced run waits for t_k_to's deadline). */
int comanip_loop_run(const cl_op *ops, size_t n_ops, cl_run *run, int64_t k_from, int64_t k_to, int last);
/* 1: catch SIGINT and SIGTERM into a flag the loop polls after each step (the previous handlers saved); 0: restore */
int comanip_loop_catch_signals(int on);
int comanip_loop_signal(void); /* the first signal caught since catching began, or 0 */

#endif
