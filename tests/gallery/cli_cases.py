"""Malformed and hostile input to the ``comanip`` command line, one row per case (issue 12, the CLI's part).

Each case in ``CASES`` is a dict:

* ``id``: a short name (the pytest id);
* ``argv``: the arguments after ``comanip``, run in a fresh, empty working folder (relative paths land
  there; a case's output folder is ``out``);
* ``status``: the exit status expected (2: a user error);
* ``words``: texts the one line on stderr must contain; the first names the option, file or parameter;
* ``absent``: paths (relative to the working folder) that must not exist afterwards;
* ``files`` (optional): {relative path: str or bytes} written into the working folder first;
  ``links`` (optional): {relative path: target} symbolic links made there; ``fifos``: FIFOs made there;
* ``setup`` (optional): a condition the runner creates: ``"readonly-out"`` (the folder ``ro`` cannot be
  written: a read-only mount, or mode 0555 for a user other than root), ``"full-disk"`` (``full`` is a
  256 KiB file system: the CSV does not fit), ``"file-size-limit"`` (RLIMIT_FSIZE of 512 KiB: writing the
  CSV fails as on a full disk).  A runner that cannot create it skips the case.

* ``setup`` also: ``"full-disk-filled"`` (``full`` a 256 KiB file system with ~8 KiB left, after the case's
  ``full_files`` were written on it), ``"concurrent-run"`` (a first ``comanip run --out out`` holds its
  lock while the case runs; ``{first_pid}`` in ``words`` is its PID);
* ``devices`` (optional): {relative path: (major, minor)} character devices made there (root only);
  ``planted_links``: {prefix: n} links ``<prefix><pid>`` -> ``../victim.txt`` for the next n process IDs (where
  a predictable temporary name would be); ``notes``: prefixes of progress lines allowed on stderr before the
  one error line (the sweep's); ``outputs``: more folders the command may write into.

Every runner also asserts, for every case: exactly one line on stderr, no traceback, every file that was
in the working folder before (the user's) still there and unchanged, nothing in the working folder but the
case's own files and ``out``, no temporary file or folder left (TMPDIR is the runner's own), and no
complete-looking result (no ``<mode>.csv``, no metrics.json saying "complete").  A case of ``status`` 0
(``KEEPS``: a run beside the user's files that must succeed) has no line on stderr, its ``words`` on
stdout, and its results; the user's files stay as they were all the same.
Cases that need a type check of an SSV/SSD against an FMU (e.g. an SSV Boolean for a Real parameter)
belong to the system readers' gallery, not here.
"""

__all__ = ["CASES", "KEEPS", "SHORT", "run_case"]

SHORT = ["--mode", "es", "--stop-time", "0.01", "--no-plots", "--out", "out"]  # a run that would be quick

_SSD_HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription '
             'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="x">'
             '<ssd:System name="x"/>')


def _ssd(experiment):
    return f"{_SSD_HEAD}{experiment}</ssd:SystemStructureDescription>\n"


_SSV = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet '
        'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p">'
        '<ssv:Parameters>{}</ssv:Parameters></ssv:ParameterSet>\n')
_ENTITIES = ('<?xml version="1.0"?>\n<!DOCTYPE lol [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;">]>\n'
             + _SSV.split("\n", 1)[1].replace("{}", "<ssv:Parameter name='&lol2;'><ssv:Real value='1'/>"
                                                    "</ssv:Parameter>"))


def _run(*args):
    return ["run", *args]


def _case(id, argv, words, status=2, absent=("out",), **extra):
    return {"id": id, "argv": list(argv), "status": status, "words": list(words), "absent": list(absent), **extra}


CASES = [
    # ------------------------------------------------------------------ the experiment (issue 12, item 9)
    _case("stop-time-nan", _run("--stop-time", "nan", "--no-plots", "--out", "out"), ["--stop-time", "finite"]),
    _case("stop-time-inf", _run("--stop-time", "inf", "--no-plots", "--out", "out"), ["--stop-time", "finite"]),
    _case("stop-time-negative", _run("--stop-time", "-1", "--out", "out"), ["--stop-time", "> 0"]),
    _case("stop-time-below-one-step", _run("--stop-time", "1e-9", "--out", "out"), ["--stop-time", "longer"]),
    _case("stop-time-not-whole-steps", _run("--stop-time", "0.00015", "--out", "out"),
          ["--stop-time", "whole number of steps"]),
    _case("step-nan", _run("--step", "nan", "--out", "out"), ["--step", "finite"]),
    _case("step-inf", _run("--step", "inf", "--out", "out"), ["--step", "finite"]),
    _case("step-zero", _run("--step", "0", "--out", "out"), ["--step", "> 0"]),
    _case("step-longer-than-run", _run("--step", "0.5", "--stop-time", "0.1", "--out", "out"),
          ["--step", "longer than the run"]),
    _case("step-too-small", _run("--step", "1e-15", "--out", "out"), ["--step", "more than 1e+09"]),
    _case("step-size-alias-nan", _run("--step-size", "nan", "--out", "out"), ["--step", "finite"]),
    _case("stop-time-not-a-number", _run("--stop-time", "soon", "--out", "out"), ["--stop-time", "invalid float"]),
    _case("ssd-start-time-nan", _run("--ssp", "nan_start.ssd", "--out", "out"), ["nan_start.ssd", "startTime"],
          files={"nan_start.ssd": _ssd('<ssd:DefaultExperiment startTime="nan" stopTime="1"/>')}),
    _case("ssd-without-a-step", _run("--ssp", "no_step.ssd", "--out", "out"), ["no_step.ssd", "step"],
          files={"no_step.ssd": _ssd('<ssd:DefaultExperiment startTime="0" stopTime="1"/>')}),
    # ------------------------------------------------------------------ output options (issue 14, items 8 and 11)
    _case("output-every-zero", _run(*SHORT, "--output-every", "0"), ["--output-every", ">= 1"]),
    _case("output-every-not-an-integer", _run(*SHORT, "--output-every", "1e3"), ["--output-every", "invalid int"]),
    _case("output-interval-not-a-multiple", _run(*SHORT, "--output-interval", "1.5e-4"),
          ["--output-interval", "whole multiple"]),
    _case("output-interval-longer-than-run", _run(*SHORT, "--output-interval", "10"),
          ["--output-interval", "longer than the run"]),
    _case("output-interval-negative", _run(*SHORT, "--output-interval=-1ms"), ["--output-interval", "> 0"]),
    _case("output-interval-bad-unit", _run(*SHORT, "--output-interval", "3 parsecs"), ["--output-interval", "units"]),
    _case("output-file-with-both-modes", _run("--stop-time", "0.01", "--output-file", "out/x.csv"),
          ["--output-file", "one mode"]),
    # ------------------------------------------------------------ parameters (issue 12 item 8; issue 14 items 3, 4, 12)
    _case("substeps-1e9", _run(*SHORT, "--set", "Plant.substeps=1e9"), ["Plant.substeps", "[1, 1000]"]),
    _case("substeps-beyond-int32", _run(*SHORT, "--set", "Plant.substeps=3000000000"),
          ["Plant.substeps", "32-bit"]),
    _case("p-above-its-max", _run(*SHORT, "--set", "Controller.p=9"), ["Controller.p", "[1, 5]"]),
    _case("phi-negative", _run(*SHORT, "--set", "Controller.Phi=-1"), ["Controller.Phi", ">= 0"]),
    _case("t0-refused-by-the-fmu", _run(*SHORT, "--set", "Controller.T0=0.0123"),
          ["--set Controller.T0=0.0123", "0 < T0 < T", "at initialisation"]),
    _case("t-default-t0-too-long", _run(*SHORT, "--set", "Controller.T=0.004"), ["Controller.T0", "T = 0.004"]),
    _case("real-given-a-boolean", _run(*SHORT, "--set", "Controller.Phi=true"), ["Controller.Phi", "is a Real"]),
    _case("real-nan", _run(*SHORT, "--set", "Plant.l1=nan"), ["Plant.l1", "finite"]),
    _case("integer-given-a-fraction", _run(*SHORT, "--set", "Plant.substeps=2.5"),
          ["Plant.substeps", "is an Integer"]),
    _case("mode-against-set", _run(*SHORT, "--set", "Controller.mode=0"), ["Controller.mode=0", "--mode es"]),
    _case("mode-out-of-range", _run("--stop-time", "0.01", "--out", "out", "--set", "Controller.mode=2"),
          ["Controller.mode", "[0, 1]"]),
    _case("h-pinned-does-not-divide-step", _run(*SHORT, "--set", "Controller.h=3e-4"),
          ["Controller.h", "does not divide"]),
    _case("h-pinned-against-step", _run(*SHORT, "--step", "2e-4", "--set", "Controller.h=3e-4"),
          ["Controller.h", "--step 0.0002"]),
    _case("step-breaks-the-cycle", _run(*SHORT, "--step", "3e-4", "--stop-time", "0.03"),
          ["Controller.T", "whole multiple of the macro step h = 0.0003"]),
    _case("unknown-component", _run(*SHORT, "--set", "Robot.l1=1"), ["Robot", "no component"]),
    _case("unknown-parameter", _run(*SHORT, "--set", "Controller.gain=1"), ["Controller", "'gain'"]),
    _case("assignment-without-value", _run(*SHORT, "--set", "Controller.T0"), ["Controller.T0", "expected"]),
    _case("start-values-odd", _run(*SHORT, "--start-values", "Controller.Phi"), ["--start-values", "pairs"]),
    _case("start-values-out-of-range", _run(*SHORT, "--start-values", "Controller.p", "0"),
          ["--start-values Controller.p 0", "[1, 5]"]),
    # ------------------------------------------------------------------ parameter sets (issue 12, item 10)
    _case("ssv-malformed", _run(*SHORT, "--ssv", "bad.ssv"), ["bad.ssv", "malformed"],
          files={"bad.ssv": "<ssv:ParameterSet><unclosed>"}),
    _case("ssv-binary", _run(*SHORT, "--ssv", "junk.ssv"), ["junk.ssv"],
          files={"junk.ssv": bytes(range(256)) * 64}),
    _case("ssv-entities", _run(*SHORT, "--ssv", "lol.ssv"), ["lol.ssv", "ENTITY"], files={"lol.ssv": _ENTITIES}),
    _case("ssv-oversized", _run(*SHORT, "--ssv", "big.ssv"), ["big.ssv", "larger than"],
          files={"big.ssv": _SSV.format("<!--" + "x" * (17 * 1024 * 1024) + "-->")}),
    _case("ssv-a-folder", _run(*SHORT, "--ssv", "folder.ssv"), ["folder.ssv", "not a regular file"],
          files={"folder.ssv/keep": ""}),
    _case("ssv-a-device", _run(*SHORT, "--ssv", "/dev/zero"), ["/dev/zero", "not a regular file"]),
    _case("ssv-missing", _run(*SHORT, "--ssv", "missing.ssv"), ["missing.ssv", "no such file"]),
    _case("ssv-unknown-component", _run(*SHORT, "--ssv", "robot.ssv"), ["robot.ssv", "'Robot.l1'"],
          files={"robot.ssv": _SSV.format("<ssv:Parameter name='Robot.l1'><ssv:Real value='1'/></ssv:Parameter>")}),
    _case("ssv-out-of-range", _run(*SHORT, "--ssv", "p.ssv"), ["--ssv p.ssv", "Controller.p", "[1, 5]"],
          files={"p.ssv": _SSV.format("<ssv:Parameter name='Controller.p'><ssv:Integer value='77'/></ssv:Parameter>")}),
    # ------------------------------------------------------------------ the system file
    _case("ssp-missing", _run(*SHORT, "--ssp", "missing.ssp"), ["missing.ssp", "no such file"]),
    _case("ssp-a-folder", _run(*SHORT, "--ssp", "folder.ssp"), ["folder.ssp", "not a regular file"],
          files={"folder.ssp/keep": ""}),
    _case("hil-and-ssp", _run(*SHORT, "--hil", "--ssp", "x.ssp"), ["--hil", "--ssp"]),
    _case("mode-on-a-system-without-modes", _run("--mode", "es", "--out", "out", "--ssp", "empty.ssd"),
          ["--mode es", "no Controller.mode"],
          files={"empty.ssd": _ssd('<ssd:DefaultExperiment startTime="0" stopTime="0.01"/>'
                                   .replace("/>", "><ssd:Annotations><ssc:Annotation "
                                            "xmlns:ssc='http://ssp-standard.org/SSP1/SystemStructureCommon' "
                                            "type='com.opensimulationplatform'><osp:Algorithm xmlns:osp="
                                            "'http://opensimulationplatform.com/SSP/OSPAnnotations'>"
                                            "<osp:FixedStepAlgorithm baseStepSize='1e-4'/></osp:Algorithm>"
                                            "</ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>"))}),
    # ------------------------------------------------------------------ where results go (issue 12, item 7)
    _case("out-is-a-file", _run(*SHORT[:-1], "afile"), ["--out afile", "is a file"], absent=[],
          files={"afile": "not a folder"}),
    _case("out-below-a-file", _run(*SHORT[:-1], "afile/out"), ["--out afile/out", "afile is a file"],
          absent=["afile/out"], files={"afile": "not a folder"}),
    _case("output-file-below-a-file", _run("--mode", "es", "--stop-time", "0.01", "--output-file", "afile/x.csv"),
          ["--output-file afile/x.csv", "is a file"], absent=[], files={"afile": "not a folder"}),
    _case("out-read-only", _run(*SHORT[:-1], "ro/out"), ["ro/out", "cannot write"], absent=["ro/out"],
          setup="readonly-out"),
    _case("disk-full-while-writing", _run("--mode", "es", "--stop-time", "0.3", "--no-plots", "--out", "full/out"),
          ["full/out/es.csv", "No space left on device"], absent=["full/out/es.csv", "full/out/metrics.json"],
          setup="full-disk"),
    _case("file-too-large-while-writing", _run("--mode", "es", "--stop-time", "0.3", "--no-plots", "--out", "out"),
          ["out/es.csv", "cannot write"], absent=["out/es.csv", "out/metrics.json"], setup="file-size-limit"),
    # ------------------------------------------------------ the user's files in the output folder (issue 24, 1-4, 9)
    _case("metrics-json-forged", _run(*SHORT), ["--out out", "out/metrics.json", "not the record of a comanip run"],
          absent=[], files={"out/thesis.tex": "years of work",
                            "out/metrics.json": '{"provenance":{"files":["thesis.tex"]}}'}),
    _case("metrics-json-a-fifo", _run(*SHORT), ["--out out", "out/metrics.json", "a FIFO"], absent=[],
          fifos=["out/metrics.json"]),
    _case("metrics-json-to-dev-zero", _run(*SHORT), ["--out out", "out/metrics.json", "a symbolic link"], absent=[],
          links={"out/metrics.json": "/dev/zero"}),
    _case("output-file-beside-the-users-figure", ["run", "--mode", "es", "--stop-time", "0.01",
                                                  "--output-file", "out/my.csv"],
          ["--output-file out/my.csv", "out/fig7_displacement.png", "comanip does not replace it"], absent=[],
          files={"out/baseline.csv": "mine", "out/run.csv": "mine", "out/fig7_displacement.png": "mine"}),
    _case("out-holds-the-users-es-csv", _run(*SHORT), ["--out out", "out/es.csv", "not a file of the previous"],
          absent=[], files={"out/es.csv": "my own es.csv"}),
    _case("output-file-is-the-ssv", _run("--mode", "es", "--stop-time", "0.01", "--no-plots", "--ssv", "p.ssv",
                                         "--output-file", "p.ssv"),
          ["--output-file p.ssv", "this run's input (--ssv p.ssv)"], absent=[],
          files={"p.ssv": _SSV.format("<ssv:Parameter name='Controller.Phi'><ssv:Real value='2'/></ssv:Parameter>")}),
    _case("output-file-is-metrics-json", _run("--mode", "es", "--stop-time", "0.01", "--output-file",
                                              "out/metrics.json"), ["--output-file out/metrics.json", "record"]),
    _case("out-a-symlink-loop", _run(*SHORT[:-1], "loop"), ["--out loop", "symbolic link that leads nowhere"],
          absent=[], links={"loop": "loop"}),
    _case("out-a-dangling-symlink", _run(*SHORT[:-1], "dangling"), ["--out dangling", "leads nowhere"], absent=[],
          links={"dangling": "nowhere"}),
    # ------------------------------------------------------------------ other commands
    _case("info-unknown-component", ["info", "Robot"], ["Robot", "components: Plant, Human, Controller"], absent=[]),
    _case("info-missing-fmu", ["info", "nothing.fmu"], ["nothing.fmu", "no such file"], absent=[]),
    _case("info-not-an-fmu", ["info", "junk.fmu"], ["junk.fmu", "not a readable FMU"], absent=[],
          files={"junk.fmu": b"PK\x03\x04 not really a zip"}),
    _case("unpack-onto-a-file", ["ssp", "unpack", "x.ssp", "existing"], ["existing", "not a folder"], absent=[],
          files={"x.ssp": b"", "existing": "a file"}),
    _case("unpack-below-a-file", ["ssp", "unpack", "x.ssp", "existing/dest"], ["existing", "is a file"],
          absent=["existing/dest"], files={"x.ssp": b"", "existing": "a file"}),
    _case("pack-below-a-file", ["ssp", "pack", "--out", "existing/x.ssp"], ["existing", "is a file"],
          absent=["existing/x.ssp"], files={"existing": "a file"}),
    _case("unknown-option", ["run", "--frobnicate", "1", "--out", "out"], ["unrecognized arguments: --frobnicate"]),
]

# ------------------------------------------------------------------ one safe writer (issue 31, items 1-5 and 11)
_SPEC = 'stop_time = 0.01\n[[axis]]\nname = "Plant.m_final"\nvalues = [5.0, 10.0]\n'
_SWEEP_NOTES = ("sweep: ",)


def _sweep(*args):
    return ["sweep", "s.toml", "--in-process", "--workers", "1", "--no-progress", *args]


def _record(files):
    """A previous comanip run's metrics.json listing ``files`` {name: text} with their size and SHA-256."""
    import hashlib
    import json

    records = [{"name": n, "size": len(t.encode()), "sha256": hashlib.sha256(t.encode()).hexdigest()}
               for n, t in files.items()]
    return json.dumps({"es": {"status": "complete"}, "provenance": {"run_id": "ab" * 16, "status": "complete",
                                                                   "comanip": {"version": "0.1.0"}, "files": records}})


_PREVIOUS = {"es.csv": '"time"\n0.0\n'}
_SAFE = [
    # item 1: a second run into a folder another run is writing
    _case("run-into-a-folder-another-run-writes", _run(*SHORT), ["--out out", "another comanip (PID {first_pid})"],
          absent=[], setup="concurrent-run"),
    # item 2: links at the names a predictable temporary had; the journal's name a dangling link
    _case("sweep-journal-a-dangling-link", _sweep("--out", "out/t.parquet"),
          ["out/t.partial.jsonl", "a symbolic link"], absent=["out/t.parquet"],
          files={"s.toml": _SPEC}, links={"out/t.partial.jsonl": "../outside.jsonl"}),
    _case("sweep-table-a-link-outside", _sweep("--out", "out/t.parquet", "--overwrite"),
          ["out/t.parquet", "a symbolic link"], absent=[], files={"s.toml": _SPEC, "victim.txt": "mine"},
          links={"out/t.parquet": "../victim.txt"}),
    # item 3: devices and FIFOs are never replaced
    _case("ssp-pack-onto-dev-full", ["ssp", "pack", "--out", "/dev/full"], ["/dev/full", "a character device"],
          absent=[]),
    _case("ssp-pack-onto-a-fifo", ["ssp", "pack", "--out", "out/x.ssp"], ["out/x.ssp", "a FIFO"], absent=[],
          fifos=["out/x.ssp"]),
    _case("ssp-repack-onto-dev-full", ["ssp", "repack", "unpacked", "--out", "/dev/full"],
          ["/dev/full", "a character device"], absent=[],
          files={"unpacked/SystemStructure.ssd": _ssd('<ssd:DefaultExperiment startTime="0" stopTime="1"/>')}),
    _case("target-write-dcpx-onto-dev-full", ["target", "--dcp", "--write-dcpx", "/dev/full"],
          ["/dev/full", "a character device"], absent=[]),
    _case("target-write-dcpx-over-the-users-file", ["target", "--dcp", "--write-dcpx", "notes.xml"],
          ["notes.xml", "not a dcpx file comanip wrote"], absent=[], files={"notes.xml": "<mine/>"}),
    _case("sweep-overwrite-onto-a-fifo", _sweep("--out", "out/t.parquet", "--overwrite"), ["out/t.parquet", "a FIFO"],
          absent=[], files={"s.toml": _SPEC}, fifos=["out/t.parquet"]),
    _case("sweep-overwrite-onto-a-device", _sweep("--out", "out/t.parquet", "--overwrite"),
          ["out/t.parquet", "a character device"], absent=[], files={"s.toml": _SPEC},
          devices={"out/t.parquet": (1, 7)}),
    _case("sweep-csv-onto-a-device", _sweep("--out", "out/t.parquet", "--csv"), ["out/t.csv", "a character device"],
          absent=["out/t.parquet"], files={"s.toml": _SPEC}, devices={"out/t.csv": (1, 7)}),
    _case("sweep-plot-figure-a-fifo", ["sweep", "plot", "t.partial.jsonl", "--metric", "amplification_x", "--figure",
                                       "fig.png"],
          ["fig.png", "a FIFO"], absent=[], fifos=["fig.png"],
          files={"t.partial.jsonl": '{"comanip_sweep": 1, "axes": ["Plant.m_final"], "inputs": ["Plant.m_final"], '
                                    '"points": 1}\n{"point": 0, "status": "ok", "Plant.m_final": 5.0, '
                                    '"amplification_x": 3.0}\n'}),
    # item 4: the user's files beside a table
    _case("sweep-csv-beside-the-users-csv", _sweep("--out", "out/mine.parquet", "--csv"),
          ["out/mine.csv", "not the CSV of the comanip table"], absent=["out/mine.parquet"],
          files={"s.toml": _SPEC, "out/mine.csv": "my own table"}),
    _case("sweep-overwrite-a-thesis", _sweep("--out", "out/thesis.parquet", "--overwrite"),
          ["out/thesis.parquet", "not a readable Parquet table", "comanip does not replace it"], absent=[],
          files={"s.toml": _SPEC, "out/thesis.parquet": "years of work", "out/thesis.csv": "and its data"}),
    # item 5: OS errors in the sweep and the run: one line, no traceback
    _case("sweep-read-only-folder", _sweep("--out", "ro/out/t.parquet"), ["--out ro/out/t.parquet", "cannot"],
          absent=["ro/out"], setup="readonly-out", files={"s.toml": _SPEC}),
    _case("sweep-out-below-a-file", _sweep("--out", "s.toml/t.parquet"), ["s.toml is a file, not a folder"],
          absent=[], files={"s.toml": _SPEC}),
    _case("sweep-out-below-a-link-loop", _sweep("--out", "loop/t.parquet"), ["loop", "leads nowhere"], absent=[],
          files={"s.toml": _SPEC}, links={"loop": "loop"}),
    _case("sweep-out-a-300-character-name", _sweep("--out", "out/" + "y" * 300 + ".parquet"),
          ["File name too long"], absent=["out"], files={"s.toml": _SPEC}),
    _case("sweep-out-1000-nested-folders", _sweep("--out", "out/" + "n/" * 1000 + "t.parquet"),
          ["--out out/n/n/"], absent=["out/n"], files={"s.toml": _SPEC}),
    _case("sweep-journal-a-folder", _sweep("--out", "out/t.parquet"), ["out/t.partial.jsonl", "a folder"],
          absent=["out/t.parquet"], files={"s.toml": _SPEC, "out/t.partial.jsonl/keep": ""}),
    _case("sweep-table-a-folder", _sweep("--out", "out/t.parquet"), ["out/t.parquet", "a folder"], absent=[],
          files={"s.toml": _SPEC, "out/t.parquet/keep": ""}),
    _case("sweep-full-disk", _sweep("--out", "full/out/t.parquet"), ["full/out/t.parquet", "No space left"],
          absent=["full/out/t.parquet"], setup="full-disk-filled", files={"s.toml": _SPEC}, notes=_SWEEP_NOTES),
    _case("run-out-of-4000-characters", _run(*SHORT[:-1], "out/" + "a/" * 2000), ["--out out/a/a/", "cannot"],
          absent=["out"]),
    _case("run-output-file-of-246-characters", _run("--mode", "es", "--stop-time", "0.01", "--no-plots",
                                                    "--output-file", "out/" + "x" * 246 + ".csv"),
          ["File name too long"], absent=["out"]),
    # item 11: a full disk keeps the previous complete results; a build on a full disk leaves no temporary
    _case("full-disk-run-keeps-the-previous-results", _run("--mode", "es", "--stop-time", "0.3", "--no-plots",
                                                           "--out", "full/out"),
          ["full/out/", "No space left on device"], absent=[], setup="full-disk-filled",
          full_files={"full/out/es.csv": _PREVIOUS["es.csv"], "full/out/metrics.json": _record(_PREVIOUS)}),
    _case("build-onto-a-full-disk", ["build", "--out", "full/fmus", "--force"], ["No space left on device"],
          absent=[], setup="full-disk-filled", outputs=["full"]),
]

# ------------------------------------------------------------------ the hostile round's limits (issue 31, items 6-9)
def _axis_spec(axis):
    return f'stop_time = 0.01\n[[axis]]\n{axis}\n'


_HOSTILE = [
    # item 6: a cycle that no run completes (an OverflowError after es.csv was written), refused before any work
    _case("run-cycle-of-1e300-seconds", _run(*SHORT, "--set", "Controller.T=1e300"),
          ["--set Controller.T=1e300", "Controller.T = 1e+300 s", "no run completes"]),
    _case("run-cycle-of-1e20-seconds", _run(*SHORT, "--set", "Controller.T=1e20"),
          ["--set Controller.T=1e20", "more than 1e+09"]),
    _case("sweep-cycle-of-1e300-seconds", _sweep("--out", "out/t.parquet"),
          ["Controller.T = 1e+300 s", "no run completes"], absent=["out/t.parquet"],
          files={"s.toml": _axis_spec('name = "Controller.T"\nvalues = [1e300]')}),
    # item 6: design floquet's mass and --set, checked by the rule of every other command
    _case("floquet-mass-1e308", ["design", "floquet", "--mass", "1e308"], ["--mass 1e+308", "cannot be linearised"],
          absent=[]),
    _case("floquet-set-unknown-parameter", ["design", "floquet", "--set", "Controller.gain=1"],
          ["--set Controller.gain=1", "no parameter 'gain'"], absent=[]),
    _case("floquet-set-real-given-a-boolean", ["design", "floquet", "--set", "Controller.Phi=true"],
          ["--set Controller.Phi=true", "is a Real"], absent=[]),
    _case("floquet-set-integer-given-a-fraction", ["design", "floquet", "--set", "Controller.p=2.5"],
          ["--set Controller.p=2.5", "is an Integer"], absent=[]),
    _case("floquet-set-beyond-int32", ["design", "floquet", "--set", "Plant.substeps=3000000000"],
          ["--set Plant.substeps=3000000000", "32-bit"], absent=[]),
    _case("floquet-set-out-of-range", ["design", "floquet", "--set", "Controller.p=9"],
          ["--set Controller.p=9", "[1, 5]"], absent=[]),
    _case("floquet-set-unknown-component", ["design", "floquet", "--set", "Robot.l1=1"],
          ["--set Robot.l1=1", "no component 'Robot'"], absent=[]),
    # item 8: sizes refused before anything is built
    _case("sweep-grid-of-10-to-the-12-points", _sweep("--out", "out/t.parquet"),
          ["grid num = 1000000000000", "at most 1000000"], absent=["out"],
          files={"s.toml": _axis_spec('name = "Plant.m_final"\ngrid = {start = 1, stop = 4, num = 1000000000000}')}),
    _case("sweep-samples-10-to-the-12", _sweep("--out", "out/t.parquet"),
          ["[sampling] n = 1000000000000", "at most 1000000"], absent=["out"],
          files={"s.toml": _axis_spec('name = "Plant.m_final"\nrange = [5.0, 50.0]')
                 + '[sampling]\nmethod = "lhs"\nn = 1000000000000\n'}),
    _case("sweep-grids-whose-product-is-too-large", _sweep("--out", "out/t.parquet"),
          ["axis Plant.m_tau", "points so far: at most 1000000"], absent=["out"],
          files={"s.toml": _axis_spec('name = "Plant.m_final"\ngrid = {start = 1, stop = 4, num = 1000000}')
                 + '[[axis]]\nname = "Plant.m_tau"\nvalues = [1.0, 2.0]\n'}),
    _case("sweep-workers-beyond-the-cores", ["sweep", "s.toml", "--workers", "1000", "--no-progress", "--out",
                                             "out/t.parquet"], ["--workers 1000", "at most", "per core"],
          absent=["out"], files={"s.toml": _SPEC}),
    # item 9: axis names that are the table's own columns
    _case("sweep-axis-named-point", _sweep("--out", "out/t.parquet"), ["axis point", "the table's own columns"],
          absent=["out"], files={"s.toml": _axis_spec('name = "point"\nset = ["Plant.m_final"]\nvalues = [5.0]')}),
    _case("sweep-axis-named-status", _sweep("--out", "out/t.parquet"), ["axis status", "the table's own columns"],
          absent=["out"], files={"s.toml": _axis_spec('name = "status"\nscale = ["Plant.m_final"]\n'
                                                      'values = [1.0, 2.0]')}),
    _case("sweep-axis-named-like-a-metric-column", _sweep("--out", "out/t.parquet"),
          ["axis metric.x", "the table's own columns"], absent=["out"],
          files={"s.toml": _axis_spec('name = "metric.x"\nset = ["Plant.m_final"]\nvalues = [5.0]')}),
]
_SAFE += _HOSTILE
for _c in _SAFE:
    _c.setdefault("notes", _SWEEP_NOTES if _c["argv"][0] == "sweep" else ())
CASES += _SAFE

# runs that must succeed and keep every file of the user's in their folder (issue 24, item 2)
KEEPS = [
    # issue 31, item 2: links planted where a predictable temporary name would be (the next PIDs) stay links, and
    # the file outside the folder they point at is untouched
    _case("run-beside-links-at-old-temporary-names", _run(*SHORT), ["es: out/es.csv"], status=0, absent=[],
          files={"victim.txt": "outside the folder", "out/es.csv.tmp-1": "the user's"},
          planted_links={"out/es.csv.tmp-": 300, "out/metrics.json.tmp-": 300}),
    _case("output-file-beside-the-users-files", ["run", "--mode", "es", "--stop-time", "0.01", "--no-plots",
                                                 "--output-file", "out/my.csv"], ["es: out/my.csv"], status=0,
          absent=[], files={"out/baseline.csv": "mine", "out/run.csv": "mine", "out/fig7_displacement.png": "mine",
                            "out/es.partial.csv": "mine too"}),
    _case("out-beside-the-users-files", _run(*SHORT), ["es: out/es.csv"], status=0, absent=[],
          files={"out/thesis.tex": "years of work", "out/baseline.csv": "mine", "out/run.csv": "mine"}),
]


def run_case(case, tmp_path):
    """Run ``case`` and assert the gallery's promises (tests/gallery/cli_runner.py)."""
    from .cli_runner import run_case as run

    run(case, tmp_path)
