"""The master's hot loop: straight-line Python generated once per system and scheme.

A macro step of the paper scenario makes nine FMI calls; anything the master adds per
step (loops over instances, closures, list building for a result row, a ``c_double``
made per call) costs as much as the calls themselves.  So the master compiles the step, for
its system, into one function whose body is the calls written out in order (see
``loop_source``), with the arrays, value references and C functions bound as locals:

* **Gauss-Seidel**: per component in the order: copy the inputs from their sources'
  output arrays (nothing to copy where an input array *is* a slice of one source's
  outputs), fmi2Set<Type>, fmi2DoStep, fmi2Get<Type>; the row is recorded before the
  last component steps (docs/design.md, "What a result row at t_k holds").
* **Jacobi**: the row first; every component's set and doStep on the outputs of t_k;
  then every get.

Recording a row is one ``memmove`` of the contiguous array that holds every recorded
output (in column order) into the preallocated result; the time column is filled after
the run.  The generated function returns None at the end, or ``(k, where, status)`` for
the step k that failed (``where``: the component and the call), or ``(k, "stop", 0)``
when a stop was requested (``stop`` is a list the signal handler appends to).
"""

import ctypes

__all__ = ["loop_source", "compile_loop"]


def loop_source(plan, jacobi, pace, record_every, progress_every, contiguous=True, fmi3=()):
    """The Python source of ``loop(k_from, k_to, rec)`` for ``plan``; it returns (k, where, status, rec).

    plan: one entry per component in stepping order: (name, copies, sets, gets), with
    copies: [(kind, d0, d1, src, s0, s1, factor, offset)] (factor None: a slice copy),
    sets/gets: [kind]; the arrays are bound by ``compile_loop`` under names made from
    the component's index.  rec: the address of the next result row's first output.
    pace: the real-time variant, step k starts at wall0 + k step_ns on ``clock``
    (nanoseconds): it sleeps while the start is more than ``sleep_above`` ns away, then
    spins, and records each step's lateness [ns] (docs/real-time.md); a run that completes
    returns at the end of its last step, wall0 + k_to step_ns, not before.  contiguous: the
    row is one copy of the outputs array (else ``row_values()`` builds it).  fmi3: the indices of FMI 3.0
    components, whose C calls take what FMI 3.0 adds: fmi3Set/Get<Type> the values' count again, fmi3DoStep
    four results by reference (``sr_<i>_0`` .. ``sr_<i>_3``, bound like the arrays).
    """
    lines = [
        "def loop(k_from, k_to, rec):",
        "    k = k_from",
        "    for k in range(k_from, k_to):",
        "        t = t0 + k * h",
        "        ct.value = t",
    ]
    if pace:
        lines += [
            "        due = wall0 + k * step_ns",
            "        wait = due - clock()",
            "        if wait > sleep_above:",
            "            sleep((wait - sleep_above // 2) * 1e-9)",
            "        now = clock()",
            "        while now < due:",
            "            now = clock()",
            "        lateness[k] = now - due",
        ]

    def record():
        out = [f"        if k % {record_every} == 0:" if record_every > 1 else "        if True:"]
        if contiguous:
            out.append("            memmove(rec, big, row_bytes)")
        else:
            out.append("            rows_out.append(row_values())")
        return out + ["            rec += row_stride"]

    def copies(i, entries):
        out = []
        for j, (_, d0, d1, _, s0, s1, factor, _) in enumerate(entries):
            if factor is None:
                out.append(f"        in_{i}_{j}[{d0}:{d1}] = src_{i}_{j}[{s0}:{s1}]")
            else:
                out.append(f"        in_{i}_{j}[{d0}] = src_{i}_{j}[{s0}] * factor_{i}_{j} + offset_{i}_{j}")
        return out

    def call(i, name, what, text):
        return [f"        st = {text}", "        if st > 1:", f"            return (k, {name + ' ' + what!r}, st, rec)"]

    def sets(i, name, kinds):
        out = []
        for kind in kinds:
            count = f", nin_{i}_{kind}" if i in fmi3 else ""
            out += call(i, name, f"fmi2Set{kind}", f"set_{i}_{kind}(comp_{i}, invr_{i}_{kind}, nin_{i}_{kind}, "
                                                   f"inval_{i}_{kind}{count})")
        return out

    def do_step(i, name):
        results = f", sr_{i}_0, sr_{i}_1, sr_{i}_2, sr_{i}_3" if i in fmi3 else ""
        return call(i, name, "fmi2DoStep", f"step_{i}(comp_{i}, ct, ch, 1{results})")

    def gets(i, name, kinds):
        out = []
        for kind in kinds:
            count = f", nout_{i}_{kind}" if i in fmi3 else ""
            out += call(i, name, f"fmi2Get{kind}", f"get_{i}_{kind}(comp_{i}, outvr_{i}_{kind}, nout_{i}_{kind}, "
                                                   f"outval_{i}_{kind}{count})")
        return out

    if jacobi:
        lines += record()
        for i, (name, cps, st, _) in enumerate(plan):
            lines += copies(i, cps) + sets(i, name, st) + do_step(i, name)
        for i, (name, _, _, gt) in enumerate(plan):
            lines += gets(i, name, gt)
    else:
        last = len(plan) - 1
        for i, (name, cps, st, gt) in enumerate(plan):
            if i == last:
                lines += record()
            lines += copies(i, cps) + sets(i, name, st) + do_step(i, name) + gets(i, name, gt)
    lines += [
        "        if stop:",
        "            return (k + 1, 'stop', 0, rec)",
    ]
    if progress_every:
        lines += [f"        if k % {progress_every} == 0:", "            progress(k, n_steps)"]
    if pace:  # the last step lasts its h too: a paced run ends at t_n's deadline, never ahead of the wall clock
        lines += [
            "    due = wall0 + k_to * step_ns",
            "    while clock() < due:",
            "        pass",
        ]
    lines.append("    return (k_to, None, 0, rec)")
    return "\n".join(lines) + "\n"


def compile_loop(plan, arrays, jacobi, pace, record_every, progress_every, bound, contiguous=True, fmi3=()):
    """Compile ``loop_source`` with ``arrays`` (the per-component names it uses) and ``bound`` (t0, h, ...)."""
    source = loop_source(plan, jacobi, pace, record_every, progress_every, contiguous, fmi3)
    # ct: the communication point handed to doStep, one C double set each step (the call takes its value)
    namespace = dict(bound, **arrays, ct=ctypes.c_double(), memmove=ctypes.memmove)
    exec(compile(source, "<comanip master loop>", "exec"), namespace)  # noqa: S102 - our own generated source
    return namespace["loop"], source
