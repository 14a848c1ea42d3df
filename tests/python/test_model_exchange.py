"""The FMU's Model Exchange interface in fmpy: fmpy integrates the model
itself (CVODE, or its fixed-step Euler) and must get what the co-simulation
engine gets, zone edges and spool kinks included.
"""

import math

import numpy as np
import pytest
from fmpy import read_model_description

import conveyor_cases as cc

RUNS = [(dof, case) for dof in cc.DOFS for case in cc.CASE_NAMES]
RUN_IDS = [cc.run_name(dof, case) for dof, case in RUNS]
SIGNALS = ("p1", "p2", "omega1", "x_conv", "v_conv")
# Largest |ME - CS| relative to the signal's range in the co-simulation run.
REL_TOL = 1e-5
# CVODE's tolerance for the ME runs: at equal nominal tolerance CVODE is about
# ten times less accurate than the FMU's own integrators (BENCHMARKS.md), so it
# gets a tenth of the co-simulation's 1e-6.
CVODE_TOLERANCE = 1e-7


def on_grid(me, t):
    """ME samples at the times t (fmpy adds samples at events; keep the grid's)."""
    times = np.asarray(me["time"], dtype=float)
    index = np.searchsorted(times, np.asarray(t) + 1e-9, side="right") - 1
    assert np.allclose(times[index], t, rtol=0, atol=1e-9), "fmpy recorded every output point"
    return me[index]


def output_points(result):
    """The samples at the output interval's points (fmpy adds input events)."""
    t = np.asarray(result["time"], dtype=float)
    k = np.rint(t / cc.OUTPUT_INTERVAL)
    return result[np.abs(t - k * cc.OUTPUT_INTERVAL) <= 1e-9]


def largest_differences(cs, me):
    cs = output_points(cs)
    me = on_grid(me, cs["time"])
    return {name: float(np.max(np.abs(me[name] - cs[name])) / np.ptp(cs[name])) for name in SIGNALS}


def test_model_description_declares_both_interfaces(fmu_path):
    md = read_model_description(str(fmu_path))
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "ShellConveyor"
    assert md.modelExchange.providesDirectionalDerivative
    assert md.numberOfEventIndicators == 2
    states = [d.variable.derivative.name for d in md.derivatives]
    assert states == ["phi1", "omega1", "p1", "p2", "shaft_twist", "shaft_twist_rate", "valve_opening"]
    for d in md.derivatives:
        assert d.variable.name == f"der({d.variable.derivative.name})" and d.variable.unit


@pytest.fixture(scope="module")
def model_exchange_runs(conveyor):
    return {(dof, case): conveyor.simulate(case, dof, fmi_type="ModelExchange", tolerance=CVODE_TOLERANCE)
            for dof, case in RUNS}


@pytest.mark.parametrize("dof,case", RUNS, ids=RUN_IDS)
def test_cvode_on_model_exchange_agrees_with_co_simulation(paper_runs, model_exchange_runs, dof, case):
    cs, params = paper_runs[(dof, case)]
    me = model_exchange_runs[(dof, case)]
    differences = largest_differences(cs, me)
    print(f"{cc.run_name(dof, case)}: largest |ME - CS| / range {differences}")
    assert max(differences.values()) <= REL_TOL, differences
    assert me["passes"][-1] == 1
    assert me["x_conv"][-1] == pytest.approx(cc.x_step(params), abs=1e-9)


def valve_close_input(close, reopen, stop):
    """Valve open, closed at `close`, reopened at `reopen`. fmpy makes both
    changes input events: a communication point in co-simulation, an event
    iteration in Model Exchange."""
    dtype = [("time", float), ("valve_command", float)]
    return np.array([(0.0, 1.0), (close, 1.0), (close, 0.0), (reopen, 0.0), (reopen, 1.0), (stop, 1.0)],
                    dtype=dtype)


@pytest.mark.parametrize("dof", cc.DOFS)
def test_valve_close_scenario_agrees_with_co_simulation(conveyor, paper_runs, dof):
    """The controller example's cycle: close right after the pass, pause, reopen."""
    case, h, stop = "empty_clean", cc.OUTPUT_INTERVAL, 10.0
    first, params = paper_runs[(dof, case)]
    close = math.ceil(cc.pass_end_time(first, params) / h) * h
    reopen = close + 1.0
    table = valve_close_input(close, reopen, stop)
    # At its default tolerance the rigid model's co-simulation is off by 4e-5
    # of p1's range while the closed spool brakes the motor: compare with a
    # co-simulation at 1e-8.
    cs = output_points(conveyor.simulate(case, dof, stop_time=stop, input=table, tolerance=1e-8))
    me = conveyor.simulate(case, dof, stop_time=stop, input=table, fmi_type="ModelExchange",
                           tolerance=CVODE_TOLERANCE)
    t = np.asarray(cs["time"])
    closed = (t > close + 0.05) & (t < reopen)
    assert np.all(cs["valve_opening"][closed] == 0.0), "the co-simulation closed the valve"
    assert np.all(on_grid(me, t)["valve_opening"][closed] == 0.0), "the input event closed the valve"
    differences = largest_differences(cs, me)
    print(f"valve close, dof {dof}: largest |ME - CS| / range {differences}")
    assert max(differences.values()) <= REL_TOL, differences
    assert me["passes"][-1] == cs["passes"][-1] == 2


def test_fixed_step_euler_gets_every_zone_edge(conveyor, paper_runs):
    """fmpy's Euler steps across the edges; the event iteration finds the zone anyway."""
    case, dof, h = "empty_clean", 1, 1e-4
    cs, params = paper_runs[(dof, case)]
    me = conveyor.simulate(case, dof, fmi_type="ModelExchange", solver="Euler", step_size=h)
    assert me["passes"][-1] == 1
    # In the dwell the cross is locked: the rest position is geometry, exact.
    assert me["x_conv"][-1] == pytest.approx(cc.x_step(params), abs=1e-12)
    # Euler's error is first order: the pass ends within a few dozen steps of the located edge.
    assert abs(cc.pass_end_time(me, params) - cc.pass_end_time(cs, params)) < 100 * h


def test_reversal_and_centre_crossing_agree_with_co_simulation(conveyor):
    """MODEL.md §7.1's reference: forward 5 s, backward 6 s, centre: the spool
    crosses the centre as a time event in Model Exchange too."""
    case, dof, stop = "empty_clean", 1, 12.0
    dtype = [("time", float), ("valve_command", float)]
    table = np.array([(0.0, 1.0), (5.0, 1.0), (5.0, -1.0), (11.0, -1.0), (11.0, 0.0), (stop, 0.0)], dtype=dtype)
    cs = output_points(conveyor.simulate(case, dof, stop_time=stop, input=table, tolerance=1e-8))
    me = conveyor.simulate(case, dof, stop_time=stop, input=table, fmi_type="ModelExchange",
                           tolerance=CVODE_TOLERANCE)
    differences = largest_differences(cs, me)
    print(f"reversal: largest |ME - CS| / range {differences}")
    assert max(differences.values()) <= REL_TOL, differences
    assert me["passes"][-1] == 0 and abs(me["x_conv"][-1]) < 1e-9


def test_hand_crank_with_the_valve_centred_agrees_with_co_simulation(conveyor):
    """MODEL.md §7.3: the crew cranks with the hydraulics off; the continuous
    input M_hand drives the model in Continuous-Time Mode."""
    case, dof, stop = "full_dirty", 1, 12.0
    values = {"valve_command": 0.0, "M_hand": 40.0}
    cs = output_points(conveyor.simulate(case, dof, stop_time=stop, start_values=values, tolerance=1e-8))
    me = conveyor.simulate(case, dof, stop_time=stop, start_values=values, fmi_type="ModelExchange",
                           tolerance=CVODE_TOLERANCE)
    differences = largest_differences(cs, me)
    print(f"hand crank: largest |ME - CS| / range {differences}")
    assert max(differences.values()) <= REL_TOL, differences
    assert me["passes"][-1] == cs["passes"][-1] == 1
