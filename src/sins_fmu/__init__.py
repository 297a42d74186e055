"""sins-fmu: a switching strapdown INS as FMI 2.0 co-simulation components (README.md).

The public API (docs/api.md): :func:`run`, :func:`record`, :func:`montecarlo`, :func:`budget`,
:func:`allan_fit`, :func:`build`, :func:`read_record`, :func:`write_ssv`, :func:`prepare_run` and
the run description :class:`Run`. Everything else in the package is internal. Importing it is light:
each function imports what it needs when called.
"""

from .api import allan_fit, budget, build, montecarlo, prepare_run, read_record, record, run, write_ssv

__version__ = "0.1.0"
__all__ = ["run", "record", "montecarlo", "budget", "allan_fit", "build", "read_record", "write_ssv",
           "prepare_run", "Run", "__version__"]


def __getattr__(name):
    if name == "Run":  # the class, imported when asked for (it brings the master's modules)
        from .runs import Run  # noqa: PLC0415 - keeps `import sins_fmu` light

        return Run
    raise AttributeError(f"module 'sins_fmu' has no attribute {name!r}")
