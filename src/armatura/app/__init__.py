"""The jobs behind the command line: one module per job, each load, compute, write, report.

The application layer knows files, units and defaults; the library below it does not. Every
job is a plain function (``run_demo``, ``run_gait``, ``run_solve``, ...) that the CLI wraps,
so each can be called from Python with the same behaviour. Guessing the units of a file
happens here and only here (:mod:`.units`).
"""
