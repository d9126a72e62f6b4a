"""Hostile arguments to the Python API (``comanip.simulate``), one row per case (issue 31, items 6 and 10).

Each case: ``id``; ``kwargs`` for ``comanip.simulate`` (run in a fresh working folder holding the user's
files ``USER_FILES``); ``words`` that the one-line ``comanip.UserError`` must contain, the first naming the
keyword as the caller wrote it (``stop_time``, never the CLI's ``--stop-time``).  The runner
(tests/test_api_gallery.py) also checks that nothing else is raised (no TypeError, AttributeError,
OverflowError: a traceback the caller cannot act on), that the user's files are all there, unchanged, and that
nothing is written beside them.
"""

__all__ = ["CASES", "USER_FILES"]

USER_FILES = {"paper.ssv": "my own notes, not a parameter set", "es.csv": "my own table", "p": "x", "a": "y"}


def _case(id, words, **kwargs):
    return {"id": id, "kwargs": kwargs, "words": list(words)}


CASES = [
    _case("ssv-a-string-is-one-file", ["ssv paper.ssv"], ssv="paper.ssv", stop_time=0.01),
    _case("ssv-a-list-with-a-number", ["ssv[1]=3", "a path"], ssv=["paper.ssv", 3], stop_time=0.01),
    _case("stop-time-a-string", ["stop_time='0.01'", "a number"], stop_time="0.01"),
    _case("stop-time-true", ["stop_time=True", "not bool"], stop_time=True),
    _case("step-a-string", ["step='1e-4'", "a number"], step="1e-4", stop_time=0.01),
    _case("output-every-a-fraction", ["output_every=2.5", "an integer"], output_every=2.5, stop_time=0.01),
    _case("output-every-true", ["output_every=True", "an integer"], output_every=True, stop_time=0.01),
    _case("parameters-key-a-number", ["parameters", "key 1", "'Component.parameter'"], parameters={1: 2},
          stop_time=0.01),
    _case("parameters-key-without-a-component", ["parameters", "key 'Phi'"], parameters={"Phi": 2.0}, stop_time=0.01),
    _case("parameters-a-list", ["parameters=", "a mapping"], parameters=[("Controller.Phi", 2.0)], stop_time=0.01),
    _case("parameters-value-a-list", ["parameters['Controller.Phi']", "a number"],
          parameters={"Controller.Phi": [2.0]}, stop_time=0.01),
    _case("ssp-a-number", ["ssp=42", "a path"], ssp=42, stop_time=0.01),
    _case("mode-unknown", ["mode='fast'"], mode="fast", stop_time=0.01),
    _case("stop-time-not-whole-steps", ["stop_time 0.00015", "whole number of steps"], stop_time=0.00015),
    _case("stop-time-nan", ["stop_time nan", "finite"], stop_time=float("nan")),
    _case("output-every-beyond-the-run", ["output_every 1000", "more than the run's 100 steps"], output_every=1000,
          stop_time=0.01),
    _case("cycle-of-1e300-seconds", ["parameters['Controller.T']", "no run completes"],
          parameters={"Controller.T": 1e300}, stop_time=0.01),
    _case("integer-given-a-fraction", ["parameters['Plant.substeps']", "must be an integer"],
          parameters={"Plant.substeps": 2.5}, stop_time=0.01),
]
