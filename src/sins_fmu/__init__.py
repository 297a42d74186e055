"""sins-fmu: a switching strapdown INS as FMI 2.0 co-simulation components (README.md)."""

__version__ = "0.1.0"
