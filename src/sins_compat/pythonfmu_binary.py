"""Build time: remove pythonfmu 0.7.0's exit-time use-after-free from the FMU binaries we ship.

pythonfmu's ``libpythonfmu-export.so`` (copied into every FMU as ``binaries/linux64/<id>.so``)
keeps a static ``std::shared_ptr<PyState>`` and an ELF destructor that calls the exported
``finalizePythonInterpreter()``, which resets that pointer (PySlaveInstance.cpp of pythonfmu
0.7.0: ``pyState = nullptr``, called from an ``__attribute__((destructor))`` function). At process exit the C++ static
destructor of the pointer runs first and frees its control block; the ELF destructor then writes
into the freed block. That corrupts malloc's free lists, and whoever frees next aborts
("corrupted double-linked list") -- in any host, Python or not, the more FMUs the likelier
(host/README.md has the valgrind trace). The static destructor alone releases the interpreter
state correctly, so the fix is to make ``finalizePythonInterpreter`` return at once: one ``ret``
written at its entry (after the ``endbr64`` landing pad, which indirect-branch tracking needs).
The same no-op is what ``host/fmufix.c`` supplies by preloading; patched binaries need no
preload. Only the x86-64 ELF binary is patched; other platforms' binaries are left as built.

The binary is the one of the *installed* pythonfmu (its builder copies
``pythonfmu/resources/binaries``), so :func:`fix_exit_use_after_free` refuses any other pythonfmu
than 0.7.0 (the destructor order and the symbol are that version's).

With the C bootstrap (:mod:`sins_fmu.fmubuild.native`) the patched library is kept in the FMU as
:data:`WRAPPED_LIBRARY` and the bootstrap forwards to it: its destructors still run at exit, so the
patch stays. What the bootstrap relies on of this library (0.7.0, read from the binary): it leaves
the Python C-API symbols undefined (libpython must be in the global scope before it is loaded),
it starts the interpreter only if none runs and finalizes only one it started, it does not call
its own exported fmi2 functions, and its logger calls the host's with ``category = NULL`` and
its text as the format with no arguments (``PyLogger::log``), which the bootstrap's logger
replaces and escapes. The bootstrap also guards against what crashed hosts in this library (each
read from its source and reproduced): its fmi2Instantiate only turns "%20" into a space and cuts
"file://" from the resource location (so the bootstrap decodes the URI and hands it a plain
``file://<path>``, refusing a path that itself contains "%20") and builds std::strings and Python
strings from the name and location without checks (NULL and non-UTF-8 refused); its findClass
returns NULL without a Python error when the slave script is missing and the constructor then
calls PyObject_Call(NULL) (the folder is checked first); it frees components and FMU states
without any check (registries of live ones); its fmi2SerializeFMUstate copies as many bytes as the
host's size says, past its own (the size is checked); and its fmi2DeSerializeFMUstate keeps what
the Python hook returns (a refusal is a str: :func:`sins_compat.pythonfmu_wrapper.refused_state`).
"""
from __future__ import annotations

import struct

from . import versions

#: named in the refusal of another pythonfmu version
WORKAROUND = ("the exit-time use-after-free of pythonfmu's Linux binary (the `ret` patch of "
              "finalizePythonInterpreter, whose ELF destructor writes into a shared_ptr block "
              "the static destructor already freed)")

SYMBOL = b"finalizePythonInterpreter"
#: pythonfmu's library inside an FMU with the bootstrap (binaries/linux64/), under its own name
WRAPPED_LIBRARY = "libpythonfmu-export.so"
_ENDBR64 = bytes.fromhex("f30f1efa")
_RET = 0xC3
_SHT_DYNSYM, _PT_LOAD, _EM_X86_64 = 11, 1, 62


class PatchError(ValueError):
    """The binary is not the x86-64 ELF with the symbol this patch expects."""


def symbol_offset(data: bytes, name: bytes) -> int:
    """File offset of the dynamic symbol ``name`` in a little-endian ELF64 image."""
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise PatchError("not a little-endian ELF64 file")
    (e_machine,) = struct.unpack_from("<H", data, 18)
    if e_machine != _EM_X86_64:
        raise PatchError(f"machine {e_machine} is not x86-64")
    e_phoff, e_shoff = struct.unpack_from("<QQ", data, 32)
    e_phentsize, e_phnum, e_shentsize, e_shnum = struct.unpack_from("<HHHH", data, 54)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, e_shoff + i * e_shentsize) for i in range(e_shnum)]
    value = None
    for sh_name, sh_type, _, _, sh_offset, sh_size, sh_link, _, _, sh_entsize in sections:
        if sh_type != _SHT_DYNSYM:
            continue
        str_off = sections[sh_link][4]
        for k in range(sh_size // sh_entsize):
            st_name, _, _, st_shndx, st_value, _ = struct.unpack_from("<IBBHQQ", data, sh_offset + k * sh_entsize)
            end = data.index(b"\0", str_off + st_name)
            if data[str_off + st_name:end] == name and st_shndx != 0:
                value = st_value
                break
    if value is None:
        raise PatchError(f"no defined dynamic symbol {name.decode()}")
    for i in range(e_phnum):
        p_type, _, p_offset, p_vaddr, _, p_filesz, _, _ = struct.unpack_from(
            "<IIQQQQQQ", data, e_phoff + i * e_phentsize)
        if p_type == _PT_LOAD and p_vaddr <= value < p_vaddr + p_filesz:
            return value - p_vaddr + p_offset
    raise PatchError(f"{name.decode()} at 0x{value:x} is in no loadable segment")


def fix_exit_use_after_free(data: bytes) -> bytes:
    """``data`` (pythonfmu's ``libpythonfmu-export.so`` as copied into an FMU) with
    ``finalizePythonInterpreter`` turned into a no-op (unchanged if it already is one).
    :class:`~sins_compat.versions.UnsupportedVersion` unless pythonfmu 0.7.0 is installed,
    :class:`PatchError` if the binary is not the x86-64 ELF with that symbol."""
    versions.require("pythonfmu", WORKAROUND)
    at = _entry(data)
    if data[at] == _RET:
        return data
    out = bytearray(data)
    out[at] = _RET
    return bytes(out)


def _entry(data: bytes) -> int:
    """File offset of the first instruction of finalizePythonInterpreter after its landing pad."""
    off = symbol_offset(data, SYMBOL)
    return off + len(_ENDBR64) if data[off:off + len(_ENDBR64)] == _ENDBR64 else off


def is_patched(data: bytes) -> bool:
    """True if ``finalizePythonInterpreter`` in ``data`` returns at once."""
    return data[_entry(data)] == _RET
