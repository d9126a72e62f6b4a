"""The FMI 2.0 shim's lazy start-up from several threads at once (issue 31, item 5).

The shim loads libpython, initialises it, loads pythonfmu's wrapper and fills its table of Python C API
functions on the first fmi2Instantiate, lazily.  These ran without a lock (``ensure_inner``; the ``py`` table
marked tried before it was filled), and pythonfmu's own fmi2Instantiate fails when threads run it at once
("findClass 'comanip_plant'").  A native host (tests/native/fmi2_threads_host.c) makes its first calls from
several threads at one barrier; every thread must instantiate, step and read the same output.
"""

import subprocess
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from tests.native.hostrun import clean_env
from tests.optional import c_compiler

NATIVE = Path(__file__).resolve().parent / "native"
H = 1e-4


@pytest.fixture(scope="module")
def threads_host(tmp_path_factory):
    import fmpy

    cc = c_compiler()
    exe = tmp_path_factory.mktemp("threads_host") / "fmi2_threads_host"
    subprocess.run([cc, "-O2", "-Wall", "-Wextra", "-Werror", f"-I{Path(fmpy.__file__).parent / 'c-code'}", "-o",
                    str(exe), str(NATIVE / "fmi2_threads_host.c"), "-ldl", "-lpthread"], check=True,
                   capture_output=True, text=True)
    return exe


@pytest.mark.parametrize("threads", [2, 8])
@pytest.mark.parametrize("round_", range(3))
def test_first_instantiations_from_several_threads_at_once(threads_host, fmus, tmp_path, threads, round_):
    folder = tmp_path / "plant"
    with zipfile.ZipFile(fmus["ComanipPlant"]) as z:
        z.extractall(folder)
    md = read_model_description(str(fmus["ComanipPlant"]))
    m_load = next(v.valueReference for v in md.modelVariables if v.name == "m_load")
    run = subprocess.run([str(threads_host), str(folder / "binaries" / "linux64" / "ComanipPlant.so"), str(folder),
                          md.guid, repr(H), str(m_load), str(threads)], env=clean_env(), capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, (run.returncode, run.stderr[-2000:])  # a signal death is negative
    assert f"fmi2_threads_host: ok ({threads} threads" in run.stderr, run.stderr[-2000:]
