"""Benchmark (not a test): the HIL link's round trip on loopback and the lockstep co-simulation's speed,
for the comanip HIL protocol v1 and for DCP, side by side.

    python -m comanip.orchestrator.hil.bench [--protocol both|v1|dcp] [--stop-time 2] [--round-trips 20000]
                                             [--repeat 1] [--spin-us US] [--paced 0.5] [--srt 0.5]

Starts ``comanip target --port 0`` and ``comanip target --dcp --port 0`` (``hil.process``) and measures

1. the round trip of one step through the bridge's code, outside an FMU: v1 one STEP -> OUTPUT
   exchange (``hil_link.comanip_v1.Link``), DCP one non-real-time step (``hil_link.comanip_dcp.DcpLink``:
   DAT inputs, STC_do_step, STC_send_outputs: 3 datagrams out, 7 back): median, p90, p99, max in µs;
2. the paper scenario through the master with the bridge in place of the controller
   (ssp/comanip-hil.ssd, ``protocol`` 1 or 2) and, for comparison, with the in-process
   controller FMU (ssp/comanip.ssd): µs per macro step and real-time factor (simulated / wall
   time; 1 = real time);
3. with ``--paced S``: S seconds of the v1 HIL run paced to wall time (``comanip run
   --real-time``), and how many steps overran;
4. with ``--srt S``: S seconds of DCP soft real time: the bridge's link alone (a host with nothing
   else to do) and the whole co-simulation; the slave's late steps, the outputs late at the master,
   the steps at which the host was behind the slave's clock.

Figures depend on the machine and its load (printed); nothing here is asserted.
"""

import argparse
import math
import os
import time

from comanip.plant.time_grid import MACRO_STEP

__all__ = ["main", "round_trips", "dcp_round_trips"]

H = MACRO_STEP


def _samples(k):
    return math.pi / 6 + 1e-6 * k, 2 * math.pi / 3, 0.01, -0.02


def _timed_steps(link, n):
    """Times [s] of ``n`` STEP exchanges over a started-to-stopped ``link`` (after 200 warm-up steps),
    and its counters; the link is closed in any case."""
    try:
        link.start(0.0)
        clock = time.perf_counter
        times = []
        for k in range(n + 200):
            t0 = clock()
            link.step(k, k * H, H, *_samples(k))
            if k >= 200:
                times.append(clock() - t0)
        link.stop()
        return times, dict(link.counters)
    finally:
        link.close()


def round_trips(host, port, n, spin_s=None):
    """Round-trip times [s] of ``n`` v1 STEP exchanges (after 200 warm-up steps), and the link's counters."""
    from comanip.hil_link import comanip_v1 as hp

    kwargs = {} if spin_s is None else {"spin_s": spin_s}
    return _timed_steps(hp.Link(host, port, timeout_s=2.0, **kwargs), n)


def _dcp_link(host, port, op_mode, spin_s=None):
    from comanip.controller.interface import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS
    from comanip.hil_link import comanip_dcp as cd

    desc = cd.controller_description(CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, H, host, port)
    return cd.DcpLink(host, port, 2.0, 1, 0, desc, list(CONTROLLER_INPUTS), list(CONTROLLER_OUTPUTS),
                      op_mode=op_mode, spin_s=spin_s)


def dcp_round_trips(host, port, n, spin_s=None):
    """Times [s] of ``n`` DCP non-real-time steps (after 200 warm-up steps), and the master's counters."""
    from comanip.hil_link.dcp.constants import OpMode

    return _timed_steps(_dcp_link(host, port, OpMode.NRT, spin_s), n)


def dcp_srt(host, port, seconds, spin_s=None):
    """A host that does nothing but the link, ``seconds`` of DCP soft real time: (wall [s], the link)."""
    from comanip.hil_link.dcp.constants import OpMode

    link = _dcp_link(host, port, OpMode.SRT, spin_s)
    try:
        t0 = time.perf_counter()
        link.start(0.0)
        for k in range(int(round(seconds / H))):
            link.step(k, k * H, H, *_samples(k))
        wall = time.perf_counter() - t0
        link.stop()
        return wall, link
    finally:
        link.close()


def _percentile(sorted_values, p):
    return sorted_values[min(len(sorted_values) - 1, int(p / 100 * len(sorted_values)))]


def _stats(times):
    us = sorted(x * 1e6 for x in times)
    return (f"median {_percentile(us, 50):.1f} µs, p90 {_percentile(us, 90):.1f} µs, p99 {_percentile(us, 99):.1f} µs, "
            f"max {us[-1]:.0f} µs, mean {sum(us) / len(us):.1f} µs")


def _cosim(system, stop_time, parameters=None, real_time=False, log=None):
    from ..cosim.master import CoSimulation, MasterOptions

    with CoSimulation(system, MasterOptions(stop_time=stop_time, parameters=parameters or {},
                                            real_time=real_time)) as sim:
        result = sim.run()
    if log is not None:
        log.extend(sim.log)
    return result.info


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--protocol", choices=("both", "v1", "dcp"), default="both")
    parser.add_argument("--stop-time", type=float, default=2.0, help="simulated seconds per co-simulation (2)")
    parser.add_argument("--round-trips", type=int, default=20000, help="raw round trips to time (20000)")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--spin-us", type=float, default=None,
                        help="poll-without-sleeping time of both ends [µs] (default: v1 SPIN_S; DCP 200 µs master, "
                             "500 µs slave)")
    parser.add_argument("--paced", type=float, default=0.0, metavar="S",
                        help="also run S s of the v1 HIL system paced to wall time and count overruns")
    parser.add_argument("--srt", type=float, default=0.0, metavar="S",
                        help="also run S s of DCP soft real time (the link alone, then the co-simulation)")
    args = parser.parse_args(argv)

    from comanip.hil_link import comanip_v1 as hp

    from .. import SSP_DIR
    from ..fmu_build import fmu_paths
    from ..system.ssd import read_ssd
    from .process import TargetProcess

    fmu_paths()
    v1, dcp = args.protocol in ("both", "v1"), args.protocol in ("both", "dcp")
    spin_s = None if args.spin_us is None else args.spin_us * 1e-6
    v1_spin = hp.SPIN_S if spin_s is None else spin_s
    target_args = () if spin_s is None else ("--spin-us", repr(spin_s * 1e6))
    if spin_s is not None:  # the bridge inside the FMU reads the environment (v1)
        os.environ["COMANIP_HIL_SPIN_S"] = repr(spin_s)
    steps = int(round(args.stop_time / H))
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"comanip HIL benchmark: loopback UDP, comanip v{hp.VERSION} (spin {v1_spin * 1e6:g} µs both ends) and DCP "
          f"1.0 (comanip target --dcp); {os.cpu_count()} CPUs, load average {load}")
    hil = read_ssd(SSP_DIR / "comanip-hil.ssd")
    base = read_ssd(SSP_DIR / "comanip.ssd")
    t1 = TargetProcess(*target_args) if v1 else None
    t2 = TargetProcess("--dcp", *target_args) if dcp else None
    try:
        for i in range(args.repeat):
            if v1:
                times, counters = round_trips(t1.host, t1.port, args.round_trips, v1_spin)
                print(f"v1 round trip STEP->OUTPUT (run {i + 1}, {len(times)} steps): {_stats(times)}; "
                      f"retransmits {counters['retransmits']}")
            if dcp:
                times, counters = dcp_round_trips(t2.host, t2.port, args.round_trips, spin_s)
                print(f"DCP NRT step, 10 datagrams (run {i + 1}, {len(times)} steps): {_stats(times)}")
            info_base = _cosim(base, args.stop_time)
            per_base = info_base["wall_time_s"] / steps * 1e6
            print(f"in-process controller FMU (run {i + 1}):        {per_base:7.1f} µs/step, "
                  f"real-time factor {info_base['real_time_factor']:.3f} ({args.stop_time:g} s paper scenario)")
            for on, name, t, protocol in ((v1, "v1", t1, 1), (dcp, "DCP NRT", t2, 2)):
                if not on:
                    continue
                info = _cosim(hil, args.stop_time, {"Controller.port": t.port, "Controller.protocol": protocol})
                per = info["wall_time_s"] / steps * 1e6
                print(f"lockstep co-simulation, bridge {name:<7} (run {i + 1}): {per:7.1f} µs/step, real-time factor "
                      f"{info['real_time_factor']:.3f}; the link adds {per - per_base:.1f} µs/step")
        if v1 and args.paced > 0:
            info = _cosim(hil, args.paced, {"Controller.port": t1.port}, real_time=True)
            print(f"v1 paced to wall time ({args.paced:g} s, bridge + target): {info['overruns']} of {info['steps']} "
                  f"steps overran (more than one macro step behind), wall {info['wall_time_s']:.3f} s, "
                  f"real-time factor {info['real_time_factor']:.3f}")
        if dcp and args.srt > 0:
            mark = t2.mark()
            wall, link = dcp_srt(t2.host, t2.port, args.srt, spin_s)
            line = t2.wait_for(r"ended after (\d+) steps \(soft real time: (\d+) steps late", 10, mark)
            print(f"DCP SRT, the link alone ({args.srt:g} s): wall {wall:.3f} s for {link.steps} host steps; slave "
                  f"{line.group(1)} steps, {line.group(2)} late by more than h/2; at the master "
                  f"{link.counters['late_outputs']} outputs late (max {link.master.max_late_s * 1e3:.2f} ms), host "
                  f"behind the clock at {link.host_late} steps, {link.skipped} outputs skipped")
            from ..cosim.master import SimulationError

            for mode in (1, 0):
                log, mark = [], t2.mark()
                try:
                    info = _cosim(hil, args.srt, {"Controller.port": t2.port, "Controller.protocol": 2,
                                                  "Controller.dcp_op_mode": 1, "Controller.mode": mode}, log=log)
                except SimulationError as exc:
                    print(f"DCP SRT co-simulation, mode {mode} ({args.srt:g} s): failed: {exc}")
                    t2.wait_for(r"ended after \d+ steps", 10, mark)
                    continue
                text = next(m for n, s, m in log if n == "Controller" and "counters=" in m).split(" counters=")[0]
                line = t2.wait_for(r"ended after (\d+) steps \(soft real time: (\d+) steps late", 10, mark)
                print(f"DCP SRT co-simulation, mode {mode} ({args.srt:g} s): wall {info['wall_time_s']:.3f} s, "
                      f"real-time factor {info['real_time_factor']:.3f}; slave {line.group(1)} steps for "
                      f"{info['steps']} host steps, {line.group(2)} late; bridge: "
                      f"{text.split('; soft real time: ')[1].split('; DCP master')[0]}")
    finally:
        for t in (t1, t2):
            if t is not None:
                t.stop()
    if v1:
        counters = t1.counters()
        print(f"v1 target: {counters['steps']} steps computed, {counters['duplicates_answered']} repeats answered "
              f"from the cache, {sum(counters[r] for r in hp.DROP_REASONS if r in counters)} datagrams dropped")
    if dcp:
        counters = t2.counters()
        print(f"DCP target: {counters['steps']} steps computed, {counters['nacks']} refusals, "
              f"{sum(v for k, v in counters.items() if k in _DCP_DROPS)} datagrams dropped")


_DCP_DROPS = ("short", "oversized", "bad_type", "bad_length", "bad_value", "unexpected", "wrong_receiver",
              "unknown_data_id", "data_not_allowed", "data_bad_length", "stale_data")

if __name__ == "__main__":
    main()
