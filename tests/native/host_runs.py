"""One run per host and kind of FMU, shared by the whole test session (the ``host_runs`` fixture, tests/conftest.py).

A host's 10 s run of the paper scenario costs tens of seconds; the tests that compare it with our master,
check the paper's claims in it, or compare the native FMUs' run with the pythonfmu FMUs' run in the same host
all read the same run: ``host_runs.get(key, make)`` calls ``make()`` once per key (e.g. ``("libcosim",
"native")``) and returns its result from then on.  A ``make`` that skips or fails is tried again by the next
test that asks (and skips or fails there too).
"""

__all__ = ["HostRuns"]


class HostRuns:
    def __init__(self):
        self._runs = {}

    def get(self, key, make):
        """``make()``'s result, computed the first time ``key`` is asked for."""
        if key not in self._runs:
            self._runs[key] = make()
        return self._runs[key]

    def reference(self):
        """Our fmpy master on ssp/comanip.ssd (pythonfmu FMUs, paper.ssv), Jacobi, the paper's 10 s: rows t_0..t_N."""
        from tests.native.hosts_common import STEPS, jacobi_reference

        return self.get("jacobi-reference", lambda: jacobi_reference(STEPS))
