"""Design studies on Dask (scripts/studies): the distributed table equals serial runs bit
for bit, survives a killed worker, resumes, draws reproducible samples, refuses bad
studies before any run, and records a failing run with the FMU's message."""

import json
import math
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import conveyor_cases as cc
from studies import cli
from studies.metrics import METRICS
from studies.spec import StudyError, build_study, scenario_dict
from studies.study import (MAX_BATCH, MIN_BATCH, PART_GLOB, QUIET, FMUFile, default_batch_sizes,
                           local_cluster, run_study, serial_rows)

PAPER = scenario_dict("paper")
# Empty and full conveyor: the mass and the guides' normal force move together.
LOAD_AXIS = "m_conveyor+F_N=147.75/1471.5,591/5886"


@pytest.fixture(scope="module")
def fmu(fmu_path):
    return FMUFile(fmu_path)


@pytest.fixture(scope="module")
def client():
    """A 2-worker LocalCluster on loopback, closed after the module."""
    from dask.distributed import Client
    cluster = local_cluster(2)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def study_of(fmu, grid=None, sample=None, runs=None, seed=None, scenario=PAPER, dof=(1,)):
    return build_study(fmu.model_description, scenario, grid=grid, sample=sample, runs=runs,
                       seed=seed, dof=list(dof))


def bits(value):
    """A float's bit pattern (NaN compares equal to itself)."""
    return struct.pack("<d", value) if isinstance(value, float) else value


def assert_rows_equal_serial(table, study, fmu):
    serial = {row["run"]: row for row in serial_rows(study, fmu, fresh_instance=True)}
    data = table.to_pylist()
    assert [row["run"] for row in data] == list(range(len(study.runs))), "missing or extra rows"
    for row in data:
        ref = serial[row["run"]]
        for name in study.columns:
            assert row[name] == study.runs[row["run"]][name], f"run {row['run']}: input {name}"
        for name in list(METRICS) + ["ok", "error"]:
            assert bits(row[name]) == bits(ref[name]), (
                f"run {row['run']} {name}: distributed {row[name]!r} != serial {ref[name]!r}")
        assert row["fmu_guid"] == fmu.guid and row["fmu_version"] == fmu.version


def test_grid_on_two_workers_equals_serial_runs_bit_for_bit(client, fmu, tmp_path):
    study = study_of(fmu, grid=["f=0.05,0.4,0.7", LOAD_AXIS])
    assert len(study.runs) == 6
    # Three runs per task: the instance is reset between runs; the serial
    # reference instantiates afresh for every run.
    table = run_study(study, fmu, tmp_path, client=client, batch_size=3, progress=False)
    assert_rows_equal_serial(table, study, fmu)
    on_disk = pq.read_table(tmp_path / "sweep.parquet")
    assert on_disk.equals(table)
    # The inputs reach the FMU: more friction, a later pass end.
    ends = {(r["f"], r["m_conveyor"]): r["pass_end_s"] for r in table.to_pylist()}
    for m in (147.75, 591.0):
        assert ends[(0.05, m)] < ends[(0.4, m)] < ends[(0.7, m)]


@pytest.mark.parametrize("n_runs, workers", [(4096, 2), (100_000, 2), (512, 2), (216, 3),
                                              (6, 2), (1, 2), (4096, 1), (7, 1)])
def test_default_tasks_cover_every_run_once_and_shrink_towards_the_end(n_runs, workers):
    for runner in ("native", "python"):
        sizes = default_batch_sizes(n_runs, workers, runner)
        assert sum(sizes) == n_runs and all(s >= 1 for s in sizes)
        assert max(sizes) <= MAX_BATCH[runner]
        if workers == 1:
            assert len(set(sizes[:-1])) <= 1 and sizes[-1] <= sizes[0]
            assert len(sizes) >= min(4, n_runs) or sizes[0] == MAX_BATCH[runner]
            continue
        # Never larger than an earlier one (but the remainder); every worker gets work.
        assert all(a >= b for a, b in zip(sizes, sizes[1:-1])), sizes
        assert len(sizes) >= min(n_runs, workers)
        # The last task of each worker is short: at most the smallest size, so the
        # workers end within a short task of each other.
        assert all(s <= max(MIN_BATCH[runner], math.ceil(n_runs / (4 * workers)))
                   for s in sizes[-workers:]), sizes
        # Enough tasks for Dask to queue them until a worker is free.
        if n_runs >= 4 * workers:
            assert len(sizes) > 2 * workers, sizes
        # Handed out in order to whichever worker is free first, with a task's
        # time its size, the workers end within the last task of each other.
        ends = [0] * workers
        for size in sizes:
            ends[ends.index(min(ends))] += size
        assert max(ends) - min(ends) <= max(sizes[-workers:]), (sizes, ends)


def test_default_tasks_on_two_workers_equal_serial_runs(client, fmu, tmp_path):
    study = study_of(fmu, grid=["f=0.05:0.75:20", LOAD_AXIS], scenario=scenario_dict("paper", stop_time=1.0))
    assert len(default_batch_sizes(len(study.runs), 2)) > 2
    table = run_study(study, fmu, tmp_path, client=client, progress=False)
    assert_rows_equal_serial(table, study, fmu)
    assert len(list((tmp_path / "parts").glob(PART_GLOB))) == len(
        default_batch_sizes(len(study.runs), 2))


def test_no_worker_holds_a_task_ahead_of_another(client, fmu, tmp_path):
    # 40 runs of about 7 ms on two workers: tasks of 20, 10, 5, 3 and 2 runs.
    # Each goes to a worker only when it is free, also the first ones.
    study = study_of(fmu, grid=["f=0.05:0.75:20", LOAD_AXIS], scenario=scenario_dict("paper", step=1e-4))
    assert len(default_batch_sizes(len(study.runs), 2)) > 4
    held = []

    def probe(client, n_done):
        held.append(client.run_on_scheduler(
            lambda dask_scheduler: [len(w.processing) for w in dask_scheduler.workers.values()]))

    run_study(study, fmu, tmp_path, client=client, progress=False, on_part=probe)
    assert held and all(max(counts) <= 1 for counts in held), held


def test_the_local_cluster_runs_quiet(client):
    # Dask's profiler and monitors off or slowed, in the scheduler and every worker.
    import dask
    for name, value in QUIET.items():
        if name.startswith("distributed.worker."):
            assert set(client.run(dask.config.get, name).values()) == {value}, name
    assert "stealing" not in client.run_on_scheduler(lambda dask_scheduler: list(dask_scheduler.extensions))
    # No task held ahead on a busy worker.
    assert client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.WORKER_SATURATION) == 1.0


def test_a_killed_worker_loses_no_rows(fmu, tmp_path):
    from dask.distributed import Client
    cluster = local_cluster(2)
    c = Client(cluster)
    killed = []

    def kill_a_busy_worker(client, parts_written):
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys]
        if busy:
            pid = client.run(os.getpid, workers=busy[:1])[busy[0]]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    try:
        study = study_of(fmu, grid=["f=0.05:0.75:8", LOAD_AXIS], dof=(2,))
        table = run_study(study, fmu, tmp_path, client=c, batch_size=2, progress=False,
                          on_part=kill_a_busy_worker)
    finally:
        c.close()
        cluster.close()
    assert killed, "no worker was busy to be killed"
    assert_rows_equal_serial(table, study, fmu)


def test_resume_runs_only_the_missing_rows(client, fmu, tmp_path):
    study = study_of(fmu, grid=["f=0.1,0.5", LOAD_AXIS])
    first = run_study(study, fmu, tmp_path, client=client, batch_size=1, progress=False)
    parts = sorted((tmp_path / "parts").glob(PART_GLOB))
    assert len(parts) == 4
    kept = {p: p.stat().st_mtime_ns for p in parts[1:]}
    parts[0].unlink()
    (tmp_path / "sweep.parquet").unlink()
    again = run_study(study, fmu, tmp_path, client=client, batch_size=1, resume=True, progress=False)
    assert again.equals(first)
    assert all(p.stat().st_mtime_ns == t for p, t in kept.items()), "kept parts were rewritten"
    assert len(list((tmp_path / "parts").glob(PART_GLOB))) == 4
    # Another study's parts are not taken for this one's.
    other = study_of(fmu, grid=["f=0.1,0.6", LOAD_AXIS])
    with pytest.raises(StudyError, match="different study"):
        run_study(other, fmu, tmp_path, client=client, resume=True, progress=False)


def test_monte_carlo_same_seed_same_table_other_seed_other_table(client, fmu, tmp_path):
    def table(seed, where):
        study = study_of(fmu, sample=["f=uniform:0.05:0.75", "m_conveyor=uniform:147.75:591"],
                         runs=6, seed=seed)
        return run_study(study, fmu, tmp_path / where, client=client, batch_size=2, progress=False)

    a, b, c = table(1, "a"), table(1, "b"), table(2, "c")
    assert a.equals(b)
    assert a.column("f").to_pylist() != c.column("f").to_pylist()
    assert a.column("pass_end_s").to_pylist() != c.column("pass_end_s").to_pylist()
    f = np.array(a.column("f").to_pylist())
    assert np.all((f >= 0.05) & (f <= 0.75)) and len(set(f)) == 6


@pytest.mark.parametrize("argv, words", [
    (["--grid", "friction=0.1,0.2"], ["'friction' is not a parameter or input"]),
    (["--grid", "f=0.1,0.2", "m_conveyor=-1,147.75"], ["m_conveyor = -1", "below its minimum 0"]),
    (["--grid", "f=0.1", "--dof", "3"], ["dof", "3"]),
    (["--grid", "f="], ["empty"]),
    (["--grid", "f=0.1:0.5:0"], ["empty"]),
    (["--sample", "f=uniform:0.05:0.75", "--runs", "0", "--seed", "1"], ["--runs"]),
    (["--sample", "x_conv=uniform:0:1", "--runs", "3", "--seed", "1"], ["'x_conv' is not a parameter"]),
])
def test_bad_study_is_refused_before_any_run(fmu_path, tmp_path, capsys, argv, words):
    out = tmp_path / "out"
    code = cli.main(["--fmu", str(fmu_path), "--out", str(out), "--no-progress"] + argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("error: ")
    for word in words:
        assert word in err, err
    assert not out.exists(), "the study started although it was refused"


def test_one_failing_run_is_recorded_with_the_fmus_message(client, fmu, tmp_path):
    # Each value alone is accepted; only pG_mean = 1 MPa with a 2 MPa ripple is refused.
    study = study_of(fmu, grid=["pG_mean=1e6,4.6e6", "pG_amp=5e3,2e6"])
    table = run_study(study, fmu, tmp_path, client=client, batch_size=4, progress=False)
    rows = table.to_pylist()
    failed = [r for r in rows if not r["ok"]]
    assert len(failed) == 1, [r["error"] for r in rows]
    bad = failed[0]
    assert (bad["pG_mean"], bad["pG_amp"]) == (1e6, 2e6)
    assert "pG_mean = 1000000 must exceed pG_amp = 2000000" in bad["error"]
    assert all(math.isnan(bad[m]) for m in METRICS)
    good = [r for r in rows if r["ok"]]
    assert all(r["error"] == "" and math.isfinite(r["p1_max_Pa"]) for r in good)
    # The runs after the failed one in the same task reuse the instance.
    assert_rows_equal_serial(table, study, fmu)


def test_metrics_agree_with_fmpy_simulate_fmu(fmu, paper_runs):
    """The study's own stepping loop against fmpy's simulate_fmu and conveyor_cases."""
    points = ",".join(f"{c['m_conveyor']!r}/{c['F_N']!r}/{c['f']!r}" for c in cc.LOAD_CASES.values())
    grid = [f"m_conveyor+F_N+f={points}"]
    study = study_of(fmu, grid=grid, dof=(1, 2))
    rows = serial_rows(study, fmu, fresh_instance=False)
    for row, values in zip(rows, study.runs):
        case = next(n for n, c in cc.LOAD_CASES.items() if c["m_conveyor"] == values["m_conveyor"]
                    and c["f"] == values["f"])
        result, params = paper_runs[(values["dof"], case)]
        s = cc.summarize(result, params)
        assert row["pass_end_s"] == pytest.approx(s["t_pass_end_s"], abs=1e-6)
        assert row["p1_max_Pa"] == pytest.approx(s["p1_max_Pa"], rel=1e-9)
        assert row["v_max_m_s"] == pytest.approx(s["v_max_m_s"], rel=1e-9)
        t = result["time"]
        assert row["M_M_absmax_Nm"] == pytest.approx(np.max(np.abs(result["M_M"])), rel=1e-3)
        # Cavitation margin: the lowest line pressure after both lines' start peaks
        # (found here by conveyor_cases; the sample minimum, the sweep refines it between
        # samples); with the valve open, above the tank pressure.
        start = t < 0.3
        t_peaks = max(cc.peak(t, result[p], mask=start)[0] for p in ("p1", "p2"))
        after = t >= t_peaks
        assert row["p_min_Pa"] == pytest.approx(
            min(result["p1"][after].min(), result["p2"][after].min()), rel=2e-5)
        assert params["p0"] < row["p_min_Pa"] < row["p1_max_Pa"]
        # Energy per pass: the motor's mechanical work over the pass is less than the
        # hydraulic energy delivered to it, and within the motor's losses of it.
        to_end = t <= row["pass_end_s"]
        work = np.trapezoid(result["P_M"][to_end], t[to_end])
        assert 0.5 * row["E_hyd_J"] < work < row["E_hyd_J"], (work, row["E_hyd_J"])


def test_stop_and_go_first_pass_equals_the_paper_scenario(fmu):
    stop_go = scenario_dict("stop-and-go", passes=2, pause=0.5)
    grid = [LOAD_AXIS]
    paper_rows = serial_rows(study_of(fmu, grid=grid), fmu)
    cycle_rows = serial_rows(study_of(fmu, grid=grid, scenario=stop_go), fmu)
    for paper, cycle in zip(paper_rows, cycle_rows):
        assert cycle["ok"], cycle["error"]
        # Until the first pass ends the valve is open in both: the same pass end, bit for bit.
        assert cycle["pass_end_s"] == paper["pass_end_s"]
        assert cycle["p1_max_Pa"] >= paper["p1_max_Pa"] * (1 - 1e-12)


def test_an_existing_cluster_by_address(fmu, fmu_path, tmp_path):
    """A scheduler and a worker started apart from the study (the worker without the
    study's code on its path): the study ships FMU and code, the rows equal serial runs."""
    dask = str(Path(sys.executable).with_name("dask"))
    scheduler_file = tmp_path / "scheduler.json"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": tmp_path}
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--dashboard-address", "127.0.0.1:0",
                               "--scheduler-file", str(scheduler_file)], **quiet)]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written whole, but give it the moment
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen([dask, "worker", address, "--host", "127.0.0.1",
                                       "--nworkers", "1", "--nthreads", "1",
                                       "--dashboard-address", "127.0.0.1:0"], **quiet))
        out = tmp_path / "out"
        code = cli.main(["--fmu", str(fmu_path), "--out", str(out), "--no-progress", "--no-plots",
                         "--scheduler", address, "--grid", "f=0.05,0.4", LOAD_AXIS])
        assert code == 0
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    study = study_of(fmu, grid=["f=0.05,0.4", LOAD_AXIS])
    assert_rows_equal_serial(pq.read_table(out / "sweep.parquet"), study, fmu)
