"""Benchmark of studies (sweep.py --bench): runs per second and where a run's time goes.

The paper's scenario (valve open from t = 0, 4 s, communication step
1e-3 s unless --step is given), a grid over the friction coefficient. For dof
1 and 2: serial in-process runs with every FMI call timed (the split of a
run's time), then the same study through sweep's Dask path with 1 and 2
local workers (wall time from submitting to the assembled table, the
cluster already up and the FMU loaded on every worker); rates are the best
of three repeats. Prints Markdown.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import time

from .runner import load_fmu, run_batch
from .spec import build_study, scenario_dict
from .study import local_cluster, run_study

N_RUNS = 96
# The machine may be shared: the best of a few repeats is the least disturbed one.
REPEATS = 3


def _study(fmu, dof: int, step: float, n: int):
    return build_study(fmu.model_description, scenario_dict("paper", step=step),
                       grid=[f"f=0.05:0.75:{n}"], dof=[dof])


def _split(fmu, study) -> dict:
    run_batch(fmu.data, list(enumerate(study.runs[:4])), study.scenario, profile=True)  # warm-up
    result = run_batch(fmu.data, list(enumerate(study.runs)), study.scenario, profile=True)
    t = result["timing"]
    n = t["runs"]
    per_run = {k: t[k] / n * 1e3 for k in ("lifecycle", "do_step", "get", "total")}
    per_run["fmu"] = per_run["lifecycle"] + per_run["do_step"] + per_run["get"]
    per_run["rest"] = per_run["total"] - per_run["fmu"]
    best = math.inf
    for _ in range(REPEATS):
        start = time.perf_counter()
        run_batch(fmu.data, list(enumerate(study.runs)), study.scenario)
        best = min(best, time.perf_counter() - start)
    per_run["serial_runs_per_s"] = len(study.runs) / best
    return per_run


def _dask_rate(fmu, study, workers: int) -> float:
    from dask.distributed import Client
    cluster = local_cluster(workers)
    client = Client(cluster)
    out = tempfile.mkdtemp(prefix="study_bench_")
    try:
        client.run(load_fmu, fmu.data)  # every worker unpacks the FMU before the clock starts
        run_study(study, fmu, out, client=client, progress=False)  # warm-up
        best = math.inf
        for _ in range(REPEATS):
            start = time.perf_counter()
            run_study(study, fmu, out, client=client, progress=False)
            best = min(best, time.perf_counter() - start)
        return len(study.runs) / best
    finally:
        client.close()
        cluster.close()
        shutil.rmtree(out, ignore_errors=True)


def main(fmu, args) -> int:
    step = args.step
    print(f"Machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the start; "
          f"paper scenario, 4 s, communication step {step:g} s, {N_RUNS} runs (grid over f), "
          f"best of {REPEATS}")
    print()
    print("| quantity | dof 1 | dof 2 |")
    print("|---|---|---|")
    splits, rates = {}, {}
    for dof in (1, 2):
        study = _study(fmu, dof, step, N_RUNS)
        splits[dof] = _split(fmu, study)
        for workers in (1, 2):
            rates[(dof, workers)] = _dask_rate(fmu, study, workers)
    rows = [
        ("runs/s, Dask, 1 worker", lambda d: f"{rates[(d, 1)]:.1f}"),
        ("runs/s, Dask, 2 workers", lambda d: f"{rates[(d, 2)]:.1f}"),
        ("runs/s, serial in-process (no Dask)", lambda d: f"{splits[d]['serial_runs_per_s']:.1f}"),
        ("one run, profiled [ms]", lambda d: f"{splits[d]['total']:.2f}"),
        ("  in fmi2DoStep [ms]", lambda d: f"{splits[d]['do_step']:.2f}"),
        ("  in fmi2GetReal/GetInteger [ms]", lambda d: f"{splits[d]['get']:.2f}"),
        ("  in instantiate/reset, setup, set values, initialize [ms]",
         lambda d: f"{splits[d]['lifecycle']:.3f}"),
        ("  rest: Python loop, metrics [ms]", lambda d: f"{splits[d]['rest']:.2f}"),
        ("FMU's share (time inside FMI calls)",
         lambda d: f"{splits[d]['fmu'] / splits[d]['total']:.0%}"),
    ]
    for label, cell in rows:
        print(f"| {label} | {cell(1)} | {cell(2)} |")
    return 0
