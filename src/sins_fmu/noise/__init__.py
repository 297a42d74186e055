"""Sensor-noise science: the Allan analysis of recorded IMU signals and what is built on it.

=================  ===========================================================================
``records``        a recorded IMU file, read by ``sins_core.records`` (every format playback
                   reads), as an ``ImuRecord``: uniform SI rates in body axes
``adev``           overlapping Allan deviation of a channel, with clusters and error bars
``wls``            the Allan-variance model of ``sins_core.noise`` as a linear function of the
                   squared coefficients; its weighted least-squares fit and uncertainties
``shape``          the model-free shape test: taus no sum of noise terms can produce
``tilt``           the tilt-coherence test: motion seen alike by gyros and accelerometers
``result``         ``FitResult``: the fitted coefficients and the per-tau classification
``fit``            ``fit_allan``: the fit of one channel's Allan curve (noise-ceiling mode)
``stated_range``   the stated-range mode of ``fit_allan`` and its minimax estimator
``analysis``       ``analyse_record``: all of it for every channel of a record
``static``         where a record is static (its truth or its signals), for the advice of a
                   fit that motion defeats
``record_fit``     ``fit_record``: read, window, analyse and write ``allan.json``, the curve
                   table and the figures (``sins-fmu allan fit``, ``sins_fmu.allan_fit``)
``synthesis``      noise synthesized from coefficients (``allan synth``); the Allan deviation of
                   noise synthesized from the fits, to compare with the record
``imu_ssv``        the Imu FMU's noise parameters (SSV) of fitted coefficients, and back
``floor``          the bias-instability floor of the model's closed-form Allan variance, the B
                   and t_c that put it at a datasheet's ADEV minimum
``imu_spec``       datasheet figures and Kalibr ``imu.yaml`` <-> the Imu's parameters (SSV)
``yaml_guard``     a stranger's YAML mapping read within bounds (size, depth, no aliases, numbers)
``presets``        the datasheet figures and sources of ``ssp/imu/*.ssv``
``plots``          the figures (``python tools/allan_figures.py`` redraws those of
                   docs/results.md)
=================  ===========================================================================

What it may import: NumPy, ``sins_core`` (the noise model and its synthesis),
``sins_fmu.exceptions``, ``sins_fmu.fileio`` and ``sins_fmu.ssp`` (writing and reading the SSV), PyYAML;
allantools, SciPy and matplotlib only inside the functions that need them (``sins-fmu`` imports
this package at start-up).  Nothing from the CLI, the master or the studies: the command
``sins-fmu allan`` (``sins_fmu.cli.allan``) and ``sins_fmu.allan_fit`` are built on this package,
not the other way round.  Nothing here writes into the repository by itself.
"""
