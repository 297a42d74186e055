"""The C bootstrap's guards (src/sins_fmu/fmubuild/bootstrap/fmu_bootstrap.c) against host inputs
that crashed pythonfmu 0.7.0's library, each run in a subprocess so that a crash fails the test
instead of killing pytest:

* awkward folders and instance names: the four FMUs extracted under a folder holding ', ", \\, %
  and non-ASCII characters (fmpy percent-encodes the resource URI; pythonfmu only decoded "%20",
  did not find its slave script and called PyObject_Call(NULL): SIGSEGV), under TMPDIR=/tmp/..ü
  (fmpy.simulate_fmu), and with such instance names, in fmpy and in the strict C host (which
  passes the folder unencoded); the outputs must equal those of the same FMU in a plain folder
  with a plain name;
* a resource location that is no folder of the FMU, a NULL or non-UTF-8 instance name: NULL and a
  logged error;
* fmi2FreeInstance twice (SIGSEGV before), calls with a freed or never-made component: the
  second free does nothing, the calls return fmi2Error, the process exits normally; an FMU state
  freed twice or used after its free: fmi2Error.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from repo_paths import ROOT
from sins_fmu.fmubuild import native
from sins_fmu.ssp import extract_zip_safely

NAMES = ("Trajectory", "Imu", "Ins", "ImuPlayback")
FOLDER = "a'b\"c%d\\e ü%41"            # quote, double quote, %, backslash, space, non-ASCII, a valid %XX
INSTANCE_NAMES = ("Imü", "I'm \"x\" 100%s %n \\ ü")
HOST = ROOT / "host"
ERROR = 3


def _has_bootstrap(fmu: Path) -> bool:
    return native.RECORD in zipfile.ZipFile(fmu).namelist()


@pytest.fixture(scope="module")
def fmus(real_fmus):
    if not all(_has_bootstrap(f) for f in real_fmus.values()):
        pytest.skip(f"FMUs built without the C bootstrap ({native.bootstrap_binary().reason})")
    return real_fmus


def _child(code: str, *args, env=None, timeout=300) -> subprocess.CompletedProcess:
    """``code`` run by this interpreter in a fresh process (src/ on its path)."""
    full_env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(ROOT / "tests")]),
                **(env or {})}
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                          env=full_env, timeout=timeout)


# one process per FMU: every (folder, name) case in turn, printing the outputs after 3 steps
_RUN_CASES = r'''
import json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu, cases = sys.argv[1], json.loads(sys.argv[2])
result = {}
for folder, name in cases:
    print("case", repr(folder), repr(name), file=sys.stderr, flush=True)
    d = extract(fmu, unzipdir=folder)
    md = read_model_description(d)
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate(loggingOn=True)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    for k in range(3):
        s.doStep(k * 0.01, 0.01)
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    result[folder + "|" + name] = [repr(x) for x in s.getReal(outs)]
    s.terminate()
    s.fmi2FreeInstance(s.component)
print(json.dumps(result))
'''


@pytest.mark.parametrize("name", NAMES)
def test_awkward_folders_and_instance_names_in_fmpy(fmus, name, tmp_path):
    plain = tmp_path / "plain" / name
    cases = [(str(plain), "plain")] + [(str(tmp_path / FOLDER / name / str(k)), n)
                                       for k, n in enumerate(INSTANCE_NAMES)]
    cases.append((str(tmp_path / "uü" / name), INSTANCE_NAMES[1]))
    r = _child(_RUN_CASES, fmus[name], json.dumps(cases))
    assert r.returncode == 0, (r.returncode, r.stderr[-3000:])
    out = json.loads(r.stdout.strip().splitlines()[-1])
    ref = out.pop(f"{plain}|plain")
    assert len(out) == len(cases) - 1
    for case, values in out.items():
        assert values == ref, case


_SIMULATE = r'''
import sys, tempfile
import fmpy
assert "ü" in tempfile.gettempdir(), tempfile.gettempdir()
res = fmpy.simulate_fmu(sys.argv[1], stop_time=0.05, step_size=0.01, output_interval=0.01)
print(repr(float(res[res.dtype.names[1]][-1])), len(res))
'''


def test_simulate_fmu_under_a_non_ascii_tmpdir(fmus, tmp_path):
    """fmpy.simulate_fmu extracts into tempfile.mkdtemp(): TMPDIR decides the folder."""
    tmp = tmp_path / "tmp uü'%"
    tmp.mkdir()
    plain = tmp_path / "tmp_plain"
    plain.mkdir()
    for name in NAMES:
        got = _child(_SIMULATE, fmus[name], env={"TMPDIR": str(tmp)})
        assert got.returncode == 0, (name, got.returncode, got.stderr[-3000:])
        ref = _child(_SIMULATE.replace('assert "ü"', 'assert "ü" not'), fmus[name], env={"TMPDIR": str(plain)})
        assert ref.returncode == 0, ref.stderr[-3000:]
        assert got.stdout.split() == ref.stdout.split() and got.stdout.split()[1] == "6", (name, got.stdout)


@pytest.fixture(scope="module")
def host_exe():
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        pytest.skip(f"no C compiler ({cc!r} not found): the C host cannot be built")
    r = subprocess.run(["make", "-C", str(HOST), f"PY={sys.executable}", f"CC={cc}"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return HOST / "build" / "sins_host"


def _system(real_ssp: Path, real_fmus: dict, d: Path, names: dict) -> Path:
    """loop.ssp extracted into ``d`` plus an unconnected ImuPlayback (its default record), the
    components renamed ``names[old]`` (SSD attributes: XML-escaped)."""
    extract_zip_safely(real_ssp / "ssp" / "loop.ssp", d)
    shutil.copyfile(real_fmus["ImuPlayback"], d / "resources" / "ImuPlayback.fmu")
    for f in (d / "resources").glob("*.fmu"):
        extract_zip_safely(f, f.with_suffix(""))
    ssd = d / "SystemStructure.ssd"
    text = ssd.read_text(encoding="utf-8")
    text = text.replace("    </ssd:Elements>", '      <ssd:Component name="ImuPlayback" type="application/x-fmu-'
                        'sharedlibrary" source="resources/ImuPlayback.fmu"/>\n    </ssd:Elements>')
    for old, new in names.items():
        esc = new.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
        for attr in ("name", "startElement", "endElement"):
            text = text.replace(f'{attr}="{old}"', f'{attr}="{esc}"')
    ssd.write_text(text, encoding="utf-8")
    return d


def _host_outputs(stdout: str, names: dict) -> dict:
    """``{"Component.variable": value}`` printed by the host, components under their old names."""
    back = {f"{new}.": f"{old}." for old, new in names.items()}
    out = {}
    for k, _, v in (ln.partition(" = ") for ln in stdout.splitlines()):
        if _:
            prefix = next((p for p in back if k.startswith(p)), "")
            out[back.get(prefix, "") + k[len(prefix):]] = v
    return out


def test_awkward_folder_and_names_in_the_strict_c_host(fmus, host_exe, real_ssp, tmp_path):
    """The C host passes file://<folder> unencoded: the bootstrap's decoding keeps a '%' that
    starts no %XX pair; the interpreter it starts runs in UTF-8 mode although env -i leaves the
    host in the C locale (else the slave script could not be imported from such a folder)."""
    plain = _system(Path(real_ssp), fmus, tmp_path / "plain", {})
    awkward_names = {"Trajectory": "Trajectorü 'q' \"dq\"", "Imu": "Imü%s\\n", "Ins": "Ins 100%",
                     "ImuPlayback": "Playbäck"}
    odd = _system(Path(real_ssp), fmus, tmp_path / "a'b\"c%d\\e ü" / "sys", awkward_names)
    runs = {}
    for label, d in (("plain", plain), ("odd", odd)):
        r = subprocess.run(["env", "-i", str(host_exe), "--strict", "--log", "--stop", "0.05", str(d)],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, (label, r.returncode, r.stderr[-3000:])
        runs[label] = r
    ref = _host_outputs(runs["plain"].stdout, {})
    assert _host_outputs(runs["odd"].stdout, awkward_names) == ref
    assert {k.split(".")[0] for k in ref} == set(NAMES) and len(ref) > 50
    # ImuPlayback logs (its record, found in the resources folder decoded by the bootstrap)
    record = odd / "resources" / "ImuPlayback" / "resources" / "playback_default.csv"
    assert f"[0] Playbäck (logAll): ImuPlayback: {record} (csv" in runs["odd"].stderr, runs["odd"].stderr[-2000:]


_BAD_INSTANTIATE = r'''
import ctypes, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, \
    fmi2CallbackFreeMemoryTYPE, calloc, free
d = extract(sys.argv[1], unzipdir=sys.argv[2])
md = read_model_description(d)
seen = []
def log(env, inst, status, cat, msg):
    seen.append((status, msg.decode("utf-8", "replace")))
cb = fmi2CallbackFunctions(logger=fmi2CallbackLoggerTYPE(log), allocateMemory=fmi2CallbackAllocateMemoryTYPE(calloc),
                           freeMemory=fmi2CallbackFreeMemoryTYPE(free))
s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
inst = s._functions["fmi2Instantiate"]   # the raw ctypes functions: statuses instead of exceptions
res = (sys.argv[2] + "/resources").encode()
cases = [(b"\xff\xfe", res), (None, res), (b"ok", None), (b"ok", b"file:///nonexistent/folder"),
         (b"ok", b"http://example.org/resources"), (b"ok", (sys.argv[2]).encode()),
         (b"ok", b"file://" + res.replace(b"/", b"%00", 1)), (b"ok", b"file:///" + b"a" * 5000),
         (b"ok", b"file:///no/such%0Afolder\nhere")]
for name, where in cases:
    seen.clear()
    c = inst(name, 1, md.guid.encode(), where, ctypes.byref(cb), 0, 1)
    print(repr(name), repr(where[:60] if where else where), bool(c), seen)
    assert not c and seen and seen[-1][0] == 3 and "\n" not in seen[-1][1], (name, where, seen)
c = inst(b"fine", 1, md.guid.encode(), res, ctypes.byref(cb), 0, 1)   # and then a good one still works
assert c, seen
s._functions["fmi2FreeInstance"](c)
print("done")
'''


def test_bad_names_and_resource_locations_are_errors_not_crashes(fmus, tmp_path):
    r = _child(_BAD_INSTANTIATE, fmus["Imu"], tmp_path / "imu")
    assert r.returncode == 0 and r.stdout.strip().endswith("done"), (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert "is not UTF-8" in r.stdout and "instanceName is NULL" in r.stdout
    assert "no readable slavemodule.txt" in r.stdout and "names a host" in r.stdout and "%00" in r.stdout


_FREE_TWICE = r'''
import ctypes, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2FMUstate, fmi2Real, fmi2ValueReference
d = extract(sys.argv[1], unzipdir=sys.argv[2])
md = read_model_description(d)
s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
s.instantiate(loggingOn=True)
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
s.doStep(0.0, 0.01)
raw = s._functions                          # the ctypes functions: statuses instead of exceptions
# an FMU state freed twice, and used after its free
st = fmi2FMUstate()
assert raw["fmi2GetFMUstate"](s.component, ctypes.byref(st)) == 0
assert raw["fmi2FreeFMUstate"](s.component, ctypes.byref(fmi2FMUstate(st.value))) == 0
print("state free twice", raw["fmi2FreeFMUstate"](s.component, ctypes.byref(fmi2FMUstate(st.value))))
print("state set after free", raw["fmi2SetFMUstate"](s.component, st))
print("state set NULL", raw["fmi2SetFMUstate"](s.component, None))
print("state free NULL", raw["fmi2FreeFMUstate"](s.component, ctypes.byref(fmi2FMUstate())))
c = s.component
raw["fmi2Terminate"](c)
raw["fmi2FreeInstance"](c)
raw["fmi2FreeInstance"](c)                  # the second free: nothing
vr, v = (fmi2ValueReference * 1)(0), (fmi2Real * 1)()
print("after free", raw["fmi2DoStep"](c, 0.01, 0.01, 1), raw["fmi2GetReal"](c, vr, 1, v), raw["fmi2Terminate"](c))
raw["fmi2FreeInstance"](None)
buf = ctypes.create_string_buffer(4096)
bogus = ctypes.c_void_p(ctypes.addressof(buf))
print("never made", raw["fmi2DoStep"](bogus, 0.0, 0.01, 1), raw["fmi2SetupExperiment"](bogus, 0, 0.0, 0.0, 0, 0.0))
raw["fmi2FreeInstance"](bogus)
s2 = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="y")
s2.instantiate()                            # the library still works
s2.setupExperiment(startTime=0.0)
s2.enterInitializationMode()
s2.exitInitializationMode()
s2.doStep(0.0, 0.01)
s2.terminate()
s2.freeInstance()
print("done")
'''


@pytest.mark.parametrize("name", NAMES)
def test_free_twice_and_calls_after_free(fmus, name, tmp_path):
    r = _child(_FREE_TWICE, fmus[name], tmp_path / name)
    assert r.returncode == 0 and r.stdout.strip().endswith("done"), (r.returncode, r.stdout[-2000:], r.stderr[-3000:])
    lines = dict(ln.rsplit(" ", 1) for ln in r.stdout.splitlines() if ln.startswith("state "))
    assert lines == {"state free twice": str(ERROR), "state set after free": str(ERROR),
                     "state set NULL": str(ERROR), "state free NULL": "0"}, r.stdout
    assert f"after free {ERROR} {ERROR} {ERROR}" in r.stdout and f"never made {ERROR} {ERROR}" in r.stdout, r.stdout
