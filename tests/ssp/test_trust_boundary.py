"""What an SSP from elsewhere may not do (docs/hardening.md, "Trust model"): write outside its
temporary folder through a component name, make the kit read a host file through a path it binds,
or smuggle a second copy of a member past the checks."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from imu_fmu import playback_default
from sins_fmu import ssp
from sins_fmu.cosim.setup import prepare
from sins_fmu.exceptions import InputError, SspError
from sins_fmu.ssp import parameters as params_mod
from sins_fmu.ssp.ssd import check_identifier
from ssp_edit import rewrite_ssd

SECRET = "root:$6$SECRET-HASH-THAT-MUST-NOT-LEAK:19000:0:99999:7:::"


def _renamed(stub_ssp: Path, dst: Path, new: str) -> Path:
    """The stub SSP with its component Imu renamed to ``new`` (connections too)."""
    def edit(text):
        for attr in ("name", "startElement", "endElement"):
            text = text.replace(f'{attr}="Imu"', f'{attr}="{new}"')
        return text
    return rewrite_ssd(stub_ssp, dst, edit)


@pytest.mark.parametrize("name", ["Imü", "imu_2", "_x", "Ins2"])
def test_valid_identifiers_pass(name):
    assert check_identifier("here", name) == name


@pytest.mark.parametrize("name", ["", "..", "../x", "a/b", "a\\b", "/abs", "1x", "a.b", "a b", "a'b",
                                  'a"b', "a%b", "a\nb", "x" * 65, None])
def test_bad_identifiers_are_refused_naming_them(name):
    with pytest.raises(SspError, match="not a valid identifier"):
        check_identifier("SystemStructure.ssd: component", name)


@pytest.mark.parametrize("kind", ["relative", "absolute"])
def test_component_name_cannot_place_the_fmu_outside_the_temporary_folder(stub_ssp, tmp_path, kind):
    target = tmp_path / "escaped"
    # relative: enough ../ to leave any temporary folder, then down into tmp_path
    name = str(target) if kind == "absolute" else "../" * 40 + str(target).lstrip("/")
    evil = _renamed(Path(stub_ssp), tmp_path / "evil.ssp", name)
    with pytest.raises(SspError) as e:
        prepare(evil, stop_time=0.1)
    assert "not a valid identifier" in str(e.value) and repr(name)[:40] in str(e.value)
    assert not target.exists()


def test_component_name_refused_by_the_command_with_nothing_written(stub_ssp, tmp_path):
    target = tmp_path / "escaped"
    evil = _renamed(Path(stub_ssp), tmp_path / "evil.ssp", "../" * 40 + str(target).lstrip("/"))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "sins_fmu", "run", str(evil), "--out", str(out),
                        "--stop-time", "0.1"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "not a valid identifier" in r.stderr
    assert not target.exists() and not out.exists()


def test_a_unicode_component_name_runs(stub_ssp, tmp_path):
    ok = _renamed(Path(stub_ssp), tmp_path / "u.ssp", "Imü")
    setup = prepare(ok, stop_time=0.1)
    try:
        assert "Imü" in setup.components
        # the extraction folders are named by the kit, not by the SSP's text
        assert all(c.unzipdir.parent == setup.workdir / "_fmus" and c.unzipdir.name.isdigit()
                   for c in setup.components.values())
    finally:
        setup.cleanup()


# --------------------------------------------------------------------------------------------
# paths bound inside an SSP


@pytest.fixture(scope="module")
def secret_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("host") / "shadow.csv"
    p.write_text(SECRET + "\n1,2,3\n")
    return p


def _playback_ssp(real_fmus, folder: Path, file_value: str, extra: dict | None = None) -> Path:
    """A playback SSP (ImuPlayback -> Ins) whose bound SSV sets ImuPlayback.file."""
    bound = ssp.write_ssv(folder / "bound.ssv", {"file": file_value})
    fmus = {"ImuPlayback": real_fmus["ImuPlayback"], "Ins": real_fmus["Ins"]}
    out = ssp.build_ssp(folder / "bound.ssp", fmus, {"ImuPlayback": bound}, stop_time=1.0,
                        connections=ssp.playback_connections())
    if extra:
        ssp.add_resources(out, [extra["file"]])
    return out


def _bad_values(secret: Path) -> list[str]:
    depth = "../" * 30
    return [str(secret), depth + str(secret).lstrip("/"), "resources/" + depth + str(secret).lstrip("/"),
            f"file://{secret}", "/etc/passwd", "/proc/self/environ", "resources/absent.csv"]


def test_a_bound_path_outside_the_archive_is_refused_without_reading_it(real_fmus, tmp_path, secret_file):
    for i, value in enumerate(_bad_values(secret_file)):
        d = tmp_path / str(i)
        d.mkdir()
        evil = _playback_ssp(real_fmus, d, value)
        with pytest.raises(SspError) as e:
            prepare(evil, stop_time=1.0)
        msg = str(e.value)
        assert "ImuPlayback.file" in msg and "must name a file of the archive" in msg, msg
        assert "SECRET" not in msg and "\n" not in msg


def test_the_command_refuses_a_bound_host_path_with_one_line(real_fmus, tmp_path, secret_file):
    evil = _playback_ssp(real_fmus, tmp_path, str(secret_file))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "sins_fmu", "run", str(evil), "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 2, r.stderr
    assert "SECRET" not in r.stderr + r.stdout
    assert len(r.stderr.strip().splitlines()) == 1 and "ImuPlayback.file" in r.stderr
    assert not out.exists()


def test_a_bound_member_is_the_archives_file_not_the_working_folders(real_fmus, tmp_path, monkeypatch):
    rec = tmp_path / "rec.csv"
    rec.write_bytes(playback_default.PATH.read_bytes())
    good = _playback_ssp(real_fmus, tmp_path, "resources/rec.csv", extra={"file": rec})
    # a file of the same relative name in the working folder must not be what the FMU reads
    work = tmp_path / "work"
    (work / "resources").mkdir(parents=True)
    (work / "resources" / "rec.csv").write_text(SECRET + "\n")
    monkeypatch.chdir(work)
    setup = prepare(good, stop_time=1.0)
    try:
        (a,) = [a for a in setup.assignments if a.full_name == "ImuPlayback.file"]
        assert a.value == "resources/rec.csv" and a.from_archive
        assert Path(a.fmu_value) == (setup.workdir / "resources" / "rec.csv").resolve()
        assert Path(a.fmu_value).read_bytes() == rec.read_bytes()
    finally:
        setup.cleanup()


def test_a_path_on_the_command_line_is_the_users_choice(real_fmus, tmp_path, secret_file):
    """--set is trusted: it may name any file (here one that is not a record: the reader's own
    error names it)."""
    good = _playback_ssp(real_fmus, tmp_path, "")
    setup = prepare(good, stop_time=1.0, sets=[f"ImuPlayback.file={secret_file}"])
    try:
        eff = params_mod.effective(setup.assignments)["ImuPlayback.file"]
        assert eff.value == str(secret_file) and eff.fmu_value is None and not eff.from_archive
    finally:
        setup.cleanup()


# --------------------------------------------------------------------------------------------
# duplicate members


def _duplicate(src: Path, dst: Path, member: str, data: bytes) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            zout.writestr(info, zin.read(info.filename))
        import warnings  # noqa: PLC0415 - zipfile warns about the duplicate, which is the point

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            zout.writestr(member, data)
    return dst


def test_a_member_that_appears_twice_is_refused(stub_ssp, tmp_path):
    ssd = zipfile.ZipFile(stub_ssp).read(ssp.SSD_FILE)
    dup = _duplicate(Path(stub_ssp), tmp_path / "dup.ssp", ssp.SSD_FILE, ssd)
    with pytest.raises(SspError, match="appears twice"):
        ssp.extract_ssp(dup, dest=tmp_path / "x")
    with pytest.raises(InputError, match="appears twice"):
        prepare(dup, stop_time=0.1)


def test_an_fmu_with_a_member_twice_is_refused(stub_ssp, tmp_path):
    with zipfile.ZipFile(stub_ssp) as z:
        fmu = z.read("resources/Imu.fmu")
    (tmp_path / "Imu.fmu").write_bytes(fmu)
    md = zipfile.ZipFile(tmp_path / "Imu.fmu").read("modelDescription.xml")
    _duplicate(tmp_path / "Imu.fmu", tmp_path / "dup.fmu", "modelDescription.xml", md)

    def swap(src, dst):
        with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
            for info in zin.infolist():
                data = zin.read(info.filename)
                zout.writestr(info, (tmp_path / "dup.fmu").read_bytes()
                              if info.filename == "resources/Imu.fmu" else data)
        return dst

    bad = swap(Path(stub_ssp), tmp_path / "bad.ssp")
    with pytest.raises(SspError, match="appears twice"):
        prepare(bad, stop_time=0.1)


def test_a_bound_parameter_set_behind_a_symbolic_link_is_refused(stub_ssp, tmp_path, secret_file):
    """An unpacked SSP folder (the SSD read from disk) whose bound SSV is a link out of it."""
    work = ssp.extract_ssp(stub_ssp, dest=tmp_path / "x")
    (bound,) = [p for p in (work / "resources").glob("*.ssv") if "Imu" in p.name]
    outside = tmp_path / "outside.ssv"
    outside.write_bytes(bound.read_bytes())
    bound.unlink()
    bound.symlink_to(outside)
    with pytest.raises(SspError, match="leaves the folder"):
        ssp.read_system_structure(work / ssp.SSD_FILE)


def test_the_ssds_name_never_names_the_default_output_folder(stub_ssp, tmp_path, monkeypatch, fake_errors):
    """The SSD's name is the scenario's label; the default folder comes from the SSP's file name
    (the user's), so a name holding ../ writes nothing outside results/."""
    from sins_fmu import navigation  # noqa: PLC0415

    evil = rewrite_ssd(Path(stub_ssp), tmp_path / "mine.ssp",
                        lambda t: t.replace('version="1.0" name="stub"', 'version="1.0" name="../../escaped"'))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    summary = navigation.run(evil, stop_time=0.1, progress=False, plots=False, errors_module=fake_errors)
    assert summary["scenario"] == "../../escaped"
    assert (work / "results" / "mine" / "summary.json").is_file()
    assert not (tmp_path / "escaped").exists() and not (work / "escaped").exists()
