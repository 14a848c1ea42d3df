"""Stopping on a bed with the outputs `locked` and `bed` (README, "Stop on a bed").

A naive controller - valve open until `locked and bed == target` at a
communication point, then closed - must leave the conveyor on the bed,
forwards and backwards: a locked cross holds it at a whole number of
pitches, so x_conv = bed * x_step to 1e-12 m (the 2-DOF shaft has relaxed
by the end of the pause), with x_step the calculated parameter. Legs: bed
0 -> 1 forwards, 1 -> 0 and 0 -> -1 backwards, in FMI 2.0 and FMI 3.0
Co-Simulation. Model Exchange (fmpy's CVODE) runs the same valve schedule
and must rest on the same beds. `passes`, which counts a backward pass at
its start, is shown to stop off the bed where `bed` does not.
"""

import numpy as np
import pytest
from fmpy import simulate_fmu

import conveyor_cases as cc
import valve_controller as vc
from test_fmi3 import fmu3_path  # noqa: F401  (fixture)

DOFS = (1, 2)
STEP = 1e-3
PAUSE = 1.0
X_TOL = 1e-12
# (valve command, bed to stop on)
LEGS = ((1.0, 1), (-1.0, 0), (-1.0, -1))


def naive_run(slave, dof, arrived):
    """Drives the legs with a fixed step; closes at the first point where
    `arrived(slave, target)`; returns (switch times, [(bed, locked, x_conv)]
    at the end of each pause, x_step)."""
    slave.start({"dof": dof}, valve_command=0.0)
    x_step = slave.get("x_step")
    k, switches, rests, schedule = 0, [], [], []
    for command, target in LEGS:
        slave.set("valve_command", command)
        schedule.append((k * STEP, command))
        while not arrived(slave, target):
            slave.do_step(k * STEP, STEP)
            k += 1
            assert k * STEP < 60.0, f"bed {target} not reached"
        slave.set("valve_command", 0.0)
        switches.append(k * STEP)
        schedule.append((k * STEP, 0.0))
        for _ in range(round(PAUSE / STEP)):
            slave.do_step(k * STEP, STEP)
            k += 1
        rests.append((slave.get("bed"), slave.get("locked"), slave.get("x_conv")))
    slave.stop()
    return schedule, rests, x_step


def by_bed(slave, target):
    return slave.get("locked") and slave.get("bed") == target


def by_passes(slave, target):
    return slave.get("passes") == target


def assert_on_beds(rests, x_step, what):
    for (bed, locked, x), (_, target) in zip(rests, LEGS):
        assert bed == target and locked, f"{what}: bed {bed}, locked {locked}, wanted bed {target}"
        assert abs(x - target * x_step) <= X_TOL, f"{what}: bed {target}, x_conv off by {x - target * x_step:.3e} m"


@pytest.fixture(scope="module")
def fmi2_runs(fmu_path):
    return {dof: naive_run(vc.ConveyorSlave(fmu_path), dof, by_bed) for dof in DOFS}


@pytest.mark.parametrize("dof", DOFS)
def test_fmi2_cs_naive_controller_rests_on_the_bed_both_ways(fmi2_runs, dof):
    _, rests, x_step = fmi2_runs[dof]
    assert_on_beds(rests, x_step, f"FMI 2.0 CS dof {dof}")


@pytest.mark.parametrize("dof", DOFS)
def test_fmi3_cs_naive_controller_rests_on_the_bed_both_ways(fmu3_path, dof):  # noqa: F811
    _, rests, x_step = naive_run(vc.ConveyorSlave3(fmu3_path, event_mode=False), dof, by_bed)
    assert_on_beds(rests, x_step, f"FMI 3.0 CS dof {dof}")


def test_passes_alone_stops_a_backward_run_off_the_bed(fmu_path):
    """The trap `bed` removes: `passes` drops at the start of a backward pass."""
    _, rests, x_step = naive_run(vc.ConveyorSlave(fmu_path), 1, by_passes)
    (bed1, locked1, x1), (bed0, locked0, x0) = rests[:2]
    assert locked1 and bed1 == 1 and abs(x1 - x_step) <= X_TOL
    assert not locked0 and bed0 == 1 and abs(x0) > 1e-6, (bed0, locked0, x0)


def me_rests(path, dof, schedule, tolerance=1e-8):
    """Model Exchange with the naive controller's valve schedule: (bed, locked,
    x_conv) at the end of each pause."""
    rows = []
    for t, command in schedule:
        rows += [(t, rows[-1][1] if rows else command), (t, command)]
    t_end = schedule[-1][0] + PAUSE
    signal = np.array(rows + [(t_end, 0.0)], dtype=[("time", np.float64), ("valve_command", np.float64)])
    result = simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=t_end, output_interval=STEP,
                          relative_tolerance=tolerance, start_values={"dof": dof}, input=signal,
                          output=["bed", "locked", "x_conv", "passes"])
    ends = [t + PAUSE - STEP for (t, c) in schedule if c == 0.0]
    picks = [int(np.argmin(np.abs(result["time"] - t))) for t in ends]
    return [(int(result["bed"][i]), bool(result["locked"][i]), float(result["x_conv"][i])) for i in picks]


@pytest.mark.parametrize("dof", DOFS)
def test_model_exchange_rests_on_the_same_beds(fmu_path, fmu3_path, fmi2_runs, dof):  # noqa: F811
    schedule, _, x_step = fmi2_runs[dof]
    for path in (fmu_path, fmu3_path):
        assert_on_beds(me_rests(path, dof, schedule), x_step, f"{path.name} ME dof {dof}")
