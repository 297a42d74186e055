"""A generic FMI 2.0 co-simulation master for SSP archives, on fmpy.

``setup.prepare`` checks an SSP and the run options, ``master.simulate`` steps any system of
co-simulation FMUs Gauss-Seidel in dependency order and records its outputs to ``result.csv`` and
``summary.json``; what a particular system adds (error columns, events, plots) comes in as
observers (``observer.Observer``). Modules: ``setup`` (preparation), ``fmi`` (instances, bare
calls), ``plan`` (the typed step plan), ``stepper`` (the plan compiled to straight-line code),
``master`` (the loop), ``observer``, ``events``, ``finite`` (non-finite values at output points),
``fmulog``, ``results``.

May import: fmpy, numpy, sins_compat.pythonfmu_messages and sins_fmu's exceptions, fileio,
progress, tempdirs and SSP modules (``sins_fmu.ssp``). Never sins_core, the CLI, or the studies; no component names.
"""
