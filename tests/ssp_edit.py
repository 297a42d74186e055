"""Edited copies of an SSP archive for the tests: the same members, its SystemStructure.ssd text
changed by a function."""

from __future__ import annotations

import zipfile
from pathlib import Path

SSD_FILE = "SystemStructure.ssd"


def rewrite_ssd(src: Path, dst: Path, edit) -> Path:
    """A copy of the SSP ``src`` at ``dst`` whose SystemStructure.ssd text is ``edit(text)``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == SSD_FILE:
                data = edit(data.decode()).encode()
            zout.writestr(info, data)
    return dst
