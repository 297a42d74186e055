"""One-line messages that say what to do: a near-miss name gets "did you mean", an SSV or SSD given
where an SSP is expected is named for what it is, an integral float is an Integer."""

from __future__ import annotations

import pytest

from sins_fmu import ssp
from sins_fmu.cosim.setup import prepare
from sins_fmu.exceptions import InputError


@pytest.mark.parametrize("text, hint", [
    ("Ins.algoritm=quaternion", "did you mean 'algorithm'"),
    ("ins.algorithm=quaternion", "did you mean 'Ins'?"),
    ("Ins.align_end=3", "did you mean 'align_end_s'?"),
    ("Imu.SEED=3", "did you mean 'seed'?"),
])
def test_near_miss_names_get_a_suggestion(real_ssp, text, hint):
    with pytest.raises(InputError) as e:
        prepare(real_ssp / "ssp" / "loop.ssp", sets=[text])
    assert hint in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_a_far_miss_gets_no_guess(real_ssp):
    with pytest.raises(InputError) as e:
        prepare(real_ssp / "ssp" / "loop.ssp", sets=["Ins.zzzzzz=1"])
    assert "did you mean" not in str(e.value)


@pytest.mark.parametrize("name, words", [("loop.ssv", "an SSV parameter set, not an SSP archive: give an SSP"),
                                         ("system.ssd", "an SSD (the XML of an SSP), not an SSP archive")])
def test_xml_given_for_an_ssp_is_named(real_ssp, name, words):
    with pytest.raises(InputError) as e:
        prepare(real_ssp / "ssp" / name)
    assert words in str(e.value)


def test_an_integral_float_is_an_integer(real_ssp, tmp_path):
    path = ssp.write_ssv(tmp_path / "my.ssv", {"Imu.seed": 3.0, "Ins.align_end_s": 300.0})
    setup = prepare(real_ssp / "ssp" / "loop.ssp", ssv=[path])
    try:
        seed = [a for a in setup.assignments if a.full_name == "Imu.seed"][-1]
        assert seed.value == 3 and isinstance(seed.value, int)
    finally:
        setup.cleanup()
    with pytest.raises(InputError, match="3.5"):
        prepare(real_ssp / "ssp" / "loop.ssp", ssv=[ssp.write_ssv(tmp_path / "bad.ssv", {"Imu.seed": 3.5})])
    typed = ssp.write_ssv(tmp_path / "typed.ssv", {"seed": 4.0}, variables={"seed": _IntVar()})
    assert ssp.read_ssv(typed)["seed"].type == "Integer" and ssp.read_ssv(typed)["seed"].value == 4


class _IntVar:
    type, causality, unit, declaredType, variability = "Integer", "parameter", None, None, "fixed"


def test_pythonfmu_wrapper_text_is_taken_off():
    from sins_compat.pythonfmu_messages import reason  # noqa: PLC0415 - the unit under test

    fatal = ("Fatal py exception encountered: [exitInitializationMode] PyObject_CallMethod\n"
             "Ins 'Ins': exitInitializationMode: algorithm = 'x' is not one of 'switching'")
    assert reason(fatal) == "exitInitializationMode: algorithm = 'x' is not one of 'switching'"
    ctor = "Fatal py exception encountered: [ctor] findClass\nImportError('this FMU was built with core a')"
    assert reason(ctor) == "ImportError: this FMU was built with core a"
    assert reason("t = 1.0 s: on_step failed:\n  StepSizeError") == "t = 1.0 s: on_step failed: StepSizeError"


def test_an_fmu_refusal_is_one_line_without_pythonfmus_text(real_ssp, tmp_path):
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    r = subprocess.run([sys.executable, "-m", "sins_fmu", "run", str(real_ssp / "ssp" / "loop.ssp"), "--set",
                        "Ins.algorithm=quaternions", "--stop-time", "1", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "'quaternions' is not one of 'switching', 'euler', 'quaternion'" in lines[0]
    assert "Fatal py exception" not in r.stderr and "PyObject" not in r.stderr
