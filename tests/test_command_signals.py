"""The signal rule of the ``comanip`` process (comanip/command.py, docs/commands.md "Exit statuses") at the moments
a run's own handling does not cover: while the command's modules load and while its command line is parsed.

Each case is a ``comanip`` process that sends itself the signal at that moment (an import hook, a parser
hook), so the moment is exact; benchmarks/signal_stress.py sends signals at random moments instead.
"""

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = """
import builtins, os, signal, sys
import comanip.command, comanip.orchestrator.errors  # noqa: F401 (loaded before the hook)
OUT = sys.argv[1]

def send():
    os.kill(os.getpid(), signal.{sig})
    for _ in range(10 ** 6):  # the handler runs at the next bytecode boundary
        pass

class Thing:
    pass

def send_in_a_weakref_callback():  # where Python cannot raise: it would print "Exception ignored in ..."
    import weakref
    thing = Thing()
    ref = weakref.ref(thing, lambda r: send())
    del thing

# a module whose body gets the signal, and turns a KeyboardInterrupt into an ImportError as an extension module
# that imports as it initialises does (numpy: "PyCapsule_Import could not import module 'datetime'")
MODULE = (
    "import os, signal\\n"
    "try:\\n"
    "    os.kill(os.getpid(), signal.{sig})\\n"
    "    for _ in range(10 ** 6):\\n"
    "        pass\\n"
    "except KeyboardInterrupt as exc:\\n"
    "    raise ImportError('PyCapsule_Import could not import module') from exc\\n"
)

def send_in_a_module_body():
    folder = OUT + "_module"
    os.makedirs(folder)
    with open(os.path.join(folder, "signalled_module.py"), "w") as f:
        f.write(MODULE)
    sys.path.insert(0, folder)
    real("signalled_module")

if "{moment}".startswith("import"):
    real = builtins.__import__
    sends = {{"import": send, "import, in a weakref callback": send_in_a_weakref_callback,
             "import, in a module's body": send_in_a_module_body}}
    def hook(name, *args, **kwargs):
        if name == "comanip.orchestrator.cli":
            sends["{moment}"]()
        return real(name, *args, **kwargs)
    builtins.__import__ = hook
else:
    import comanip.orchestrator.cli as cli
    real_build = cli.build_parser
    def build():
        parser = real_build()
        send()
        return parser
    cli.build_parser = build
sys.argv = ["comanip", "run", "--mode", "es", "--stop-time", "0.01", "--out", OUT]
sys.exit(comanip.command.main())
"""


@pytest.mark.parametrize("moment", ["import", "import, in a weakref callback", "import, in a module's body",
                                    "parse"])
@pytest.mark.parametrize("sig, status", [("SIGTERM", 143), ("SIGINT", 130)])
def test_a_signal_before_the_run_begins_is_one_line_and_nothing_written(tmp_path, moment, sig, status):
    out = tmp_path / "res"
    proc = subprocess.run([sys.executable, "-c", SCRIPT.format(sig=sig, moment=moment), str(out)],
                          capture_output=True, text=True, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == status, proc.stderr
    assert len(lines) == 1 and f"interrupted by {sig} (nothing written)" in lines[0], proc.stderr
    assert not out.exists()


def test_a_signal_after_the_command_has_finished_changes_nothing():
    """The command returned its status: a signal now neither kills the process nor prints anything."""
    script = (
        "import os, signal, sys\n"
        "import comanip.command, comanip.orchestrator.cli as cli\n"
        "cli.main = lambda argv: 7\n"
        "status = comanip.command.main()\n"
        "os.kill(os.getpid(), signal.SIGTERM)\n"
        "os.kill(os.getpid(), signal.SIGINT)\n"
        "for _ in range(10 ** 6):\n"
        "    pass\n"
        "sys.exit(status)\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert (proc.returncode, proc.stderr) == (7, "")


@pytest.mark.slow  # a stress run: eight runs signalled at random moments
def test_signals_at_random_moments_of_a_run_end_cleanly(tmp_path):
    """A few rounds of benchmarks/signal_stress.py (which judges each outcome): all clean."""
    script = Path(__file__).resolve().parents[1] / "benchmarks" / "signal_stress.py"
    proc = subprocess.run([sys.executable, str(script), "--runs", "8", "--load", "1", "--stop-time", "0.5",
                           "--seed", "3"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and "clean: 8 of 8" in proc.stdout, proc.stdout + proc.stderr


def test_the_package_import_before_the_command_module_loads_nothing_else():
    """``python -m comanip`` imports the package ``comanip`` before ``comanip.command`` installs its handlers:
    that import loads no other module (``importlib.metadata`` for ``__version__`` took ~20 ms there, a window
    where Ctrl-C gave Python's own traceback), and the version is still there on first use."""
    code = ("import sys\nbefore = set(sys.modules)\nimport comanip\nprint(sorted(set(sys.modules) - before))\n"
            "print(comanip.__version__)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    new, version = proc.stdout.splitlines()
    assert new == "['comanip']" and version and version[0].isdigit(), proc.stdout + proc.stderr
