"""Where the kit finds its sources and writes its products, in a checkout and when installed.

- FMU sources: the packages bundled into the FMUs (``sins_core``, ``fmu_adapter``, ...) and the
  slave folders (``trajectory_fmu``, ``imu_fmu``, ``ins_fmu``) sit side by side: ``src/`` of a
  checkout, ``site-packages`` of an install. They are found through ``sins_core``'s location,
  without importing anything.
- Shipped SSP sources (``*.ssd``, ``*.ssv``, the presets ``imu/*.ssv``): ``ssp/`` of a checkout;
  installed, the same files as the package data ``sins_fmu/ssp_files`` (``pyproject.toml`` maps
  ``ssp/`` there); the real records ``data/psins/`` likewise as ``sins_fmu/psins_data``.
- Products (``fmus/``, ``ssp/``): by default the checkout's root, so ``sins-fmu build`` keeps
  writing the repository's ``fmus/`` and ``ssp/``; an installed kit writes into the current
  working directory (or ``--out DIR``).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent  # .../sins_fmu
SSP_FILES = "ssp_files"  # the package-data folder of the shipped SSD/SSV sources, installed
RECORD_FILES = "psins_data"  # the package-data folder of the real records data/psins/, installed


def checkout_root() -> Path | None:
    """The repository root when this package runs from a source checkout (``src/sins_fmu``
    beside ``pyproject.toml``), else None."""
    root = _PACKAGE_DIR.parents[1]
    if _PACKAGE_DIR.parent.name == "src" and (root / "pyproject.toml").is_file():
        return root
    return None


def source_dir() -> Path:
    """The folder that holds the FMU source packages (``src/`` or ``site-packages``)."""
    spec = importlib.util.find_spec("sins_core")
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError("sins_core is not installed: the FMUs cannot be built")
    return Path(spec.origin).resolve().parents[1]


def shipped_ssp_dir() -> Path:
    """The shipped SSD/SSV sources: the checkout's ``ssp/`` or the installed package data."""
    root = checkout_root()
    return root / "ssp" if root is not None else _PACKAGE_DIR / SSP_FILES


def shipped_records_dir() -> Path:
    """The real records the docs replay (PSINS, with licence): the checkout's ``data/psins`` or the
    installed package data."""
    root = checkout_root()
    return root / "data" / "psins" if root is not None else _PACKAGE_DIR / RECORD_FILES


def default_root() -> Path:
    """Where ``fmus/`` and ``ssp/`` go by default: the checkout's root, else the working
    directory."""
    root = checkout_root()
    return root if root is not None else Path.cwd()
