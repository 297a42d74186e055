"""fmu_adapter (SpecSlave, Var, bundle identity) and sins_fmu.fmubuild.build, on small test slaves.

The FMUs are built into a tmp dir and run in this process through fmpy's low-level FMU2Slave API
(pythonfmu then uses this interpreter, so the slave modules land in our sys.modules).
"""

from __future__ import annotations

import gc
import shutil
import sys
import time
import uuid
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.validation import validate_fmu
from lxml import etree

from fmu_adapter import SpecSlave, Var, bundle, check_bundle
from fmu_adapter.base import FmuError
from fmu_adapter.units import unit_exponents
from sins_compat import versions
from sins_fmu.fmubuild.build import SRC, BuildError, build_fmu, build_fmus

DISCARD, FATAL = 2, 4

SLAVE_SOURCE = '''
import weakref
from fmu_adapter import check_bundle
from fmu_adapter import SpecSlave, Var
from repo_paths import SRC
try:
    from {ident}_bundle_id import BUNDLE_HASH, BUNDLE_PACKAGES
except ImportError:
    BUNDLE_HASH, BUNDLE_PACKAGES = None, ()
check_bundle(BUNDLE_HASH, BUNDLE_PACKAGES)

INSTANCES = []  # weak references, so a test can check that freed instances are collected

N = 13

class {cls}(SpecSlave):
    DESCRIPTION = "adapter test slave"
    DEFAULT_EXPERIMENT = dict(start=0.0, stop=10.0, step=0.1)
    VARIABLES = (
        Var("gain", "Real", "parameter", start=2.0, unit="1", description="gain", min=0.0, max=10.0),
        Var("lat0_rad", "Real", "parameter", start=0.5, unit="rad", display_unit="deg",
            description="initial latitude", min=-1.5708, max=1.5708),
        Var("bias_radps", "Real", "parameter", start=0.0, unit="rad/s", display_unit="deg/h",
            description="gyro bias", variability="tunable"),
        Var("fail_at_s", "Real", "parameter", start=-1.0, unit="s", description="raise in on_step from here"),
        Var("algorithm", "String", "parameter", start="switching",
            choices=("switching", "euler", "quaternion"), description="algorithm"),
        Var("seed", "Integer", "parameter", start=1, min=0, max=1000, description="seed (13 fails)"),
        Var("in_x_mps2", "Real", "input", start=0.0, unit="m/s2", description="input"),
        *(Var(f"u{{k:02d}}", "Real", "input", start=0.0, description="bench input") for k in range(N)),
        Var("y_mps2", "Real", "output", start=0.0, unit="m/s2", description="gain * input"),
        Var("lat_rad", "Real", "output", start=0.0, unit="rad", display_unit="deg", description="latitude"),
        Var("mode", "Integer", "output", start=1, description="1 switching, 2 euler, 3 quaternion"),
        *(Var(f"w{{k:02d}}", "Real", "output", start=0.0, description="bench output") for k in range(N)),
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        INSTANCES.append(weakref.ref(self))

    def on_initialize(self):
        if self.i[self.IIDX["seed"]] == 13:
            raise ValueError("seed = 13 is not allowed by on_initialize")
        self.r[self.IDX["lat_rad"]] = self.r[self.IDX["lat0_rad"]]
        self.i[self.IIDX["mode"]] = 1 + ("switching", "euler", "quaternion").index(self.s[self.SIDX["algorithm"]])

    def on_step(self, t, h):
        r, X = self.r, self.IDX
        if 0 <= r[X["fail_at_s"]] <= t:
            raise RuntimeError("boom")
        r[X["y_mps2"]] = r[X["gain"]] * r[X["in_x_mps2"]]
        r[self.W] = r[self.U]

{cls}.U = {cls}.span("u00", "u12")
{cls}.W = {cls}.span("w00", "w12")
'''


def write_slave(directory: Path, module: str, cls: str) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    script = directory / f"{module}.py"
    script.write_text(SLAVE_SOURCE.format(ident=cls.lower(), cls=cls))
    return script


ADAPTER = SRC / "fmu_adapter"


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu")
    script = write_slave(d / "src", "adapter_tslave", "AdapterT")
    return build_fmu(script, "AdapterT", dest=d / "out", packages=[ADAPTER], force=True)


class Instance:
    """An FMU2Slave with a log collector (loggingOn=True: pythonfmu drops all messages otherwise)."""

    def __init__(self, path, name="inst", unzipdir=None):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log = []
        self._cb = fmi2CallbackFunctions()
        self._cb.logger = fmi2CallbackLoggerTYPE(self._logger)
        self._cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipdir or extract(str(path)),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self._cb, loggingOn=True)

    def _logger(self, env, instance, status, category, message):
        # pythonfmu passes the text as printf format: fmu_adapter escapes '%' as '%%'
        self.log.append((status, message.decode().replace("%%", "%")))

    def messages(self, status=None):
        return "\n".join(m for s, m in self.log if status is None or s == status)

    def init(self, **params):
        f = self.fmu
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        for k, v in params.items():
            if isinstance(v, str):
                f.setString([self.vr[k]], [v])
            elif isinstance(v, int):
                f.setInteger([self.vr[k]], [v])
            else:
                f.setReal([self.vr[k]], [v])
        f.exitInitializationMode()

    def real(self, name):
        return self.fmu.getReal([self.vr[name]])[0]

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


# ---- modelDescription ---------------------------------------------------------------------------

def test_fmu_validates_with_fmpy(fmu):
    assert validate_fmu(str(fmu)) == []


def test_model_description_content(fmu):
    with zipfile.ZipFile(fmu) as z:
        root = etree.fromstring(z.read("modelDescription.xml"))
    tags = [e.tag for e in root if isinstance(e.tag, str)]
    assert tags == ["CoSimulation", "UnitDefinitions", "LogCategories", "DefaultExperiment",
                    "ModelVariables", "ModelStructure"]
    assert root.find("CoSimulation").get("canGetAndSetFMUstate") == "false"
    units = {u.get("name"): u for u in root.find("UnitDefinitions")}
    assert set(units) == {"1", "rad", "rad/s", "s", "m/s2"}
    assert dict(units["m/s2"].find("BaseUnit").attrib) == {"m": "1", "s": "-2"}
    assert dict(units["rad/s"].find("BaseUnit").attrib) == {"rad": "1", "s": "-1"}
    assert dict(units["1"].find("BaseUnit").attrib) == {}
    du = {d.get("name"): float(d.get("factor")) for d in units["rad/s"].iter("DisplayUnit")}
    assert du["deg/h"] == 206264.80624709636 and du["deg/s"] == 57.29577951308232
    de = root.find("DefaultExperiment")
    assert (de.get("startTime"), de.get("stopTime"), de.get("stepSize")) == ("0.0", "10.0", "0.1")

    sv = {v.get("name"): v for v in root.find("ModelVariables")}
    assert all(v.get("description") for v in sv.values())
    lat0 = sv["lat0_rad"]
    assert (lat0.get("causality"), lat0.get("variability"), lat0.get("initial")) == ("parameter", "fixed", "exact")
    assert dict(lat0[0].attrib) == {"start": "0.5", "unit": "rad", "displayUnit": "deg",
                                    "min": "-1.5708", "max": "1.5708"}
    assert sv["bias_radps"].get("variability") == "tunable"
    assert sv["seed"][0].get("min") == "0" and sv["seed"][0].get("max") == "1000"
    assert "one of: switching, euler, quaternion" in sv["algorithm"].get("description")
    assert sv["in_x_mps2"].get("variability") == "continuous" and sv["in_x_mps2"].get("initial") is None
    mode = sv["mode"]
    assert (mode.get("variability"), mode.get("initial")) == ("discrete", "calculated")
    assert sv["y_mps2"][0].get("start") is None  # initial="calculated" must not have a start

    index = {v.get("name"): str(k + 1) for k, v in enumerate(root.find("ModelVariables"))}
    outputs = sorted(index[n] for n, v in sv.items() if v.get("causality") == "output")
    ms = root.find("ModelStructure")
    assert [e.tag for e in ms] == ["Outputs", "InitialUnknowns"]
    for node in ms:
        assert sorted(u.get("index") for u in node) == outputs
        assert all(u.get("dependencies") is None for u in node)  # absent = depends on all knowns


def test_unit_exponents():
    assert unit_exponents("m/s2") == {"m": 1, "s": -2}
    assert unit_exponents("rad/s") == {"rad": 1, "s": -1}
    assert unit_exponents("1") == {} and unit_exponents("1/s") == {"s": -1}
    assert unit_exponents("m2/s/s") == {"m": 2, "s": -2}
    with pytest.raises(ValueError, match="UNITS"):
        unit_exponents("rad/sqrt(s)")
    assert unit_exponents("rad/sqrt(s)", {"rad/sqrt(s)": None}) is None


def test_var_defaults_and_spec_errors():
    assert Var("a", "Real", "parameter", 1.0).variability == "fixed"
    assert Var("a", "Real", "output", 1.0).variability == "continuous"
    assert Var("a", "Integer", "output", 1).variability == "discrete"
    assert Var("a", "Boolean", "input", False).variability == "discrete"
    assert Var("a", "String", "output", "x").variability == "discrete"
    with pytest.raises(ValueError, match="not allowed"):
        Var("a", "Integer", "output", 1, variability="continuous")
    with pytest.raises(ValueError, match="outside"):
        Var("a", "Real", "parameter", 5.0, min=0.0, max=1.0)
    with pytest.raises(ValueError, match="not one of"):
        Var("a", "String", "parameter", "z", choices=("x", "y"))
    with pytest.raises(ValueError, match="display unit"):
        type("Bad", (SpecSlave,), dict(VARIABLES=(Var("a", "Real", "output", 0.0, unit="m", display_unit="deg"),),
                                       on_step=lambda self, t, h: None))


# ---- stepping -----------------------------------------------------------------------------------

def test_initialize_and_step(fmu):
    x = Instance(fmu)
    x.init(gain=3.0, lat0_rad=0.25, algorithm="euler", seed=7)
    assert x.real("lat_rad") == 0.25                       # computed in on_initialize
    assert x.fmu.getInteger([x.vr["mode"]]) == [2]
    assert x.fmu.getString([x.vr["algorithm"]]) == [b"euler"]
    x.fmu.setReal([x.vr["in_x_mps2"]], [2.0])
    x.fmu.doStep(0.0, 0.1)
    assert x.real("y_mps2") == 6.0
    u = [x.vr[f"u{k:02d}"] for k in range(13)]
    w = [x.vr[f"w{k:02d}"] for k in range(13)]
    x.fmu.setReal(u, [float(k) + 0.5 for k in range(13)])
    x.fmu.doStep(0.1, 0.1)
    assert x.fmu.getReal(w) == [float(k) + 0.5 for k in range(13)]
    x.fmu.setReal([x.vr["bias_radps"]], [1e-5])           # tunable: allowed after initialization
    assert x.real("bias_radps") == 1e-5
    assert not x.messages(3)
    x.close()


def test_nan_input_is_an_error_status_with_message(fmu):
    x = Instance(fmu)
    x.init()
    x.fmu.setReal([x.vr["in_x_mps2"]], [1.0])
    x.fmu.doStep(0.0, 0.1)
    x.fmu.setReal([x.vr["in_x_mps2"]], [float("nan")])
    with pytest.raises(FMICallException) as e:
        x.fmu.doStep(0.1, 0.1)
    assert e.value.status == DISCARD
    msg = x.messages(3)  # logged with fmi2Error status
    assert "AdapterT 'inst'" in msg and "in_x_mps2 = nan" in msg and "t = 0.1 s" in msg
    assert x.real("y_mps2") == 2.0                         # untouched
    x.fmu.setReal([x.vr["in_x_mps2"]], [1.5])              # the instance is still usable
    x.fmu.doStep(0.1, 0.1)
    assert x.real("y_mps2") == 3.0
    x.close()


def test_exception_in_on_step(fmu):
    x = Instance(fmu)
    x.init(fail_at_s=0.2)
    x.fmu.setReal([x.vr["in_x_mps2"]], [1.0])
    x.fmu.doStep(0.0, 0.1)
    x.fmu.doStep(0.1, 0.1)
    with pytest.raises(FMICallException) as e:
        x.fmu.doStep(0.2, 0.1)
    assert e.value.status == DISCARD
    msg = x.messages(3)
    assert "t = 0.2 s: on_step failed: RuntimeError: boom (at " in msg and "in on_step)" in msg
    with pytest.raises(FMICallException):                   # latched: state may be inconsistent
        x.fmu.doStep(0.3, 0.1)
    assert "refusing to step after an earlier error" in x.messages(3)
    x.close()


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_non_finite_output_is_refused_and_not_emitted(fmu):
    x = Instance(fmu)
    x.init(gain=10.0)
    x.fmu.setReal([x.vr["in_x_mps2"]], [1.0])
    x.fmu.doStep(0.0, 0.1)
    x.fmu.setReal([x.vr["in_x_mps2"]], [1e308])             # 10 * 1e308 = inf
    with pytest.raises(FMICallException) as e:
        x.fmu.doStep(0.1, 0.1)
    assert e.value.status == DISCARD
    assert "non-finite output y_mps2 = inf" in x.messages(3)
    assert x.real("y_mps2") == 10.0                         # previous value restored
    x.close()


@pytest.mark.parametrize("params, expected", [
    (dict(lat0_rad=float("nan")), "lat0_rad = nan is not finite"),
    (dict(lat0_rad=2.0), "lat0_rad = 2.0 rad is outside [-1.5708, 1.5708] rad"),
    (dict(gain=-1.0), "gain = -1.0 is outside [0.0, 10.0]"),
    (dict(algorithm="rk4"), "algorithm = 'rk4' is not one of 'switching', 'euler', 'quaternion'"),
    (dict(seed=-3), "seed = -3 is outside [0, 1000]"),
    (dict(seed=13), "seed = 13 is not allowed by on_initialize"),
])
def test_bad_parameter_fails_exit_initialization(fmu, params, expected):
    x = Instance(fmu)
    with pytest.raises(FMICallException) as e:
        x.init(**params)
    assert e.value.function == "fmi2ExitInitializationMode" and e.value.status == FATAL
    msg = x.messages()
    assert expected in msg and "AdapterT 'inst': exitInitializationMode" in msg
    assert "unknown error" not in msg
    x.close()                                               # the host survives terminate/free
    gc.collect()
    mod = sys.modules["adapter_tslave"]
    assert all(ref() is None for ref in mod.INSTANCES)      # refcounts balanced: freed, not leaked


def test_set_refused_after_initialization(fmu):
    x = Instance(fmu)
    x.init()
    with pytest.raises(FMICallException) as e:
        x.fmu.setReal([x.vr["lat0_rad"]], [0.3])
    assert e.value.status == FATAL
    assert "cannot set parameter 'lat0_rad' after initialization (variability fixed)" in x.messages()
    x.close()
    y = Instance(fmu)
    y.init()
    with pytest.raises(FMICallException):
        y.fmu.setReal([y.vr["bias_radps"]], [float("inf")])  # tunable, but still validated
    assert "bias_radps = inf is not finite" in y.messages()
    y.close()


def test_type_mismatch_names_the_variable(fmu):
    x = Instance(fmu)
    with pytest.raises(FMICallException):
        x.fmu.setReal([x.vr["seed"]], [1.0])
    assert "variable 'seed' (valueReference 5) is Integer, not Real" in x.messages()
    x.close()


def test_two_instances_keep_separate_state(fmu):
    a, b = Instance(fmu, "a"), Instance(fmu, "b")
    c = Instance(fmu, "c", unzipdir=a.fmu.unzipDirectory)   # same shared library, third instance
    a.init(gain=2.0)
    b.init(gain=5.0, algorithm="quaternion")
    c.init()
    for inst, u in ((a, 1.0), (b, 3.0), (c, -1.0)):
        inst.fmu.setReal([inst.vr["in_x_mps2"]], [u])
    for inst in (a, b, c):
        inst.fmu.doStep(0.0, 0.1)
    assert (a.real("y_mps2"), b.real("y_mps2"), c.real("y_mps2")) == (2.0, 15.0, -2.0)
    assert b.fmu.getInteger([b.vr["mode"]]) == [3] and a.fmu.getInteger([a.vr["mode"]]) == [1]
    for inst in (a, b, c):
        inst.close()


def test_bundle_mismatch_fails_instantiation(tmp_path):
    script = write_slave(tmp_path / "src", "adapter_tslave_bad", "AdapterBad")
    path = build_fmu(script, "AdapterBad", dest=tmp_path / "out", packages=[ADAPTER], force=True)
    unzipdir = Path(extract(str(path)))
    (unzipdir / "resources" / "adapterbad_bundle_id.py").write_text(
        f"BUNDLE_HASH = {'0' * 64!r}\nBUNDLE_PACKAGES = ('fmu_adapter',)\n")
    with pytest.raises(Exception, match="Failed to instantiate"):
        Instance(path, unzipdir=str(unzipdir))
    sys.modules.pop("adapter_tslave_bad", None)
    sys.modules.pop("adapterbad_bundle_id", None)


def test_another_pythonfmu_fails_instantiation_with_the_reason(tmp_path, monkeypatch):
    """sins_compat's workarounds of the wrapper are pythonfmu 0.7.0's: under another version the
    slave's import (check_bundle) refuses, fmi2Instantiate fails and the fatal log names the
    version found, the one expected and the workarounds; the host process carries on."""
    script = write_slave(tmp_path / "src", "adapter_tslave_ver", "AdapterVer")
    path = build_fmu(script, "AdapterVer", dest=tmp_path / "out", packages=[ADAPTER], force=True)
    real = versions.installed
    monkeypatch.setattr(versions, "installed", lambda d: "0.7.1" if d == "pythonfmu" else real(d))
    inst = Instance.__new__(Instance)
    try:
        with pytest.raises(Exception, match="Failed to instantiate"):
            Instance.__init__(inst, path, "v")
        msg = inst.messages(FATAL)
        assert "pythonfmu 0.7.1 found" in msg and "pythonfmu==0.7.0" in msg, inst.log
        assert "re-execution of the slave script" in msg and "fatal path" in msg
        assert "adapter_tslave_ver" not in sys.modules     # the slave was never imported
    finally:
        sys.modules.pop("adapter_tslave_ver", None)
        sys.modules.pop("adapterver_bundle_id", None)
    monkeypatch.undo()
    ok = Instance(path, "ok")                            # the same FMU under 0.7.0
    ok.init(gain=3.0)
    ok.fmu.setReal([ok.vr["in_x_mps2"]], [2.0])
    ok.fmu.doStep(0.0, 0.1)
    assert ok.real("y_mps2") == 6.0
    ok.close()
    sys.modules.pop("adapter_tslave_ver", None)
    sys.modules.pop("adapterver_bundle_id", None)


def test_build_refuses_another_pythonfmu(tmp_path, monkeypatch):
    script = write_slave(tmp_path / "src", "adapter_tslave_bver", "AdapterBver")
    real = versions.installed
    monkeypatch.setattr(versions, "installed", lambda d: "0.8.0" if d == "pythonfmu" else real(d))
    with pytest.raises(BuildError) as e:
        build_fmu(script, "AdapterBver", dest=tmp_path / "out", packages=[ADAPTER], force=True)
    msg = str(e.value)
    assert msg.startswith("AdapterBver: ") and "\n" not in msg
    assert "pythonfmu 0.8.0 found" in msg and "pythonfmu==0.7.0" in msg
    assert not (tmp_path / "out" / "AdapterBver.fmu").exists()


SHARED_SOURCE = '''
from fmu_adapter import check_bundle
from fmu_adapter import SpecSlave, Var
from {ident}_bundle_id import BUNDLE_HASH, BUNDLE_PACKAGES
check_bundle(BUNDLE_HASH, BUNDLE_PACKAGES)
from {pkg} import {sub}

class {cls}(SpecSlave):
    VARIABLES = (Var("y", "Real", "output", 0.0, description="value from the shared package"),)

    def on_step(self, t, h):
        self.r[0] = {sub}.VALUE
'''


def test_second_fmu_imports_from_its_own_copy_when_the_first_is_gone(tmp_path):
    """Two FMUs share sys.modules; the first one's folder is deleted (as fmpy.simulate_fmu does)
    before the second imports a submodule the first never imported."""
    pkg_name = f"sharedpkg_{uuid.uuid4().hex[:8]}"
    pkg = tmp_path / "pkgs" / pkg_name
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("VALUE = 1.0\n")
    (pkg / "b.py").write_text("VALUE = 2.0\n")
    fmus = {}
    for cls, sub in (("SharedA", "a"), ("SharedB", "b")):
        script = tmp_path / "src" / f"{cls.lower()}_slave.py"
        script.parent.mkdir(exist_ok=True)
        script.write_text(SHARED_SOURCE.format(ident=cls.lower(), pkg=pkg_name, sub=sub, cls=cls))
        fmus[cls] = build_fmu(script, cls, dest=tmp_path / "out", packages=[ADAPTER, pkg])
    assert pkg_name not in sys.modules  # the builds left no trace
    try:
        a = Instance(fmus["SharedA"], "a")
        a.init()
        a.fmu.doStep(0.0, 0.1)
        assert a.real("y") == 1.0
        first_dir = a.fmu.unzipDirectory
        a.close()
        shutil.rmtree(first_dir)
        assert str(Path(first_dir) / "resources" / pkg_name) in sys.modules[pkg_name].__path__
        b = Instance(fmus["SharedB"], "b")
        b.init()
        b.fmu.doStep(0.0, 0.1)
        assert b.real("y") == 2.0
        b.close()
    finally:
        for name in [n for n in sys.modules if n.startswith((pkg_name, "shared"))]:
            sys.modules.pop(name)


# ---- direct (in-Python) use ---------------------------------------------------------------------

def _direct_class(tmp_path, name):
    ns = {}
    exec(SLAVE_SOURCE.format(ident=f"nonexistent_{name}", cls=name), ns)
    return ns[name]


def test_direct_get_set_value_and_errors(tmp_path):
    cls = _direct_class(tmp_path, "Direct")
    s = cls(instance_name="d")
    vr = {v.name: k for k, v in enumerate(cls.VARIABLES)}
    s.set_real([vr["gain"], vr["in_x_mps2"]], [4.0, 0.5])
    assert s.get_real([vr["gain"], vr["in_x_mps2"]]) == [4.0, 0.5]
    assert s.value("gain") == 4.0 and s.value("algorithm") == "switching" and s.value("seed") == 1
    s.set_string([vr["algorithm"]], ["euler"])
    s.exit_initialization_mode()
    assert s.do_step(0.0, 0.1) is True and s.value("y_mps2") == 2.0 and s.value("mode") == 2
    with pytest.raises(TypeError, match="'mode' .* is Integer, not Real"):
        s.get_real([vr["mode"]])
    with pytest.raises(FmuError, match="cannot set output 'y_mps2'"):
        s.set_real([vr["y_mps2"]], [1.0])
    with pytest.raises(FmuError, match="no variable with valueReference 999"):
        s.get_integer([999])
    assert s.last_error.startswith("Direct 'd': no variable")


def _raises(f):
    try:
        f()
    except FmuError as e:
        return str(e)
    finally:
        gc.collect()  # the traceback (frames referencing the slave) sits in a reference cycle
    return None


def test_refcounts_are_balanced_only_at_the_wrapper_boundary(tmp_path):
    cls = _direct_class(tmp_path, "Rc")
    s = cls(instance_name="rc")
    n = sys.getrefcount(s)
    assert "valueReference 999" in _raises(lambda: s.get_integer([999]))
    assert sys.getrefcount(s) == n + 1   # exactly the one reference the wrapper will drop

    class Nested(cls):
        def on_step(self, t, h):
            self.get_integer([999])        # raised inside on_step: do_step handles it, no incref

    s = Nested(instance_name="nested")
    s.exit_initialization_mode()
    n = sys.getrefcount(s)
    assert s.do_step(0.0, 0.1) is False
    gc.collect()
    assert sys.getrefcount(s) == n and "on_step failed: FmuError" in s.last_error


def test_step_errors_fatal_option(tmp_path):
    cls = type("Fatal", (_direct_class(tmp_path, "FatalBase"),), dict(STEP_ERRORS_FATAL=True))
    s = cls(instance_name="f")
    s.exit_initialization_mode()
    s.set_real([cls.VARIABLES.index(cls._SPEC["in_x_mps2"])], [float("inf")])
    n = sys.getrefcount(s)
    assert "non-finite input in_x_mps2 = inf" in _raises(lambda: s.do_step(0.0, 0.1))
    assert sys.getrefcount(s) == n + 1
    assert not s.log_queue                 # not logged: that would wipe the exception text


# ---- bundle identity ----------------------------------------------------------------------------

def _make_package(root: Path, name: str, text: str) -> Path:
    pkg = root / name
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text(text)
    (pkg / "sub" / "mod.py").write_text("X = 1\n")
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "junk.py").write_text("ignored")
    return pkg


def test_bundle_hash_properties(tmp_path):
    a = _make_package(tmp_path / "a", "pkg", "A = 1\n")
    b = _make_package(tmp_path / "b", "pkg", "A = 1\n")
    assert bundle.bundle_hash([a]) == bundle.bundle_hash([b])             # location independent
    assert bundle.bundle_hash([a, ADAPTER]) == bundle.bundle_hash([ADAPTER, a])
    (a / "__pycache__" / "junk.py").write_text("changed")
    bundle.clear_cache()
    assert bundle.bundle_hash([a]) == bundle.bundle_hash([b])             # __pycache__ ignored
    (a / "sub" / "mod.py").write_text("X = 2\n")
    assert bundle.bundle_hash([a]) == bundle.bundle_hash([b])             # cached per directory
    bundle.clear_cache()
    assert bundle.bundle_hash([a]) != bundle.bundle_hash([b])


def test_check_bundle(tmp_path, monkeypatch):
    name = f"bundlepkg_{uuid.uuid4().hex[:8]}"
    pkg = _make_package(tmp_path, name, "A = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    good = bundle.bundle_hash([pkg])
    check_bundle(good, packages=[name])
    check_bundle(None, packages=[name])                                  # source tree: no check
    with pytest.raises(ImportError) as e:
        check_bundle("f" * 64, packages=[name])
    text = str(e.value)
    assert f"this FMU was built with core {'f' * 16} but the process already loaded core {good[:16]}" in text
    assert str(pkg) in text and "rebuild all FMUs with the same sins-fmu version" in text
    sys.modules.pop(name, None)


def test_check_bundle_without_hash_inside_an_fmu_is_an_error(tmp_path):
    (tmp_path / "slavemodule.txt").write_text("x")
    code = compile("from fmu_adapter import check_bundle\ncheck_bundle(None)\n", str(tmp_path / "x.py"), "exec")
    with pytest.raises(ImportError, match="runs inside an FMU but has no bundle hash"):
        exec(code, {"__file__": str(tmp_path / "x.py")})


# ---- build --------------------------------------------------------------------------------------

def test_build_skips_when_up_to_date_and_rebuilds_when_sources_change(tmp_path):
    script = write_slave(tmp_path / "src", "adapter_tslave_up", "AdapterUp")
    pkgs = tmp_path / "pkgs"
    pkg = Path(shutil.copytree(ADAPTER, pkgs / "fmu_adapter"))
    out = tmp_path / "out"
    path = build_fmu(script, "AdapterUp", dest=out, packages=[pkg])
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        assert not any("__pycache__" in n for n in names)
        ident = z.read("resources/adapterup_bundle_id.py").decode()
    assert bundle.bundle_hash([ADAPTER]) in ident
    mtime = path.stat().st_mtime_ns
    assert build_fmu(script, "AdapterUp", dest=out, packages=[pkg]).stat().st_mtime_ns == mtime
    time.sleep(0.01)
    (pkg / "base.py").touch()
    assert build_fmu(script, "AdapterUp", dest=out, packages=[pkg]).stat().st_mtime_ns > mtime
    assert sorted(p.name for p in out.iterdir()) == ["AdapterUp.fmu"]  # no temp files left


def test_failed_build_leaves_no_fmu(tmp_path):
    out = tmp_path / "out"
    script = write_slave(tmp_path / "src", "adapter_tslave_wrong", "Other")
    with pytest.raises(BuildError, match="must import wrong_bundle_id and call check_bundle"):
        build_fmu(script, "Wrong", dest=out, packages=[ADAPTER], force=True)
    script.write_text(script.read_text() + "# wrong_bundle_id\n")
    with pytest.raises(BuildError, match="defines model class 'Other', expected 'Wrong'"):
        build_fmu(script, "Wrong", dest=out, packages=[ADAPTER], force=True)
    broken = tmp_path / "src" / "adapter_tslave_broken.py"
    broken.write_text("this is not python\n")
    with pytest.raises(BuildError):
        build_fmu(broken, "Broken", dest=out, packages=[ADAPTER], force=True)
    assert list(out.iterdir()) == []
    assert "adapter_tslave_wrong" not in sys.modules


def test_build_fmus_rejects_unknown_names(tmp_path):
    with pytest.raises(BuildError, match="unknown FMU 'Nope'"):
        build_fmus(tmp_path, only=["Nope"])


# ---- the per-step fast path: input hint, vouched outputs ----------------------------------------

def test_non_finite_input_hint_is_exact_and_clears(tmp_path):
    """set_real only hints that an input may be non-finite; do_step then checks exactly, refuses
    the step (computing nothing), and steps normally once the input is finite again. A sum that
    overflows is only a hint: finite inputs are stepped."""
    cls = _direct_class(tmp_path, "Hint")
    s = cls(instance_name="hint")
    vr = {v.name: k for k, v in enumerate(cls.VARIABLES)}
    s.exit_initialization_mode()
    s.set_real([vr["in_x_mps2"]], [1.0])
    assert s.do_step(0.0, 0.1) is True and not s._inputs_suspect
    s.set_real([vr["in_x_mps2"], vr["u00"]], [float("nan"), 1.0])
    assert s.do_step(0.1, 0.1) is False
    assert "non-finite input in_x_mps2 = nan" in s.last_error and s.value("y_mps2") == 2.0
    s.set_real([vr["in_x_mps2"]], [1.5])                  # the master fixes the input and retries
    assert s.do_step(0.1, 0.1) is True and s.value("y_mps2") == 3.0 and not s._inputs_suspect
    s.set_real([vr["u00"], vr["u01"]], [1e308, 1e308])      # sum overflows: a hint, not an error
    assert s._inputs_suspect and s.do_step(0.2, 0.1) is True and s.value("w01") == 1e308


def test_fmu_state_with_non_finite_input_is_checked_after_restore(tmp_path):
    cls = type("HintState", (_direct_class(tmp_path, "HintStateBase"),), dict(STATE_ATTRS=()))
    s = cls(instance_name="hs")
    vr = {v.name: k for k, v in enumerate(cls.VARIABLES)}
    s.exit_initialization_mode()
    s.set_real([vr["in_x_mps2"]], [float("inf")])
    bad = s._get_fmu_state()
    s.set_real([vr["in_x_mps2"]], [1.0])
    assert s.do_step(0.0, 0.1) is True
    s._set_fmu_state(bad)                                   # the restored input is inf again
    assert s.do_step(0.0, 0.1) is False and "non-finite input in_x_mps2 = inf" in s.last_error


def test_checked_outputs_model_must_vouch(tmp_path):
    """A CHECKED_OUTPUTS model's do_step trusts on_step's True (no backup, no scan); any other
    return value is a failed step, not a silently accepted one."""
    base = _direct_class(tmp_path, "Vouch")

    class Vouching(base):
        CHECKED_OUTPUTS = True

        def on_step(self, t, h):
            super().on_step(t, h)
            return True

    class Forgetful(base):
        CHECKED_OUTPUTS = True              # but on_step returns None

    vr = {v.name: k for k, v in enumerate(base.VARIABLES)}
    a, b = Vouching(instance_name="a"), Forgetful(instance_name="b")
    for s in (a, b):
        s.exit_initialization_mode()
        s.set_real([vr["in_x_mps2"]], [1.0])
    assert a.do_step(0.0, 0.1) is True and a.value("y_mps2") == 2.0
    assert b.do_step(0.0, 0.1) is False
    assert "on_step returned None: a CHECKED_OUTPUTS model must return True" in b.last_error
    assert b.do_step(0.1, 0.1) is False and "refusing to step" in b.last_error


def test_get_set_memo_follows_the_references(tmp_path):
    """get/set remember the last references (a master repeats them every step): alternating,
    overlapping, contiguous (struct/memoryview copies) and scattered (numpy) references all read
    and write exactly the store entries the valueReferences name."""
    cls = _direct_class(tmp_path, "Memo")
    s = cls(instance_name="memo")
    vr = {v.name: k for k, v in enumerate(cls.VARIABLES)}
    s.exit_initialization_mode()
    u = [vr[f"u{k:02d}"] for k in range(13)]
    cases = [u, u[2:5], u, [u[4], u[0], u[7]], u[:1], [u[3], vr["in_x_mps2"]], u]
    rng = np.random.default_rng(5)
    for refs in cases * 2:
        values = rng.normal(size=len(refs)).tolist()
        s.set_real(list(refs), values)
        assert s.get_real(list(refs)) == values
        assert [s.r[cls.IDX[cls.VARIABLES[k].name]] for k in refs] == values   # the store itself
        other = [k for k in u if k not in refs]
        assert s.get_real(other) == [s.r[cls.IDX[cls.VARIABLES[k].name]] for k in other]


def test_set_memo_does_not_outlive_initialization_or_a_restore(tmp_path):
    """A parameter set before exitInitializationMode is remembered; the same set afterwards must
    still be refused, and allowed again after restoring a state taken before initialization."""
    cls = type("MemoState", (_direct_class(tmp_path, "MemoStateBase"),), dict(STATE_ATTRS=()))
    s = cls(instance_name="ms")
    vr = {v.name: k for k, v in enumerate(cls.VARIABLES)}
    s.set_real([vr["gain"]], [3.0])
    s.set_real([vr["gain"]], [4.0])                         # through the memo
    before = s._get_fmu_state()
    s.exit_initialization_mode()
    with pytest.raises(Exception, match="cannot set parameter 'gain' after initialization"):
        s.set_real([vr["gain"]], [5.0])
    assert s.value("gain") == 4.0
    s._set_fmu_state(before)
    s.set_real([vr["gain"]], [6.0])
    assert s.value("gain") == 6.0
