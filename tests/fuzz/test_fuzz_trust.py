"""Fuzz families of the trust boundary (docs/hardening.md, "Trust model"): component names, paths
bound inside an SSP, and extreme time values, each from the SSP's text or the command line.

Every case ends in a prepared run inside its limits or in one InputError line naming the value;
nothing is ever written outside the temporary folder, no host file is read."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from fuzz_inputs import FUZZ
from hypothesis import given
from hypothesis import strategies as st

from sins_fmu import ssp
from sins_fmu.cosim.setup import MAX_STEPS, prepare
from sins_fmu.exceptions import InputError
from ssp_edit import rewrite_ssd


def _xml_attr(text: str) -> str:
    return (text.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
            .replace(">", "&gt;"))


def _snapshot(root: Path) -> set:
    return {p for p in root.rglob("*")}


# Names that would escape aim only at the test's own folder ("@" stands for its absolute path,
# without the leading /), so that a regression writes nothing outside it.
names = st.one_of(
    st.text(min_size=1, max_size=30),
    st.builds(lambda n, tail: "../" * n + tail, st.integers(1, 40), st.sampled_from(["@/x", "@/watch/x"])),
    st.sampled_from(["/@/abs", "C:\\x", "a/../../b", ".", "..", "Imü", "a%20b", "a'b\"c", "x" * 200,
                     "\u202eevil", "a\u0000b"]),
)


@FUZZ
@given(name=names)
def test_component_names(stub_ssp, tmp_path_factory, name):
    d = tmp_path_factory.mktemp("names")
    name = name.replace("@", str(d).lstrip("/"))
    if any(ord(c) < 0x20 and c not in "\t\n\r" or 0xD800 <= ord(c) <= 0xDFFF or c in "\ufffe\uffff"
           for c in name):
        return  # not representable in XML: the SSD's parser refuses the file as a whole
    watch = d / "watch"
    watch.mkdir()
    before = _snapshot(d)

    def edit(text):
        for attr in ("name", "startElement", "endElement"):
            text = text.replace(f'{attr}="Imu"', f'{attr}="{_xml_attr(name)}"')
        return text

    evil = rewrite_ssd(Path(stub_ssp), d / "evil.ssp", edit)
    before.add(evil)
    try:
        setup = prepare(evil, stop_time=0.1)
    except InputError as e:
        assert "\n" not in str(e)
    else:
        try:
            got = [n for n in setup.components if n not in ("Trajectory", "Ins")]
            assert got and got[0].isidentifier()
            assert all(c.unzipdir.parent == setup.workdir / "_fmus" for c in setup.components.values())
        finally:
            setup.cleanup()
    assert _snapshot(d) == before


bound_paths = st.one_of(
    st.sampled_from(["/etc/passwd", "/proc/self/environ", "../../../../etc/passwd", "resources/../../x",
                     "file:///etc/passwd", "resources/absent.csv", "./../x", "resources//../x", "~/x",
                     "resources\\..\\x", "C:/x", "%2e%2e/x", "resources/./rec.csv", "resources/rec.csv"]),
    st.builds(lambda n, tail: "../" * n + tail, st.integers(0, 30), st.sampled_from(["etc/passwd", "rec.csv"])),
    st.text(min_size=1, max_size=40).filter(lambda s: "\x00" not in s),
)


@pytest.fixture(scope="module")
def playback_base(real_fmus, tmp_path_factory):
    """A playback SSP holding resources/rec.csv (a valid record) and its folder."""
    from imu_fmu import playback_default  # noqa: PLC0415 - the shipped default record

    d = tmp_path_factory.mktemp("bound")
    rec = d / "rec.csv"
    rec.write_bytes(playback_default.PATH.read_bytes())
    return d, {"ImuPlayback": real_fmus["ImuPlayback"], "Ins": real_fmus["Ins"]}, rec


@FUZZ
@given(value=bound_paths)
def test_paths_bound_inside_an_ssp(playback_base, tmp_path_factory, value):
    base, fmus, rec = playback_base
    d = tmp_path_factory.mktemp("case")
    try:
        bound = ssp.write_ssv(d / "bound.ssv", {"file": value})
    except InputError:
        return  # not an SSV value at all
    path = ssp.build_ssp(d / "b.ssp", fmus, {"ImuPlayback": bound}, stop_time=1.0,
                         connections=ssp.playback_connections())
    ssp.add_resources(path, [rec])
    try:
        setup = prepare(path, stop_time=1.0)
    except InputError as e:
        assert "\n" not in str(e) and "ImuPlayback.file" in str(e)
        return
    try:
        (a,) = [a for a in setup.assignments if a.full_name == "ImuPlayback.file"]
        # accepted only as the archive's own member, given to the FMU as its extracted file
        target = Path(a.fmu_value)
        assert target.resolve().is_relative_to(setup.workdir.resolve())
        assert target.read_bytes() == rec.read_bytes()
    finally:
        setup.cleanup()


def _number(x: float) -> str:
    return repr(x)


times = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                  st.sampled_from([0.0, -0.0, 1e-320, 5e-324, 1e308, -1e308, 1e-9, 0.01, 1.0, 2.5e3, 1e7, 1e10]))


@FUZZ
@given(stop=times, step=times, interval=times, where=st.sampled_from(["options", "ssd"]))
def test_extreme_time_values(stub_ssp, tmp_path_factory, stop, step, interval, where):
    d = tmp_path_factory.mktemp("times")
    kwargs = {"output_interval_s": interval}
    path = Path(stub_ssp)
    if where == "options":
        kwargs.update(stop_time=stop, step_s=step)
    else:
        def edit(text):
            text = re.sub(r'stopTime="[^"]*"', f'stopTime="{_number(stop)}"', text)
            return re.sub(r'baseStepSize="[^"]*"', f'baseStepSize="{_number(step)}"', text)
        path = rewrite_ssd(path, d / "t.ssp", edit)
    try:
        setup = prepare(path, **kwargs)
    except InputError as e:
        assert "\n" not in str(e)
        return
    try:
        assert 1 <= setup.n_steps <= MAX_STEPS
        assert math.isfinite(setup.step) and setup.step > 0
        assert setup.record_every >= 1
        if where == "ssd":  # the SSD's own step, never a silent default
            assert setup.step == step
    finally:
        setup.cleanup()


@pytest.mark.parametrize("ssd_edit, words", [
    ('baseStepSize="0"', "baseStepSize = 0.0: must be a finite number > 0"),
    ('baseStepSize="1e-320"', "over the limit"),
    ('stopTime="1e308"', "over the limit"),
    ('baseStepSize="-0.01"', "must be a finite number > 0"),
])
def test_ssd_time_values_are_refused_naming_them(stub_ssp, tmp_path, ssd_edit, words):
    attr = ssd_edit.split("=")[0]

    def edit(text):
        return re.sub(attr + r'="[^"]*"', ssd_edit, text)

    bad = rewrite_ssd(Path(stub_ssp), tmp_path / "t.ssp", edit)
    with pytest.raises(InputError) as e:
        prepare(bad)
    assert words in str(e.value), str(e.value)


@pytest.mark.parametrize("opts, words", [
    ({"stop_time": 1e308}, "--stop-time = 1e+308"),
    ({"step_s": 1e-320}, "--step = 1e-320"),
    ({"step_s": 0.0}, "--step = 0.0"),
    ({"step_s": float("nan")}, "--step = nan"),
    ({"stop_time": 1e7, "step_s": 1e-3}, "1e+10 steps, over the limit of 1e+09"),
    ({"output_interval_s": 1e308}, "--output-interval"),
])
def test_option_time_values_are_refused_naming_the_option(stub_ssp, opts, words):
    with pytest.raises(InputError) as e:
        prepare(stub_ssp, **{"stop_time": 1.0, **opts})
    assert words in str(e.value), str(e.value)


def test_a_schema_violation_is_one_line(stub_ssp, tmp_path):
    """The fuzz case stopTime="inf" (not an xs:double): the schema's message on one line."""
    bad = rewrite_ssd(Path(stub_ssp), tmp_path / "t.ssp", lambda t: re.sub(r'stopTime="[^"]*"', 'stopTime="inf"', t))
    with pytest.raises(InputError) as e:
        prepare(bad)
    msg = str(e.value)
    assert "\n" not in msg and "stopTime" in msg and "xs:double" in msg and "SystemStructureDescription" in msg
