"""The native twins' build (orchestrator/native_build.py): the modelDescription, the variable table, the sources,
the binaries of every platform, the FMU.

The native FMU's modelDescription is compared with the pythonfmu FMU's (built by fmu_build, as `comanip build`
does), variable by variable; the generated comanip_variables.h is compiled and read back through ctypes, so the
table the C code sees is checked against the modelDescription, not against itself.
"""

import ctypes
import re
import subprocess
import xml.etree.ElementTree as ET
import zipfile

import pytest
from comanip.orchestrator import native_build
from comanip.orchestrator.fmu_build import DEFAULT_FMU_DIR, FMU_SPECS, build_fmus

from tests import binary_formats
from tests.optional import c_compiler, unavailable

MODELS = native_build.NATIVE_MODELS
CASES = [(name, fmi) for fmi in (2, 3) for name in MODELS]


@pytest.fixture(scope="module")
def pythonfmu_fmus():
    """{fmi: {name: path}} of the pythonfmu FMUs (the FMU cache, built if missing or stale)."""
    return {fmi: {name: path for name, (path, _) in build_fmus(DEFAULT_FMU_DIR, fmi=fmi, names=MODELS).items()}
            for fmi in (2, 3)}


@pytest.fixture(scope="module")
def native_descriptions():
    """{(name, fmi): modelDescription.xml text} of the native twins."""
    return {case: native_build.native_model_description(*case) for case in CASES}


def _root(text):
    return ET.fromstring(text.encode() if isinstance(text, str) else text)


def _pythonfmu_root(path):
    with zipfile.ZipFile(path) as z:
        return _root(z.read("modelDescription.xml"))


def _variables(root, fmi):
    """{name: (attributes of the variable, attributes of its type element or None)} in ModelVariables' order."""
    out = {}
    for element in root.find("ModelVariables"):
        typed = list(element)[0] if fmi == 2 else None
        out[element.get("name")] = (dict(element.attrib), dict(typed.attrib) if typed is not None else None,
                                    typed.tag if typed is not None else element.tag)
    return out


def _structure(root):
    return [(e.tag, dict(e.attrib)) for e in root.find("ModelStructure").iter() if e.tag != "ModelStructure"]


@pytest.mark.parametrize("name,fmi", CASES)
def test_the_native_variables_are_the_pythonfmu_fmus(name, fmi, pythonfmu_fmus, native_descriptions):
    """Names, value references, causality, variability, descriptions (the variable's attributes); type, unit,
    start, min, max (the type's); the output dependencies (ModelStructure); the units: all equal."""
    theirs = _pythonfmu_root(pythonfmu_fmus[fmi][name])
    ours = _root(native_descriptions[name, fmi])
    assert list(_variables(ours, fmi)) == list(_variables(theirs, fmi))
    assert _variables(ours, fmi) == _variables(theirs, fmi)
    assert _structure(ours) == _structure(theirs)
    assert ET.tostring(ours.find("UnitDefinitions")) == ET.tostring(theirs.find("UnitDefinitions"))
    assert ET.tostring(ours.find("LogCategories")) == ET.tostring(theirs.find("LogCategories"))
    assert ours.get("modelName") == theirs.get("modelName") == name
    assert ours.find("CoSimulation").get("modelIdentifier") == name  # FMI 2.0's identifiers stay


@pytest.mark.parametrize("name,fmi", CASES)
def test_the_native_flags_say_what_the_c_code_does(name, fmi, native_descriptions):
    root = _root(native_descriptions[name, fmi])
    cs = root.find("CoSimulation").attrib
    state = "canGetAndSetFMUstate" if fmi == 2 else "canGetAndSetFMUState"
    serialize = "canSerializeFMUstate" if fmi == 2 else "canSerializeFMUState"
    assert cs["needsExecutionTool"] == "false"
    assert cs["canBeInstantiatedOnlyOncePerProcess"] == "false"
    assert cs["canHandleVariableCommunicationStepSize"] == str(FMU_SPECS[name].variable_step).lower()
    assert (cs[state], cs[serialize]) == ("true", "false")
    assert root.get("generationTool").startswith("comanip ") and "native" in root.get("generationTool")
    experiment = root.find("DefaultExperiment")
    assert float(experiment.get("stepSize")) == 1e-4
    token = root.get("guid" if fmi == 2 else "instantiationToken")
    assert token.startswith("{") and token.endswith("}") and len(token) == 38


def test_the_token_is_a_content_hash_of_the_sources(native_descriptions):
    """The same sources give the same token; one changed byte of a source, another; every model and version its
    own."""
    tokens = {case: _root(text).get("guid" if case[1] == 2 else "instantiationToken")
              for case, text in native_descriptions.items()}
    assert len(set(tokens.values())) == len(tokens)
    sources = native_build.native_sources("ComanipHuman", 2)
    again = _root(native_build.native_model_description("ComanipHuman", 2, sources=sources)).get("guid")
    assert again == tokens["ComanipHuman", 2]
    changed = dict(sources, **{"twin.h": sources.get("twin.h", b"") + b"\n"})
    assert _root(native_build.native_model_description("ComanipHuman", 2, sources=changed)).get("guid") != again


def test_fmi2_lists_the_c_sources_inside_cosimulation(native_descriptions):
    for name in MODELS:
        root = _root(native_descriptions[name, 2])
        listed = [f.get("name") for f in root.findall("CoSimulation/SourceFiles/File")]
        expected = sorted(n for n in native_build.native_sources(name, 2) if n.endswith(".c"))
        assert listed == expected
    assert _root(native_descriptions["ComanipPlant", 3]).find("CoSimulation/SourceFiles") is None


def test_fmpy_reads_and_validates_the_native_model_descriptions(native_descriptions, tmp_path):
    from fmpy.model_description import read_model_description

    for (name, fmi), text in native_descriptions.items():
        path = tmp_path / f"{name}{fmi}.xml"
        path.write_text(text)
        md = read_model_description(str(path), validate=True)
        assert md.fmiVersion == f"{fmi}.0" and md.coSimulation.modelIdentifier == name


# ------------------------------------------------------------------ comanip_variables.h, compiled and read back

_PROBE = r"""
#include <stddef.h>
#include "comanip_variables.h"
const char *probe_identifier(void) { return CM_MODEL_IDENTIFIER; }
const char *probe_token(void) { return CM_INSTANTIATION_TOKEN; }
int probe_fmi(void) { return CM_FMI_VERSION; }
int probe_n(void) { return CM_N_VARIABLES; }
int probe_n_inputs(void) { return CM_N_INPUTS; }
int probe_n_outputs(void) { return CM_N_OUTPUTS; }
const cm_variable *probe_variable(int i) { return &CM_VARIABLES[i]; }
int probe_input(int i) { return CM_INPUT_INDEX[i]; }
int probe_output(int i) { return CM_OUTPUT_INDEX[i]; }
size_t probe_size(void) { return sizeof(cm_variable); }
"""


class _Variable(ctypes.Structure):  # cm_variable of fmus/twin/twin.h
    _fields_ = [("vr", ctypes.c_uint), ("name", ctypes.c_char_p), ("type", ctypes.c_int), ("causality", ctypes.c_int),
                ("variability", ctypes.c_int), ("start", ctypes.c_double), ("start_int", ctypes.c_int),
                ("has_min", ctypes.c_int), ("has_max", ctypes.c_int), ("min", ctypes.c_double),
                ("max", ctypes.c_double)]


def _compile_probe(header, folder):
    cc = c_compiler()
    (folder / native_build.VARIABLES_HEADER).write_text(header)
    (folder / "probe.c").write_text(_PROBE)
    includes = [f"-I{folder}", f"-I{native_build.FMU_SOURCES / 'twin'}", f"-I{native_build._c_folder('plant') / 'c'}"]
    library = folder / "probe.so"
    proc = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-shared", "-fPIC",
                           *includes, "-o", str(library), str(folder / "probe.c")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    lib = ctypes.CDLL(str(library))
    for fn, restype in (("probe_identifier", ctypes.c_char_p), ("probe_token", ctypes.c_char_p),
                        ("probe_variable", ctypes.POINTER(_Variable)), ("probe_size", ctypes.c_size_t)):
        getattr(lib, fn).restype = restype
    lib.probe_variable.argtypes = lib.probe_input.argtypes = lib.probe_output.argtypes = [ctypes.c_int]
    return lib


_CAUSALITY = {"parameter": 0, "input": 1, "output": 2, "independent": 3}
_VARIABILITY = {"fixed": 0, "tunable": 1, "discrete": 2, "continuous": 3}


@pytest.mark.parametrize("name,fmi", CASES)
def test_the_variable_table_is_the_model_description(name, fmi, native_descriptions, tmp_path):
    """comanip_variables.h compiled with -Wall -Wextra -pedantic -Werror; every entry, read through ctypes, is the
    modelDescription's variable: vr, name, type, causality, variability, the start as the same double, the range;
    the inputs and outputs the Real ones in the modelDescription's order."""
    text = native_descriptions[name, fmi]
    lib = _compile_probe(native_build.variables_header(text), tmp_path)
    root = _root(text)
    assert lib.probe_size() == ctypes.sizeof(_Variable)
    assert lib.probe_identifier().decode() == name and lib.probe_fmi() == fmi
    assert lib.probe_token().decode() == root.get("guid" if fmi == 2 else "instantiationToken")
    elements = list(root.find("ModelVariables"))
    assert lib.probe_n() == len(elements)
    inputs, outputs = [], []
    for i, element in enumerate(elements):
        typed = list(element)[0] if fmi == 2 else element
        real = typed.tag in ("Real", "Float64")
        v = lib.probe_variable(i).contents
        assert (v.vr, v.name.decode()) == (int(element.get("valueReference")), element.get("name"))
        assert v.type == (0 if real else 1)
        assert v.causality == _CAUSALITY[element.get("causality")]
        assert v.variability == _VARIABILITY[element.get("variability", "continuous")]
        start = typed.get("start")
        if real:
            assert v.start == float(start or 0.0)  # the same double, bit for bit (a hex float)
        else:
            assert v.start_int == int(start or 0)
        for flag, bound, attr in ((v.has_min, v.min, "min"), (v.has_max, v.max, "max")):
            assert flag == (typed.get(attr) is not None)
            if flag:
                assert bound == float(typed.get(attr))
        if real and element.get("causality") == "input":
            inputs.append(i)
        if real and element.get("causality") == "output":
            outputs.append(i)
    assert (lib.probe_n_inputs(), lib.probe_n_outputs()) == (len(inputs), len(outputs)) and inputs and outputs
    assert [lib.probe_input(k) for k in range(len(inputs))] == inputs
    assert [lib.probe_output(k) for k in range(len(outputs))] == outputs


def test_starts_are_written_as_the_exact_doubles():
    for x in (0.1, 1e-4, -5.0, 0.5235987755982988, 2.0 ** -1074, 1.7976931348623157e308, -0.0):
        literal = native_build.c_double(x)
        assert float.fromhex(literal) == x and str(float.fromhex(literal)) == repr(x)
    assert native_build.c_double(float("inf")) == "HUGE_VAL"


# ------------------------------------------------------------------ the FMUs: sources, binaries, platforms

def _zig():
    if native_build.zig_version() is None:
        unavailable("ziglang is not installed (pip install ziglang, or comanip's native extra): the native FMUs "
                    "are cross-compiled with Zig's C compiler")


def _sources_written(fmi):
    """The C sources of FMI ``fmi``'s glue exist (branch twin-fmi writes fmi3_glue.c after fmi2_glue.c)."""
    missing = [str(p) for name in MODELS for _, p in native_build.source_paths(name, fmi) if not p.is_file()]
    if missing:
        pytest.skip(f"the native twins' FMI {fmi}.0 sources are not written yet: {', '.join(sorted(set(missing)))}")


@pytest.fixture(scope="module", params=(2, 3), ids=("fmi2", "fmi3"))
def native_fmus(request):
    """(fmi, {name: path}) of the native FMUs of every platform, in the FMU cache (built if missing or stale)."""
    _zig()
    _sources_written(request.param)
    return request.param, native_build.native_fmu_paths(request.param)


def _unzip(path, folder):
    with zipfile.ZipFile(path) as z:
        z.extractall(folder)
    return folder


def test_the_sources_compile_as_they_stand_with_plain_cc(native_fmus, tmp_path):
    """A source-code FMU: cc -shared -fPIC sources/*.c -lm -I<FMI headers> (and once more with -std=c99, the
    language the build description names) builds a library whose fmiNGetVersion answers the FMI version; the
    FMI 2.0 SourceFiles and the FMI 3.0 buildDescription.xml name every .c file of sources/."""
    from fmpy.model_description import read_model_description

    fmi, paths = native_fmus
    cc = c_compiler()
    for name, path in paths.items():
        folder = _unzip(path, tmp_path / name)
        c_files = sorted(p.name for p in (folder / "sources").glob("*.c"))
        md = read_model_description(str(path), validate=True)  # FMI 3.0: reads and validates buildDescription.xml
        (config,) = md.buildConfigurations
        assert config.modelIdentifier == name and sorted(config.sourceFileSets[0].sourceFiles) == c_files
        if fmi == 3:
            assert config.sourceFileSets[0].language == "C99"
        for extra in ([], ["-std=c99"]):
            library = folder / f"plain{len(extra)}.so"
            proc = subprocess.run([cc, *extra, "-shared", "-fPIC", *map(str, (folder / "sources").glob("*.c")),
                                   "-lm", f"-I{native_build.fmi_headers()}", "-o", str(library)],
                                  capture_output=True, text=True)
            assert proc.returncode == 0, proc.stderr
            lib = ctypes.CDLL(str(library))
            version = getattr(lib, f"fmi{fmi}GetVersion")
            version.restype = ctypes.c_char_p
            assert version() == f"{fmi}.0".encode()


def _fmi_functions(fmi):
    """(every fmiN function the FMI headers declare, those a co-simulation FMU must export: the common ones but the
    other interfaces' Instantiate, and the co-simulation ones)."""
    text = (native_build.fmi_headers() / f"fmi{fmi}Functions.h").read_text()
    every, required, section = set(), set(), None
    for line in text.splitlines():
        if re.match(r"(Common Functions|Functions for .*)$", line):  # the header's section banners
            section = line.strip()
        match = re.match(rf"\s*FMI{fmi}_Export\s+fmi{fmi}\w+TYPE\s+(fmi{fmi}\w+);", line)
        if match:
            every.add(match.group(1))
            other_instantiate = re.match(r"fmi3Instantiate(ModelExchange|ScheduledExecution)$", match.group(1))
            if (section == "Common Functions" and not other_instantiate) or section.endswith("for Co-Simulation"):
                required.add(match.group(1))
    assert required and every > required
    return every, required


def _exports(platform, data, path):
    """{slice: the exported names without Mach-O's underscore} of one binary."""
    if platform.endswith("linux"):
        return {platform: binary_formats.elf_dynamic(path)["exported"]}
    if platform.endswith("windows"):
        return {platform: binary_formats.pe_exports(data)}
    return {cpu: {s[1:] for s in binary_formats.macho_exports(thin) if s.startswith("_")}
            for cpu, thin in binary_formats.macho_slices(data)}


def test_every_platform_has_its_binary_in_its_folder_with_the_fmi_functions_exported(native_fmus, tmp_path):
    """ELF x86_64/aarch64, PE32+ x86-64 DLL, Mach-O x86_64/arm64 dylibs (FMI 2.0: one universal darwin64), in the
    FMI version's platform folders; each exports the FMI functions a co-simulation FMU must have (ELF: readelf's
    dynamic symbols; PE: the export directory; Mach-O: the export trie) and nothing of the models (cm_*)."""
    fmi, paths = native_fmus
    every, required = _fmi_functions(fmi)
    for name, path in paths.items():
        folder = _unzip(path, tmp_path / name)
        report = native_build.build_report(path)
        assert sorted(report["platforms"]) == sorted(native_build.PLATFORMS) and report["skipped"] == {}
        binaries = sorted(str(p.relative_to(folder)) for p in (folder / "binaries").rglob("*") if p.is_file())
        assert binaries == sorted(set(report["platforms"].values()))
        exported = {}
        for platform, arc in report["platforms"].items():
            p = native_build.PLATFORMS[platform]
            assert arc == f"binaries/{platform if fmi == 3 else p.fmi2_folder}/{name}{p.extension}"
            data = (folder / arc).read_bytes()
            arch = platform.split("-")[0]
            if platform.endswith("linux"):
                assert binary_formats.elf_header(data) == (True, True, arch, 3)  # ET_DYN
            elif platform.endswith("windows"):
                assert binary_formats.pe_header(data) == (True, True, True)  # PE32+, x86-64, a DLL
            else:
                slices = dict(binary_formats.macho_slices(data))
                cpu = {"x86_64": "x86_64", "aarch64": "arm64"}[arch]
                assert sorted(slices) == (["arm64", "x86_64"] if fmi == 2 else [cpu])  # FMI 2.0: universal
                assert binary_formats.macho_header(slices[cpu]) == (cpu, 6)  # MH_DYLIB
            exported.update(_exports(platform, data, folder / arc))
        for where, names in exported.items():
            fmi_names = {n for n in names if n.startswith(f"fmi{fmi}")}
            assert required <= fmi_names <= every, (name, where, sorted(required - fmi_names))
            assert not [n for n in names if n.startswith("cm_")], (name, where)
        assert len({frozenset(n for n in names if n.startswith("fmi")) for names in exported.values()}) == 1


def test_linux_binaries_need_glibc_2_17_and_only_libc_and_libm(native_fmus, tmp_path):
    fmi, paths = native_fmus
    for name, path in paths.items():
        folder = _unzip(path, tmp_path / name)
        for platform in ("x86_64-linux", "aarch64-linux"):
            dynamic = binary_formats.elf_dynamic(folder / native_build.build_report(path)["platforms"][platform])
            assert sorted(dynamic["needed"]) == ["libc.so.6", "libm.so.6"], (name, platform)
            assert dynamic["versions"] and max(map(binary_formats.glibc_version, dynamic["versions"])) <= (2, 17)


def test_the_windows_dll_imports_only_windows_own_dlls(native_fmus, tmp_path):
    """KERNEL32 and the Universal C Runtime (api-ms-win-crt-*, part of Windows 10 and later): nothing to ship."""
    fmi, paths = native_fmus
    for name, path in paths.items():
        with zipfile.ZipFile(path) as z:
            data = z.read(native_build.build_report(path)["platforms"]["x86_64-windows"])
        imports = binary_formats.pe_imports(data)
        assert imports and all(d.lower() == "kernel32.dll" or d.lower().startswith("api-ms-win-crt-")
                               for d in imports), (name, imports)


def test_this_machines_binary_loads_and_answers(native_fmus, tmp_path):
    """The x86_64 Linux binary as built (Zig, glibc 2.17) loads here; fmiNGetVersion and, for FMI 2.0,
    fmi2GetTypesPlatform answer."""
    if native_build.host_platform() != "x86_64-linux":
        pytest.skip("the binary of this machine's platform is loaded on x86_64 Linux only")
    fmi, paths = native_fmus
    for name, path in paths.items():
        folder = _unzip(path, tmp_path / name)
        lib = ctypes.CDLL(str(folder / native_build.build_report(path)["platforms"]["x86_64-linux"]))
        version = getattr(lib, f"fmi{fmi}GetVersion")
        version.restype = ctypes.c_char_p
        assert version() == f"{fmi}.0".encode()
        if fmi == 2:
            lib.fmi2GetTypesPlatform.restype = ctypes.c_char_p
            assert lib.fmi2GetTypesPlatform() == b"default"


def test_the_model_description_in_the_fmu_is_native_model_description(native_fmus):
    """The FMU's modelDescription.xml is native_model_description's text of its sources, its token the one
    comanip_variables.h compiles in."""
    fmi, paths = native_fmus
    for name, path in paths.items():
        with zipfile.ZipFile(path) as z:
            text = z.read("modelDescription.xml").decode()
            header = z.read(f"sources/{native_build.VARIABLES_HEADER}").decode()
            sources = {n[len("sources/"):]: z.read(n) for n in z.namelist() if n.startswith("sources/")}
        sources.pop("buildDescription.xml", None)
        assert text == native_build.native_model_description(name, fmi, sources=sources)
        assert header == native_build.variables_header(text)


def test_an_up_to_date_fmu_is_kept_and_force_rebuilds_it(tmp_path):
    """The content hash: a second build keeps the FMU (same file), force rebuilds it, with nothing left beside it."""
    _zig()
    _sources_written(2)
    path, rebuilt = native_build.build_native_fmu("ComanipHuman", tmp_path, platforms=["x86_64-linux"])
    assert rebuilt and path == tmp_path / "ComanipHuman.fmu"
    stamp = path.stat().st_mtime_ns
    assert native_build.build_native_fmu("ComanipHuman", tmp_path, platforms=["x86_64-linux"]) == (path, False)
    assert path.stat().st_mtime_ns == stamp
    assert native_build.build_native_fmu("ComanipHuman", tmp_path, force=True, platforms=["x86_64-linux"]) == \
        (path, True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ComanipHuman.fmu"]
    report = native_build.build_report(path)
    assert report["platforms"] == {"x86_64-linux": "binaries/linux64/ComanipHuman.so"} and report["skipped"] == {}
    # other platforms wanted: another hash, another FMU
    assert native_build.build_native_fmu("ComanipHuman", tmp_path, platforms=["aarch64-linux"])[1]
    with pytest.raises(native_build.BuildError, match="unknown platform 'sparc-solaris'"):
        native_build.build_native_fmu("ComanipHuman", tmp_path, platforms=["sparc-solaris"])


def test_without_zig_this_machines_cc_builds_its_own_platform_and_says_why_not_the_others(tmp_path):
    c_compiler()
    _sources_written(2)
    host = native_build.host_platform()
    path, _ = native_build.build_native_fmu("ComanipPlant", tmp_path, zig=False)
    report = native_build.build_report(path)
    assert list(report["platforms"]) == [host] and report["compiler"] != f"zig {native_build.zig_version()}"
    assert sorted(report["skipped"]) == sorted(set(native_build.PLATFORMS) - {host})
    assert all("zig" in why.lower() and host in why for why in report["skipped"].values())
    with zipfile.ZipFile(path) as z:
        assert [n for n in z.namelist() if n.startswith("binaries/")] == [report["platforms"][host]]


def test_find_fmu_resolves_the_native_twins_for_the_repositorys_system():
    from comanip.orchestrator.fmu_build import find_fmu

    for fmi, source in ((2, "resources/native/ComanipPlant.fmu"), (3, "resources/native/fmi3/ComanipPlant.fmu")):
        expected = native_build.native_dir(None, fmi) / "ComanipPlant.fmu"
        found = find_fmu(None, source, build=False)
        assert found == (expected if expected.exists() else None)
    assert find_fmu(None, "resources/native/ComanipBridge.fmu", build=False) is None  # no native bridge
    assert find_fmu("/somewhere/else", "resources/native/ComanipPlant.fmu", build=False) is None
    assert find_fmu(None, "resources/ComanipPlant.fmu", build=False) in (None, DEFAULT_FMU_DIR / "ComanipPlant.fmu")


def test_comanip_build_native_prints_each_fmu_and_each_platform(native_fmus):
    import os
    import sys

    fmi, paths = native_fmus
    proc = subprocess.run([sys.executable, "-m", "comanip", "build", "--native", "--fmi", str(fmi)],
                          capture_output=True, text=True, env=dict(os.environ), timeout=900)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    for path in paths.values():
        at = lines.index(f"current  {path}")
        platforms = [line.split()[0] for line in lines[at + 1:at + 1 + len(native_build.PLATFORMS)]]
        assert platforms == list(native_build.PLATFORMS)


def test_fmpy_builds_the_source_code_fmu_and_it_runs_as_the_shipped_binary(native_fmus, tmp_path):
    """A host that compiles source-code FMUs (fmpy's build_platform_binary: CMake, from SourceFiles / the
    buildDescription) builds this machine's binary from sources/ alone; simulated by fmpy for 100 steps it gives
    the outputs of the binary the FMU ships (x86_64 Linux: bit for bit, both without fused multiply-add)."""
    import shutil

    import fmpy
    from fmpy.build import build_platform_binary

    if shutil.which("cmake") is None:
        unavailable("no cmake on PATH (Debian: cmake): fmpy builds source-code FMUs with it")
    if native_build.host_platform() != "x86_64-linux":
        pytest.skip("compared with the shipped binary on x86_64 Linux only")
    fmi, paths = native_fmus
    for name, path in paths.items():
        shipped = _unzip(path, tmp_path / f"{name}-shipped")
        rebuilt = _unzip(path, tmp_path / f"{name}-from-sources")
        shutil.rmtree(rebuilt / "binaries")
        build_platform_binary(str(rebuilt))
        assert [p.name for p in (rebuilt / "binaries").rglob("*.so")] == [f"{name}.so"]
        results = [fmpy.simulate_fmu(str(folder), stop_time=0.01, step_size=1e-4, output_interval=1e-4)
                   for folder in (shipped, rebuilt)]
        assert len(results[0]) == 101 and results[0].dtype.names == results[1].dtype.names
        for column in results[0].dtype.names:
            assert results[0][column].tobytes() == results[1][column].tobytes(), (name, column)
