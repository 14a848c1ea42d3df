"""The native runner (scripts/study-runner, behind sweep.py's default --runner native)
against the Python path (--runner python): the same rows bit for bit on the README's
216-run grid, a seeded Monte Carlo sample, stop-and-go and failing runs; a runner
process that dies loses no row; and the one-axis plots, --axes errors and CSV units of
issue "sweeps that do not mislead"."""

import math
import struct

import numpy as np
import pyarrow.csv as pacsv
import pytest

from studies import cli
from studies.metrics import METRICS
from studies.native import find_binary, run_batch_native
from studies.spec import build_study, scenario_dict
from studies.study import FMUFile, serial_rows

README_GRID = ["f=0.05:0.75:8", "m_conveyor+F_N=147.75/1471.5,369.375/3678.75,591/5886",
               "pG_mean=3e6:4.6e6:9"]


@pytest.fixture(scope="module")
def fmu(fmu_path):
    return FMUFile(fmu_path)


def bits(value):
    return struct.pack("<d", value) if isinstance(value, float) else value


def assert_same_rows(study, fmu):
    """Native rows equal the Python path's in every metric's bits, ok and error."""
    python = serial_rows(study, fmu, fresh_instance=False, runner="python")
    native = serial_rows(study, fmu, runner="native")
    assert [r["run"] for r in native] == list(range(len(study.runs)))
    for py, nat in zip(python, native):
        for name in list(METRICS) + ["ok", "error"]:
            assert bits(nat[name]) == bits(py[name]), (
                f"run {py['run']} {study.runs[py['run']]} {name}: native {nat[name]!r} "
                f"!= python {py[name]!r}")
    return native


def test_the_readme_grid_bit_for_bit(fmu):
    # All 216 runs of 8 s: about 5 s on the Python path, under 1 s native.
    study = build_study(fmu.model_description, scenario_dict("paper", stop_time=8.0),
                        grid=README_GRID, dof=[1])
    assert len(study.runs) == 216
    rows = assert_same_rows(study, fmu)
    assert all(r["ok"] for r in rows)
    # The pass's load pressure follows friction and load; the start peak hardly does.
    for p_g in {run["pG_mean"] for run in study.runs}:
        cell = [(run, row) for run, row in zip(study.runs, rows) if run["pG_mean"] == p_g]
        p1_max = np.array([row["p1_max_Pa"] for _, row in cell])
        p1_pass = np.array([row["p1_pass_max_Pa"] for _, row in cell])
        assert np.ptp(p1_pass) > 3 * np.ptp(p1_max), p_g
        assert np.all(p1_pass <= p1_max)
        for m in {run["m_conveyor"] for run, _ in cell}:
            by_f = [row["p1_pass_max_Pa"] for run, row in sorted(cell, key=lambda c: c[0]["f"])
                    if run["m_conveyor"] == m]
            assert np.all(np.diff(by_f) > 0), (p_g, m, by_f)


def test_a_seeded_sample_of_both_models_bit_for_bit(fmu):
    study = build_study(fmu.model_description, scenario_dict("paper"),
                        sample=["f=uniform:0.05:0.75", "m_conveyor=uniform:147.75:591",
                                "F_N=triangular:1000:3000:6000", "pG_mean=normal:4.2e6:2e5",
                                "p0=uniform:0:2e5"],
                        runs=48, seed=7, dof=[1, 2])
    rows = assert_same_rows(study, fmu)
    assert all(r["ok"] for r in rows)


def test_stop_and_go_and_a_finer_step_bit_for_bit(fmu):
    for scenario in (scenario_dict("stop-and-go", passes=2, pause=0.5),
                     scenario_dict("paper", step=1e-4, stop_time=2.0)):
        study = build_study(fmu.model_description, scenario,
                            grid=["f=0.1,0.6", "m_conveyor+F_N=147.75/1471.5,591/5886"], dof=[1, 2])
        rows = assert_same_rows(study, fmu)
        assert all(r["ok"] for r in rows)


@pytest.mark.parametrize("scenario, grid, fixed, words", [
    # Refused when initializing: pG_mean must exceed the ripple.
    (scenario_dict("paper"), ["pG_mean=1e6,4.6e6", "pG_amp=5e3,2e6"], [],
     "fmi2ExitInitializationMode returned error: fmi2ExitInitializationMode: invalid "
     "parameters: pG_mean = 1000000 must exceed"),
    # Refused when set: a non-finite input (the study's own checks are bypassed below).
    (scenario_dict("paper"), ["F_N=0,1471.5"], [], "setting F_N = nan returned error"),
    # Too little time for the passes.
    (scenario_dict("stop-and-go", passes=3, pause=0.5, t_max=3.0), ["f=0.1,0.7"], [],
     "stop-and-go: only"),
    # One communication step beyond what the integrator may take in one call.
    (scenario_dict("paper", step=1e6, stop_time=1e6), ["f=0.1"], [], "fmi2DoStep at t = 0 s returned"),
])
def test_failing_runs_give_the_same_message(fmu, scenario, grid, fixed, words):
    study = build_study(fmu.model_description, scenario, grid=grid, fixed=fixed, dof=[1])
    if "setting F_N" in words:
        study.runs[0]["F_N"] = math.nan
    rows = assert_same_rows(study, fmu)
    failed = [r for r in rows if not r["ok"]]
    assert failed and all(words in r["error"] for r in failed), [r["error"] for r in rows]
    assert all(math.isnan(r[m]) for r in failed for m in METRICS)


def test_the_python_runner_keeps_the_fmus_messages_when_another_logger_takes_fmpys_proxy(
        fmu, fmu_path):
    from fmpy import simulate_fmu

    from studies.runner import run_batch
    run = [(0, {"F_N": math.nan, "dof": 1})]
    scenario = scenario_dict("paper", stop_time=0.1)
    assert "is not finite" in run_batch(fmu.data, run, scenario)["rows"][0]["error"]
    # Another fmpy user in the process registers a logger of its own, which
    # takes the slot of fmpy's native proxy.
    elsewhere = []
    with pytest.raises(Exception, match="fmi2SetReal"):
        simulate_fmu(fmu_path, stop_time=0.01, start_values={"V_G": math.inf},
                     logger=lambda *message: elsewhere.append(message))
    assert elsewhere, "the other user's logger did not get its own instance's messages"
    seen = len(elsewhere)
    # The same kept runner and instance, reset.
    assert "is not finite" in run_batch(fmu.data, run, scenario)["rows"][0]["error"]
    assert len(elsewhere) == seen


def test_the_python_runner_reads_the_fmus_messages_as_printf_would():
    import ctypes
    import ctypes.util

    from studies.runner import fmu_message
    # The FMU doubles every '%' of its text, which is the format.
    fmt = b"valve opening 50%% of 100%%, %%%%"
    assert fmu_message(fmt) == "valve opening 50% of 100%, %%"
    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    printed = ctypes.create_string_buffer(256)
    libc.snprintf(printed, len(printed), fmt)
    assert fmu_message(fmt) == printed.value.decode()


def test_a_runner_process_that_dies_loses_no_row(fmu, tmp_path):
    # A stand-in that passes one run's line of the real runner through, then dies
    # by a signal: every second run is recorded as failed, the others go on.
    wrapper = tmp_path / "dies.sh"
    wrapper.write_text(f"#!/bin/sh\n'{find_binary()}' | head -n 1\nkill -SEGV $$\n")
    study = build_study(fmu.model_description, scenario_dict("paper", stop_time=1.0),
                        grid=["f=0.1,0.2,0.3,0.4,0.5"], dof=[1])
    runs = list(enumerate(study.runs))
    rows = run_batch_native(fmu.data, wrapper.read_bytes(), runs, study.scenario)["rows"]
    assert [r["run"] for r in rows] == [0, 1, 2, 3, 4]
    assert [r["ok"] for r in rows] == [True, False, True, False, True]
    assert all("ended during this run (signal SIGSEGV)" in r["error"] for r in rows[1::2])
    python = serial_rows(study, fmu, fresh_instance=False, runner="python")
    for row in rows[::2]:
        assert bits(row["pass_end_s"]) == bits(python[row["run"]]["pass_end_s"])


def test_a_one_axis_study_plots_lines_and_writes_units(fmu_path, tmp_path, capsys):
    out = tmp_path / "one"
    code = cli.main(["--fmu", str(fmu_path), "--out", str(out), "--no-progress", "--csv",
                     "--grid", "f=0.1:0.7:4", "--set", "m_conveyor=591", "F_N=5886",
                     "--stop-time", "2", "--workers", "1"])
    assert code == 0, capsys.readouterr().err
    for metric in METRICS:
        assert (out / f"line_{metric}.png").stat().st_size > 0
    header = pacsv.read_csv(out / "sweep.csv").column_names
    assert header[:5] == ["run", "f [1]", "dof", "m_conveyor [kg]", "F_N [N]"]
    assert "p1_pass_max_Pa [Pa]" in header


def test_a_sample_plots_lines_with_a_band_over_its_one_input(fmu_path, tmp_path, capsys):
    out = tmp_path / "mc"
    code = cli.main(["--fmu", str(fmu_path), "--out", str(out), "--no-progress",
                     "--sample", "f=uniform:0.05:0.75", "--runs", "20", "--seed", "3",
                     "--stop-time", "2", "--workers", "1"])
    assert code == 0, capsys.readouterr().err
    assert (out / "hist_pass_end_s.png").is_file() and (out / "line_pass_end_s.png").is_file()


def test_a_study_that_cannot_plot_says_why(fmu_path, tmp_path, capsys):
    code = cli.main(["--fmu", str(fmu_path), "--out", str(tmp_path), "--no-progress",
                     "--grid", "f=0.3", "--stop-time", "1", "--workers", "1"])
    assert code == 0
    assert "no plots: no input varies" in capsys.readouterr().out
    assert not list(tmp_path.glob("*.png"))


@pytest.mark.parametrize("axes", ["m_conveyor", "f,F_N", "f,f"])
def test_axes_errors_name_only_the_varying_inputs(fmu_path, tmp_path, capsys, axes):
    code = cli.main(["--fmu", str(fmu_path), "--out", str(tmp_path / "x"), "--no-progress",
                     "--grid", "f=0.1,0.7", "--set", "m_conveyor=591", "F_N=5886", "--axes", axes])
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip().endswith("one or two of the inputs that vary: f"), err
