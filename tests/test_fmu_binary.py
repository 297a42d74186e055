"""The FMU binaries carry the fix of pythonfmu 0.7.0's exit-time use-after-free (sins_fmu.fmufix):
the one-byte patch itself, that every built FMU has it, and Python hosts of three FMUs that exit
cleanly without any preload (unpatched, about two in three such runs aborted)."""
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import pythonfmu
from sins_fmu import fmufix

PYTHONFMU_SO = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"
SRC = Path(__file__).resolve().parents[1] / "src"

pytestmark = pytest.mark.skipif(not PYTHONFMU_SO.is_file(), reason="no Linux x86-64 pythonfmu binary here")


def test_patch_turns_finalize_into_a_no_op():
    orig = PYTHONFMU_SO.read_bytes()
    assert not fmufix.is_patched(orig)
    patched, changed = fmufix.patch_finalize(orig)
    assert changed and fmufix.is_patched(patched) and len(patched) == len(orig)
    diff = [i for i, (a, b) in enumerate(zip(orig, patched)) if a != b]
    assert len(diff) == 1 and patched[diff[0]] == 0xC3
    off = fmufix._symbol_offset(orig, fmufix.SYMBOL)
    assert orig[off:off + 4] == bytes.fromhex("f30f1efa") and diff[0] == off + 4   # after endbr64
    again, changed = fmufix.patch_finalize(patched)
    assert again == patched and not changed


@pytest.mark.parametrize("data,what", [(b"MZ\x90\x00" * 64, "ELF64"), (b"\x7fELF\x01\x01" + b"\0" * 58, "ELF64")])
def test_patch_refuses_other_binaries(data, what):
    with pytest.raises(fmufix.PatchError, match=what):
        fmufix.patch_finalize(data)


def test_built_fmus_are_patched(real_fmus):
    for name, path in real_fmus.items():
        with zipfile.ZipFile(path) as z:
            assert fmufix.is_patched(z.read(f"binaries/linux64/{name}.so")), name


_HOST = """
import sys
from sins_fmu import master, fmulog
setup = master.prepare(sys.argv[1], output_interval_s=1.0)
inst = {}
with fmulog.collecting():
    plan = master._initialize(setup, inst)
    master._step_loop(plan, 0.0, 0.01, 0, 100, None, None)
for i in inst.values():
    i.free()
print("stepped", setup.workdir)
"""


def test_python_host_of_three_fmus_exits_cleanly(real_ssp):
    """Eight processes load the three FMUs (sins_core imported from the FMUs, numba kernels, the
    extracted folders kept), step 1 s and exit: none aborts. Unpatched this aborted in 13 of 20."""
    ssp = Path(real_ssp) / "ssp" / "pole_crossing.ssp"
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    env["PYTHONPATH"] = str(SRC)
    bad = []
    for _ in range(8):
        r = subprocess.run([sys.executable, "-c", _HOST, str(ssp)], env=env, capture_output=True, text=True,
                           timeout=300)
        if "stepped" in r.stdout:                 # the host kept its extraction folder: remove it now
            shutil.rmtree(r.stdout.split("stepped", 1)[1].strip(), ignore_errors=True)
        if r.returncode != 0 or "stepped" not in r.stdout or "corrupted" in r.stderr:
            bad.append((r.returncode, r.stderr[-300:]))
    assert not bad, bad
