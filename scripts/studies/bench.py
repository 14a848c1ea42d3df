"""Benchmark of studies (sweep.py --bench): runs per second and where a run's time goes.

The paper's scenario (valve open from t = 0, 4 s), a grid over the friction
coefficient, dof 1 and 2. With --runner native (the default): for
communication steps 1e-3 and 1e-4 s, the runs per second per worker of
sweep's Dask path with 1 and 2 local workers (wall time from submitting to
the assembled table, the cluster already up), and the runner alone in one
process, with the time a run spends inside the FMU's doStep and getters
(the FMU's own time) against the whole run; each rate also as a share of
the FMU's own rate, and the CPU-seconds per 1000 runs the study spends
outside the runner processes (scheduler, client, workers), a figure that a
loaded machine hardly moves. With --runner python: the
earlier table at --step, every FMI call of a profiled serial run timed.
Rates are medians of five repeats (the machine may be shared). Prints Markdown.
"""

from __future__ import annotations

import os
import resource
import shutil
import statistics
import tempfile
import time

from .runner import load_fmu, run_batch
from .spec import build_study, scenario_dict
from .study import local_cluster, run_study, runner_data

N_RUNS = 96
# The machine may be shared: medians of a few repeats.
REPEATS = 5
# Native runs per measurement, a few seconds of one worker's work, as in a study.
NATIVE_RUNS = {1e-3: 4096, 1e-4: 512}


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
    per_run["serial_runs_per_s"] = len(study.runs) / _median_time(
        lambda: run_batch(fmu.data, list(enumerate(study.runs)), study.scenario))
    return per_run


def _median_time(work) -> float:
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _cpu_seconds() -> tuple[float, float]:
    """This process's CPU time and that of its children that ended (the runner processes)."""
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime, children.ru_utime + children.ru_stime


def _dask_rate(fmu, study, workers: int, runner: str = "python") -> dict:
    """Runs/s of the whole study, and its CPU-seconds per 1000 runs in the runner
    processes and outside them (scheduler, client and nannies in this process,
    the worker processes): unlike the rate, these hardly depend on other load."""
    from dask.distributed import Client
    cluster = local_cluster(workers)
    client = Client(cluster)
    out = tempfile.mkdtemp(prefix="study_bench_")
    try:
        client.run(load_fmu, fmu.data)  # every worker unpacks the FMU before the clock starts
        run_study(study, fmu, out, client=client, progress=False, runner=runner)  # warm-up
        before = _cpu_seconds(), client.run(_cpu_seconds)
        rate = len(study.runs) / _median_time(
            lambda: run_study(study, fmu, out, client=client, progress=False, runner=runner))
        after = _cpu_seconds(), client.run(_cpu_seconds)
        per_1000 = 1000 / (REPEATS * len(study.runs))
        main = after[0][0] - before[0][0]
        in_workers = sum(after[1][w][0] - before[1][w][0] for w in after[1])
        in_runners = sum(after[1][w][1] - before[1][w][1] for w in after[1])
        return {"rate": rate, "main_cpu": main * per_1000, "worker_cpu": in_workers * per_1000,
                "outside_cpu": (main + in_workers) * per_1000, "runner_cpu": in_runners * per_1000}
    finally:
        client.close()
        cluster.close()
        shutil.rmtree(out, ignore_errors=True)


def _native_alone(fmu, study, binary) -> dict:
    """The runner in one process: its rate, and per run the FMU's own time and the runner's."""
    from .native import run_batch_native
    runs = list(enumerate(study.runs))
    run_batch_native(fmu.data, binary, runs[:8], study.scenario)  # warm-up
    timings = []

    def work():
        timings.append(run_batch_native(fmu.data, binary, runs, study.scenario)["timing"])

    rate = len(runs) / _median_time(work)
    per_run = {k: statistics.median(t[k] / t["runs"] for t in timings) * 1e3
               for k in ("in_fmi", "runner", "cpu", "total")}
    return dict(per_run, runs_per_s=rate)


def native_main(fmu) -> int:
    binary = runner_data("native")
    columns = [(dof, step) for step in NATIVE_RUNS for dof in (1, 2)]
    results = {}
    for dof, step in columns:
        study = _study(fmu, dof, step, NATIVE_RUNS[step])
        alone = _native_alone(fmu, study, binary)
        alone["study"] = {w: _dask_rate(fmu, study, w, "native") for w in (1, 2)}
        alone["dask"] = {w: alone["study"][w]["rate"] / w for w in (1, 2)}
        results[(dof, step)] = alone
    print(f"Machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end; "
          f"paper scenario, 4 s, native runner; {NATIVE_RUNS[1e-3]} runs at step 1e-3 s, "
          f"{NATIVE_RUNS[1e-4]} at 1e-4 s (grid over f); medians of {REPEATS}")
    _print_table([f"dof {d}, step {s:g}" for d, s in columns], [results[c] for c in columns], [
        ("runs/s per worker, Dask, 1 worker", lambda r: f"{r['dask'][1]:.0f}"),
        ("runs/s per worker, Dask, 2 workers", lambda r: f"{r['dask'][2]:.0f}"),
        ("runs/s, the runner alone (one process, no Dask)", lambda r: f"{r['runs_per_s']:.0f}"),
        ("one run: FMU's own time (doStep + outputs read) [ms]", lambda r: f"{r['in_fmi']:.3f}"),
        ("one run in the runner (with reset, start values, metrics) [ms]",
         lambda r: f"{r['runner']:.3f}"),
        ("one run with the process and parsing (one batch) [ms]", lambda r: f"{r['total']:.3f}"),
        ("one run: the runner process's CPU time [ms]", lambda r: f"{r['cpu']:.3f}"),
        ("runs per CPU second of the runner", lambda r: f"{1e3 / r['cpu']:.0f}"),
        ("FMU's own share of a run in the runner", lambda r: f"{r['in_fmi'] / r['runner']:.0%}"),
        ("1 worker's rate against the runner alone",
         lambda r: f"{r['dask'][1] / r['runs_per_s']:.0%}"),
        ("1 worker against the FMU's own rate (1 / its time per run)",
         lambda r: f"{r['dask'][1] * r['in_fmi'] / 1e3:.0%}"),
        ("2 workers, per worker, against the FMU's own rate",
         lambda r: f"{r['dask'][2] * r['in_fmi'] / 1e3:.0%}"),
        ("CPU-s per 1000 runs outside the runner, 1 worker (this process: scheduler, "
         "client; + worker)", lambda r: _cpu_cell(r["study"][1])),
        ("CPU-s per 1000 runs outside the runner, 2 workers (this process; + workers)",
         lambda r: _cpu_cell(r["study"][2])),
        ("CPU-s per 1000 runs in the runner processes, 1 / 2 workers",
         lambda r: f"{r['study'][1]['runner_cpu']:.3f} / {r['study'][2]['runner_cpu']:.3f}"),
    ])
    print()
    print("CPU-seconds are summed over the repeats of each measurement; the part outside "
          "the runner is the study's own cost, which with one worker per core is taken "
          "from the runs.")
    return 0


def _cpu_cell(cpu: dict) -> str:
    return f"{cpu['outside_cpu']:.3f} ({cpu['main_cpu']:.3f} + {cpu['worker_cpu']:.3f})"


def _print_table(headers: list[str], cells: list, rows: list) -> None:
    """A Markdown table: a row per (label, value of a cell), a column per cell."""
    print()
    print("| quantity | " + " | ".join(headers) + " |")
    print("|---|" + "---|" * len(headers))
    for label, value in rows:
        print(f"| {label} | " + " | ".join(value(c) for c in cells) + " |")


def main(fmu, args) -> int:
    if args.runner == "native":
        return native_main(fmu)
    step = args.step
    print(f"Machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the start; "
          f"paper scenario, 4 s, communication step {step:g} s, {N_RUNS} runs (grid over f), "
          f"medians of {REPEATS}")
    splits, rates = {}, {}
    for dof in (1, 2):
        study = _study(fmu, dof, step, N_RUNS)
        splits[dof] = _split(fmu, study)
        for workers in (1, 2):
            rates[(dof, workers)] = _dask_rate(fmu, study, workers)["rate"]
    _print_table(["dof 1", "dof 2"], [1, 2], [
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
    ])
    return 0
