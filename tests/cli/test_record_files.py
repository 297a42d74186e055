"""The files of ``sins-fmu record``: the record at --out and ``<stem>.ins.ssv`` beside it.

An existing ``.ins.ssv`` that holds other parameters is a user's file: refused without
``--force`` (exit 2, one line naming it and --force, nothing written), replaced with it. Both files
are built in a staging folder beside --out and renamed into place when complete, so a failed
record leaves the earlier files as they were and nothing else.
"""

import json

import pytest

from sins_core import records
from sins_fmu import cli
from sins_fmu.ssp import read_ssv

USER_SSV = b"<not the recorder's: a user's parameter set>\n"


def _record(real_ssp, out, *extra):
    return cli.main(["record", str(real_ssp / "ssp" / "loop.ssp"), "--out", str(out), "--stop-time", "0.5",
                     "--no-progress", *extra])


def _ins_parameters_of(record_path):
    return json.loads(records.read_record(record_path).meta["ins_parameters"])


@pytest.mark.parametrize("name", ["rec.npz", "rec.csv", "rec.mcap"])
def test_an_existing_ins_ssv_is_not_overwritten_without_force(real_ssp, tmp_path, capsys, name):
    side = tmp_path / "rec.ins.ssv"
    side.write_bytes(USER_SSV)
    capsys.readouterr()
    assert _record(real_ssp, tmp_path / name) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert str(side) in err and "--force" in err
    assert side.read_bytes() == USER_SSV                       # the user's file is kept
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.ins.ssv"]   # nothing else written


def test_force_replaces_it_with_the_records_parameters(real_ssp, tmp_path, capsys):
    side = tmp_path / "rec.ins.ssv"
    side.write_bytes(USER_SSV)
    assert _record(real_ssp, tmp_path / "rec.npz", "--force") == 0
    assert {k: p.value for k, p in read_ssv(side).items()} == _ins_parameters_of(tmp_path / "rec.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.ins.ssv", "rec.npz"]


def test_the_same_parameters_again_need_no_force(real_ssp, tmp_path, capsys):
    """Recording the same scenario again (another stop time, another format with the same stem)
    would write the same bytes: nothing is lost, so no --force is asked for."""
    assert _record(real_ssp, tmp_path / "rec.npz") == 0
    first = (tmp_path / "rec.ins.ssv").read_bytes()
    assert _record(real_ssp, tmp_path / "rec.csv") == 0
    assert (tmp_path / "rec.ins.ssv").read_bytes() == first
    # other parameters (another Ins start) are not the same file: refused
    capsys.readouterr()
    assert _record(real_ssp, tmp_path / "rec.npz", "--set", "Ins.psi0_rad=0.01") == 2
    assert "--force" in capsys.readouterr().err and (tmp_path / "rec.ins.ssv").read_bytes() == first
    assert _record(real_ssp, tmp_path / "rec.npz", "--set", "Ins.psi0_rad=0.01", "--force") == 0
    assert _ins_parameters_of(tmp_path / "rec.npz")["Ins.psi0_rad"] == 0.01
    assert read_ssv(tmp_path / "rec.ins.ssv")["Ins.psi0_rad"].value == 0.01


def test_a_record_that_fails_while_writing_leaves_the_earlier_files(real_ssp, tmp_path, capsys, monkeypatch):
    """The writer fails half-way (a full disk): the earlier record and parameters stay byte for
    byte, and neither the half-written file nor the staging folder is left."""
    assert _record(real_ssp, tmp_path / "rec.npz") == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert _record(real_ssp, tmp_path / "rec.npz", "--set", "Imu.seed=5") == 0    # same Ins parameters
    assert (tmp_path / "rec.npz").read_bytes() != before["rec.npz"]               # another record
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def full_disk(path, *args, **kwargs):
        with open(path, "wb") as f:
            f.write(b"PK\x03\x04 half of a record")
        raise OSError(28, "No space left on device", str(path))
    monkeypatch.setattr(records, "write_npz", full_disk)
    capsys.readouterr()
    assert _record(real_ssp, tmp_path / "rec.npz", "--set", "Imu.seed=6") == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and len(err.strip().splitlines()) == 1
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
