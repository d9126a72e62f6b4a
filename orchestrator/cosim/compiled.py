"""The master's step loop compiled (c/stepping_loop.c), for systems whose FMUs are all native.

``engine.loop_source`` writes the step as Python; this module writes the same step as a table of operations
(``operations``: copies, Set/DoStep/Get calls and the row's record, in the order the Python loop makes them) that
the C loop runs N macro steps at a time, writing the rows into the master's result buffer.  ``compiled_loop``
returns a function with the Python loop's signature and outcome, ``loop(k_from, k_to, rec) -> (k, where,
status, rec)``, so ``CoSimulation.run`` treats both alike: it returns to Python only to report progress (every
~1 % of the run when asked), at the end, on a failing call or after a signal (SIGINT/SIGTERM are caught in C
while it steps and end the run after the step they arrive in, as the Python loop's handler does).

With real time (``RealTime``) step k starts at its deadline on CLOCK_MONOTONIC (Python's perf_counter_ns on
Linux): ``clock_nanosleep(TIMER_ABSTIME)`` to ``SPIN_NS`` before it, then a spin, with the thread's timer
slack at 1 ns while it steps (docs/real-time.md).
"""

import ctypes
import os
import threading

__all__ = ["CL_ABI", "ClOp", "ClRun", "Unsupported", "operations", "compiled_loop", "SPIN_NS"]

CL_ABI = 1  # stepping_loop.h
CL_COPY, CL_AFFINE, CL_SET, CL_STEP, CL_GET, CL_RECORD = range(6)
CL_DONE, CL_STOPPED, CL_FAILED = range(3)
# real time: sleep (clock_nanosleep, absolute) to this many ns before a deadline, then spin.  Measured
# (benchmarks/compiled_loop.py, docs/real-time.md): a wake-up comes ~10 us late here; spinning 5-15 us before the
# deadline took the share of late steps from 44 % to 29-35 %, 30-50 us made it worse under load (the spinning
# process loses its turn more often)
SPIN_NS = int(os.environ.get("COMANIP_LOOP_SPIN_NS", "10000"))


class ClOp(ctypes.Structure):
    _fields_ = [("op", ctypes.c_int32), ("fmi3", ctypes.c_int32), ("where", ctypes.c_int32),
                ("unused", ctypes.c_int32), ("fn", ctypes.c_void_p), ("comp", ctypes.c_void_p),
                ("dst", ctypes.c_void_p), ("src", ctypes.c_void_p), ("n", ctypes.c_size_t),
                ("factor", ctypes.c_double), ("offset", ctypes.c_double), ("results", ctypes.c_void_p * 4)]


class ClRun(ctypes.Structure):
    _fields_ = [("t0", ctypes.c_double), ("h", ctypes.c_double), ("record_every", ctypes.c_int64),
                ("rec", ctypes.c_void_p), ("row", ctypes.c_void_p), ("row_bytes", ctypes.c_size_t),
                ("row_stride", ctypes.c_size_t), ("pace", ctypes.c_int32), ("unused", ctypes.c_int32),
                ("wall0_ns", ctypes.c_double), ("step_ns", ctypes.c_double), ("spin_ns", ctypes.c_int64),
                ("lateness", ctypes.c_void_p), ("k", ctypes.c_int64), ("where", ctypes.c_int32),
                ("status", ctypes.c_int32)]


class Unsupported(Exception):
    """A system the compiled loop does not step (the Python loop runs it); the message says why."""


def _address(obj):
    return ctypes.cast(obj, ctypes.c_void_p).value


def operations(plan, arrays, jacobi, fmi3=()):
    """(ops, wheres): the step of ``plan`` (``CoSimulation._loop_plan``) as a ClOp array, in ``engine``'s order.

    wheres: the "Component call" a failing op is reported as, the names the Python loop returns.
    """
    ops, wheres = [], []

    def op(code, where=None, **fields):
        if where is not None:
            fields["where"] = len(wheres)
            wheres.append(where)
        ops.append(dict(op=code, **fields))

    def copies(i, entries):
        for j, (kind, d0, d1, _, s0, _s1, factor, offset) in enumerate(entries):
            dst, src = arrays[f"in_{i}_{j}"], arrays[f"src_{i}_{j}"]
            size = ctypes.sizeof(dst._type_)
            if factor is None:
                op(CL_COPY, dst=ctypes.addressof(dst) + d0 * size, src=ctypes.addressof(src) + s0 * size,
                   n=(d1 - d0) * size)
            elif dst._type_ is ctypes.c_double and src._type_ is ctypes.c_double:
                op(CL_AFFINE, dst=ctypes.addressof(dst) + d0 * size, src=ctypes.addressof(src) + s0 * size,
                   factor=factor, offset=offset)
            else:
                raise Unsupported(f"a {kind} connection with a factor or offset")

    def calls(i, name, code, kinds, prefix, what):
        for kind in kinds:
            op(code, f"{name} fmi2{what}{kind}", fmi3=int(i in fmi3), fn=_address(arrays[f"{prefix[0]}_{i}_{kind}"]),
               comp=arrays[f"comp_{i}"].value, src=ctypes.addressof(arrays[f"{prefix[1]}vr_{i}_{kind}"]),
               dst=ctypes.addressof(arrays[f"{prefix[1]}val_{i}_{kind}"]),
               n=len(arrays[f"{prefix[1]}val_{i}_{kind}"]))

    def do_step(i, name):
        results = [ctypes.addressof(arrays[f"sr_{i}_{j}"]._obj) for j in range(4)] if i in fmi3 else [None] * 4
        op(CL_STEP, f"{name} fmi2DoStep", fmi3=int(i in fmi3), fn=_address(arrays[f"step_{i}"]),
           comp=arrays[f"comp_{i}"].value, results=(ctypes.c_void_p * 4)(*results))

    def part(i, name, cps, sets):
        copies(i, cps)
        calls(i, name, CL_SET, sets, ("set", "in"), "Set")
        do_step(i, name)

    if jacobi:
        op(CL_RECORD)
        for i, (name, cps, sets, _) in enumerate(plan):
            part(i, name, cps, sets)
        for i, (name, _, _, gets) in enumerate(plan):
            calls(i, name, CL_GET, gets, ("get", "out"), "Get")
    else:
        for i, (name, cps, sets, gets) in enumerate(plan):
            if i == len(plan) - 1:
                op(CL_RECORD)
            part(i, name, cps, sets)
            calls(i, name, CL_GET, gets, ("get", "out"), "Get")
    table = (ClOp * len(ops))(*[ClOp(**o) for o in ops])
    return table, wheres


def compiled_loop(lib, plan, arrays, jacobi, fmi3, bound, record_every, progress_every, pace, contiguous=True):
    """The compiled step loop, called as the Python one: ``loop(k_from, k_to, rec) -> (k, where, status, rec)``.

    bound: the Python loop's names (t0, h, big, row_bytes, row_stride, stop, progress, n_steps and, paced, the
    ``RealTime`` names: wall0 is read when the loop is called, after ``RealTime.enter``).
    Unsupported if the system needs what only the Python loop does (``contiguous`` false: rows built value by value).
    """
    if not contiguous:
        raise Unsupported("outputs that are not Real (a row built value by value)")
    table, wheres = operations(plan, arrays, jacobi, fmi3)
    state = ClRun(t0=bound["t0"], h=bound["h"], record_every=record_every, row=ctypes.addressof(bound["big"]),
                  row_bytes=bound["row_bytes"], row_stride=bound["row_stride"])
    stop, n_steps, progress = bound["stop"], bound["n_steps"], bound["progress"]

    def loop(k_from, k_to, rec):
        state.rec = rec
        if pace:
            state.pace, state.spin_ns = 1, SPIN_NS
            state.wall0_ns, state.step_ns = float(bound["wall0"]), float(bound["step_ns"])
            state.lateness = bound["lateness"].ctypes.data
        catch = threading.current_thread() is threading.main_thread()
        if catch:
            lib.comanip_loop_catch_signals(1)
        try:
            k = k_from
            while True:
                end = k_to
                if progress_every:  # back in Python after each step k with k % progress_every == 0
                    end = min(k_to, k + (-k) % progress_every + 1)
                if stop:  # a signal Python's handler took before the C loop caught it: one more step, as there
                    end = min(end, k + 1)
                outcome = lib.comanip_loop_run(table, len(table), ctypes.byref(state), k, end, int(end == k_to))
                k = state.k
                if outcome == CL_FAILED:
                    return (k, wheres[state.where], state.status, state.rec)
                if outcome == CL_STOPPED or stop:
                    return (k, "stop", 0, state.rec)
                if progress_every and k > k_from and (k - 1) % progress_every == 0:
                    progress(k - 1, n_steps)
                if k >= k_to:
                    return (k_to, None, 0, state.rec)
        finally:
            if catch:
                signum = lib.comanip_loop_signal()
                lib.comanip_loop_catch_signals(0)
                if signum:
                    stop.append(signum)

    loop.keep = (table, arrays, state)  # what the table's addresses point into lives as long as the loop
    return loop
