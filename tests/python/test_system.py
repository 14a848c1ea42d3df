"""The whole system through fmpy (FMI 2.0 co-simulation): the new inputs as
fmpy input signals, bed selection the shortest way, and the loading cycle
of the main job.

The physics is checked in tests/system.rs against balances and MODEL.md
§7; here the point is that an importer reaches all of it through the FMU.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))

import conveyor_cases as cc  # noqa: E402
import loading_cycle as lc  # noqa: E402
import valve_controller as vc  # noqa: E402

X_TOL = 1e-6  # m, rest position at a bed


def test_every_new_input_is_declared_with_unit_and_description(fmu_path):
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path))
    v = {sv.name: sv for sv in md.modelVariables}
    expected = {"valve_command": ("1", "1"), "pG_mean": ("Pa", "4.6e6"), "Q_G_max": ("m3/s", "1.0"),
                "M_hand": ("N.m", "0"), "F_N": ("N", "1471.5")}
    for name, (unit, start) in expected.items():
        # The valve command is discrete: Model Exchange applies it in Event Mode.
        variability = "discrete" if name == "valve_command" else "continuous"
        assert v[name].causality == "input" and v[name].variability == variability, name
        assert v[name].unit == unit and float(v[name].start) == float(start), name
        assert len(v[name].description) > 20, name
    assert v["i_hand"].causality == "parameter" and float(v["i_hand"].start) == 4.0
    for name in ("Q_G", "omega_hand", "P_hand", "F_f"):
        assert v[name].causality == "output" and v[name].description, name


@pytest.mark.parametrize("dof", (1, 2))
def test_fmpy_input_signals_reverse_the_conveyor_and_limit_the_flow(fmu_path, dof):
    """valve_command +1 then -1 and a flow limit from 1 s, as fmpy input
    signals: x returns to 0, Q_G never exceeds the limit in force."""
    # fmpy interpolates between rows: a repeated time is a step.
    rows = [(0.0, 1.0, 1.0), (1.0, 1.0, 1.0), (1.0, 1.0, 4e-4), (5.0, 1.0, 4e-4), (5.0, -1.0, 4e-4),
            (11.0, -1.0, 4e-4), (11.0, 0.0, 4e-4)]
    signal = np.array(rows,
                      dtype=[("time", float), ("valve_command", float), ("Q_G_max", float)])
    r = simulate_fmu(str(fmu_path), stop_time=15.0, step_size=1e-3, output_interval=1e-2, input=signal,
                     start_values={"dof": dof}, output=["x_conv", "passes", "Q_G", "Q_G_max", "valve_opening"])
    assert abs(r["x_conv"][-1]) < X_TOL and r["passes"][-1] == 0
    assert np.all(r["Q_G"] <= r["Q_G_max"] * (1 + 1e-12))
    assert r["valve_opening"].min() == -1.0
    limited = (r["time"] > 2.0) & (r["time"] < 5.0)
    assert np.max(r["Q_G"][limited]) == pytest.approx(4e-4, rel=1e-9)


@pytest.mark.parametrize("current,bed,beds,target", [
    (0, 2, None, 2), (2, -1, None, -1), (0, 5, 6, -1), (0, 3, 6, 3), (4, 1, 6, 7), (5, 0, 6, 6), (7, 1, 6, 7),
])
def test_bed_target_is_the_shortest_way(current, bed, beds, target):
    assert vc.bed_target(current, bed, beds) == target


def test_selecting_beds_stops_at_each_the_shortest_way(fmu_path):
    with vc.ConveyorSlave(fmu_path) as slave:
        slave.start(vc.case_parameters("empty_clean", 1), valve_command=0.0)
        x_step = slave.get("x_step")
        t = 0.0
        # On a chain of six beds: forwards to bed 2, then bed 5 is three
        # back or three ahead (a tie: forwards), then bed 4 is one back.
        for bed, passes in ((2, 2), (5, 5), (4, 4)):
            t, _ = vc.select_bed(slave, t, bed, 1e-3, lambda _t: None, beds=6)
            assert slave.passes() == passes and not slave.get("engaged")
            assert slave.get("valve_command") == 0.0
            for _ in range(1500):  # the swing after the stop leaves it at the bed
                slave.do_step(t, 1e-3)
                t += 1e-3
            assert abs(slave.get("x_conv") - passes * x_step) < X_TOL, bed
            assert slave.passes() == passes


@pytest.fixture(scope="module")
def cycle(fmu_path):
    return lc.run(fmu_path, dof=1, load_case="full_dirty", hand_torque=40.0)


def test_the_loading_cycle_stops_at_each_bed_and_the_crank_does_the_last(cycle):
    d, x_step = cycle["data"], cycle["x_step"]
    labels = [p[0] for p in cycle["phases"]]
    assert labels[:3] == ["forward two beds", "back one bed", "pause"]
    ends = [p[2] for p in cycle["phases"]]
    at = lambda t: int(np.flatnonzero(np.isclose(d["time"], t, rtol=0, atol=1e-9))[-1])  # noqa: E731
    for end, beds in zip(ends, (2, 1, 1, 2, 2)):
        i = at(end)
        assert abs(d["x_conv"][i] - beds * x_step) < X_TOL and d["passes"][i] == beds
    t0, t1 = cycle["phases"][3][1:]
    hand = (d["time"] > t0 + 1e-9) & (d["time"] < t1 - 1e-9)  # at t1 the crank is let go
    assert np.all(d["M_hand"][hand] == 40.0) and np.all(d["valve_command"][hand] == 0.0)
    assert np.all(d["Q_G"][hand] == 0.0) and np.all(d["Q_G_max"][hand] == 0.0)
    np.testing.assert_array_equal(d["omega_hand"], d["omega1"] / 4.0)
    np.testing.assert_array_equal(d["P_hand"], d["M_hand"] * d["omega_hand"])
    # Back one bed runs backwards; by hand it runs forwards and much slower.
    back = (d["time"] > ends[0] + 0.2) & (d["time"] < ends[1] - 0.2)
    assert np.all(d["v_conv"][back] <= 1e-4)
    hand_pass = [p for p in lc.engaged_intervals(d, t0, t1)]
    assert len(hand_pass) == 1 and 9.0 < hand_pass[0][1] - hand_pass[0][0] < 9.8
    # The centre cannot feed line 1: it falls below 0 Pa while cranking.
    assert d["p1"][hand].min() < -5e3


def test_the_main_job_writes_the_loading_cycle_picture(fmu_path, tmp_path):
    assert lc.main(["--fmu", str(fmu_path), "--out", str(tmp_path), "--load-case", "empty_clean",
                    "--step", "2e-3"]) == 0
    png, csv = tmp_path / "loading_cycle.png", tmp_path / "loading_cycle.csv"
    assert png.stat().st_size > 50_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = csv.read_text().splitlines()[0].split(",")
    for name in ("time", "x_conv", "omega1", "p1", "p2", "Q_G", "M_hand", "omega_hand"):
        assert name in header
    assert np.isfinite(np.loadtxt(csv, delimiter=",", skiprows=1)).all()
