"""The studies' choices and defaults, in a module that imports nothing, so that the ``sins-fmu``
parser can name them without loading the machinery (NumPy, Dask, the master)."""

RUNNERS = ("fmu", "direct")
DEFAULT_OUTPUT_INTERVAL_S = 10.0
DEFAULT_CONNECT_TIMEOUT_S = 10.0

#: the error budget's sensors and the error terms of one triad it turns on, in table order
BUDGET_SENSORS = ("gyro", "accel")
BUDGET_TERMS = ("bias", "sf", "sf_asym", "nonlin", "mis", "N", "B", "K", "Q")
