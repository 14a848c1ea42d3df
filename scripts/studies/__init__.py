"""Design studies of the ShellConveyor FMU: grid sweeps and Monte Carlo runs on Dask.

spec (what runs, checked against the model description), runner (one
process's batch of runs and their metrics), study (Dask, part files, the
table), plots, cli (scripts/sweep.py), bench (sweep.py --bench).
"""
