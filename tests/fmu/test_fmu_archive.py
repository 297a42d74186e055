"""What an FMU user finds inside the archive besides pythonfmu's files (sins_fmu.fmubuild.archive):
documentation/index.html with one row per variable (checked against fmpy's own reading of the
model description), the licences (ours BSD-2-Clause, pythonfmu's from its installed metadata),
the provenance, and the bootstrap with the interpreter it records."""
from __future__ import annotations

import html
import importlib.metadata as metadata
import json
import re
import sys
import zipfile

import pytest
from fmpy import read_model_description

from repo_paths import ROOT
from sins_compat import pythonfmu_binary
from sins_fmu.fmubuild import native
from sins_fmu.fmubuild.build import SLAVES, build_fmu


@pytest.fixture(scope="module", params=["Trajectory", "Imu", "Ins", "ImuPlayback"])
def fmu(request, real_fmus):
    return request.param, real_fmus[request.param]


def test_documentation_lists_every_variable(fmu):
    name, path = fmu
    page = zipfile.ZipFile(path).read("documentation/index.html").decode()
    rows = re.findall(r"<tr>(.*?)</tr>", page)
    cells = {}
    for row in rows[1:]:
        tds = [html.unescape(c) for c in re.findall(r"<td>(.*?)</td>", row)]
        if tds:
            cells[tds[0]] = tds
    md = read_model_description(str(path))
    assert len(cells) == len(md.modelVariables)
    for v in md.modelVariables:
        got = cells[v.name]
        assert got[1] == v.causality and got[3] == v.type, (v.name, got)
        assert got[4] == (v.declaredType.unit if v.unit is None and v.declaredType else v.unit or ""), (v.name, got)
        assert got[8] == (v.description or ""), v.name
        for i, attr in ((6, "min"), (7, "max")):
            want = getattr(v, attr)
            assert (got[i] == "") == (want is None), (v.name, attr, got[i], want)
            if want is not None:
                assert float(got[i]) == float(want), (v.name, attr)
    assert 'href="conventions.md"' in page and "documentation/conventions.md" in zipfile.ZipFile(path).namelist()


def test_licenses_ours_and_pythonfmus(fmu):
    _, path = fmu
    z = zipfile.ZipFile(path)
    ours = z.read("licenses/LICENSE.txt").decode()
    assert ours.startswith("BSD 2-Clause License") and "Redistributions in binary form" in ours
    assert ours == (ROOT / "LICENSE").read_text()       # the repository's one licence text
    dist = metadata.distribution("pythonfmu")
    lic = next(f for f in dist.files if f.name.upper().startswith("LICENSE"))
    assert z.read("licenses/pythonfmu-LICENSE.txt").decode() == lic.read_text()
    assert "MIT" in lic.read_text() or "Permission is hereby granted" in lic.read_text()


def test_provenance_and_recorded_interpreter(fmu):
    name, path = fmu
    z = zipfile.ZipFile(path)
    prov = json.loads(z.read("documentation/provenance.json"))
    for dist in ("pythonfmu", "numpy", "numba", "fmpy"):
        assert prov["packages"][dist] == metadata.version(dist)
    assert prov["python"]["executable"] == sys.executable
    names = z.namelist()
    if native.RECORD in names:
        record = dict(line.split("=", 1) for line in z.read(native.RECORD).decode().splitlines()
                      if "=" in line and not line.startswith("#"))
        assert record["executable"] == sys.executable and record["libpython"] == str(native.libpython())
        assert record["version"] == "{}.{}".format(*sys.version_info[:2])
        assert "bootstrap" in prov["linux64_binary"] and "binaries/linux64/libpythonfmu-export.so" in names
    else:
        assert "exit-time patch" in prov["linux64_binary"]


def test_without_a_c_compiler_the_fmu_keeps_pythonfmus_binary(tmp_path, monkeypatch, caplog):
    """The documented fallback: no compiler -> pythonfmu's (patched) library is the FMU's binary,
    the build says why, the provenance records it."""
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with caplog.at_level("WARNING"):
        path = build_fmu(SLAVES["Trajectory"], "Trajectory", dest=tmp_path, force=True)
    z = zipfile.ZipFile(path)
    assert native.RECORD not in z.namelist() and "binaries/linux64/libpythonfmu-export.so" not in z.namelist()
    assert pythonfmu_binary.is_patched(z.read("binaries/linux64/Trajectory.so"))
    prov = json.loads(z.read("documentation/provenance.json"))
    assert "no C compiler" in prov["linux64_binary"] and "no-such-cc" in prov["linux64_binary"]
    assert any("no bootstrap (no C compiler" in r.getMessage() for r in caplog.records)
