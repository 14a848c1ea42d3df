"""The FMI 3.0 FMU (dist/ShellConveyor-fmi3.fmu) in fmpy: its model
description against the FMI 2.0 one, co-simulation and Model Exchange
against the FMI 2.0 FMU (same engine, same tolerance), early return at
every event against the FMI 2.0 FMU's logged events, output derivatives
against differences of outputs, and the early-return valve controller
against the rollback one.
"""

import os
import re
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

import conveyor_cases as cc
import valve_controller as vc

RUNS = [(dof, case) for dof in cc.DOFS for case in cc.CASE_NAMES]
RUN_IDS = [cc.run_name(dof, case) for dof, case in RUNS]
SIGNALS = ("p1", "p2", "omega1", "x_conv", "v_conv", "valve_opening", "M_M", "alpha", "passes")
# Same engine, same tolerance: the interfaces may differ by rounding only.
REL_TOL = 1e-9
CVODE_TOLERANCE = 1e-7
EVENT_RE = re.compile(r"^t = ([0-9.eE+-]+) s: ")
# fmpy's native logger proxy keeps a pointer to the last Python logger it
# wrapped, and FMUs instantiated later call it: keep those loggers alive.
_EVENT_LOGGERS = []


@pytest.fixture(scope="session")
def fmu3_path(fmu_path) -> Path:
    path = Path(os.environ.get("SHELL_CONVEYOR_FMU3") or fmu_path.with_name("ShellConveyor-fmi3.fmu"))
    if not path.is_file():
        pytest.fail(f"FMI 3.0 FMU not found at {path}: build it with `bash scripts/build_fmu.sh`", pytrace=False)
    return path


@pytest.fixture(scope="session")
def conveyor3(fmu3_path):
    with cc.ConveyorFMU(fmu3_path) as fmu:
        yield fmu


def test_both_fmus_validate(fmu_path, fmu3_path):
    assert validate_fmu(str(fmu_path)) == []
    assert validate_fmu(str(fmu3_path)) == []


def test_fmi3_description_declares_the_same_variables(fmu_path, fmu3_path):
    md2 = read_model_description(str(fmu_path))
    md3 = read_model_description(str(fmu3_path))
    assert md3.fmiVersion == "3.0" and md3.instantiationToken == md2.guid
    assert md3.coSimulation.modelIdentifier == md3.modelExchange.modelIdentifier == "ShellConveyor"
    cs = md3.coSimulation
    assert cs.hasEventMode and cs.mightReturnEarlyFromDoStep and cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and cs.maxOutputDerivativeOrder >= 1
    assert md2.coSimulation.maxOutputDerivativeOrder == 1
    assert md3.modelExchange.providesDirectionalDerivative
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    v3 = {v.name: v for v in md3.modelVariables}
    assert len(v3) == len(md2.modelVariables)
    for v in md2.modelVariables:
        w = v3[v.name]
        assert (w.valueReference, w.type, w.causality, w.variability, w.description, w.unit, w.start) == (
            v.valueReference, types[v.type], v.causality, v.variability, v.description, v.unit, v.start), v.name
    assert [u.variable.name for u in md3.outputs] == [u.variable.name for u in md2.outputs]
    assert [u.variable.name for u in md3.derivatives] == [u.variable.name for u in md2.derivatives]
    assert [e.variable.name for e in md3.eventIndicators] == ["zone_edge_lower", "zone_edge_upper"]
    assert md2.numberOfEventIndicators == len(md3.eventIndicators)


def largest_differences(reference, result):
    assert np.array_equal(reference["time"], result["time"]), "the same output points"
    return {name: float(np.max(np.abs(result[name].astype(float) - reference[name].astype(float)))
                        / max(np.ptp(reference[name].astype(float)), 1e-300)) for name in SIGNALS}


@pytest.mark.parametrize("dof,case", RUNS, ids=RUN_IDS)
def test_fmi3_co_simulation_agrees_with_fmi2(paper_runs, conveyor3, dof, case):
    fmi2, params = paper_runs[(dof, case)]
    fmi3 = conveyor3.simulate(case, dof)
    differences = largest_differences(fmi2, fmi3)
    print(f"CS {cc.run_name(dof, case)}: largest |FMI3 - FMI2| / range {differences}")
    assert max(differences.values()) <= REL_TOL, differences
    assert fmi3["passes"][-1] == 1
    assert fmi3["x_conv"][-1] == pytest.approx(cc.x_step(params), abs=1e-9)


@pytest.mark.parametrize("dof,case", RUNS, ids=RUN_IDS)
def test_fmi3_model_exchange_agrees_with_fmi2(conveyor, conveyor3, dof, case):
    fmi2 = conveyor.simulate(case, dof, fmi_type="ModelExchange", tolerance=CVODE_TOLERANCE)
    fmi3 = conveyor3.simulate(case, dof, fmi_type="ModelExchange", tolerance=CVODE_TOLERANCE)
    differences = largest_differences(fmi2, fmi3)
    print(f"ME {cc.run_name(dof, case)}: largest |FMI3 - FMI2| / range {differences}")
    assert max(differences.values()) <= REL_TOL, differences
    assert fmi3["passes"][-1] == 1


def fmi2_event_times(conveyor, case, dof, stop):
    """Times of every event the FMI 2.0 FMU logs (logEvents) up to `stop`."""
    slave = vc.ConveyorSlave(conveyor.fmu_path, unzipdir=conveyor.unzipdir,
                             model_description=conveyor.model_description, log_events=True)
    slave.start(conveyor.case_parameters(case, dof), valve_command=1.0)
    t, h = 0.0, 1e-3
    for k in range(1, int(round(stop / h)) + 1):
        slave.do_step(t, k * h - t)
        t = k * h
    slave.stop()
    _EVENT_LOGGERS.append(slave)
    times = sorted({float(m.group(1)) for m in map(EVENT_RE.match, slave.log) if m})
    return [x for x in times if x < stop - 1e-6]


def early_returns(conveyor3, case, dof, stop, h=1.0):
    """Step the FMI 3.0 FMU with h, eventModeUsed and earlyReturnAllowed;
    returns (time of each return that needed event handling, doStep calls)."""
    md = conveyor3.model_description
    slave = FMU3Slave(guid=md.guid, unzipDirectory=conveyor3.unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="early_return")
    slave.instantiate(eventModeUsed=True, earlyReturnAllowed=True, logMessage=lambda *a: None)
    variables = {v.name: v for v in md.modelVariables}
    for name, value in {**conveyor3.case_parameters(case, dof), "valve_command": 1.0}.items():
        v = variables[name]
        (slave.setInt32 if v.type == "Int32" else slave.setFloat64)([v.valueReference], [value])
    slave.enterInitializationMode(tolerance=1e-6, startTime=0.0)
    slave.exitInitializationMode()
    slave.updateDiscreteStates()
    slave.enterStepMode()
    t, events, calls = 0.0, [], 0
    while t < stop - 1e-12:
        step = min(h, stop - t)
        event, terminate, early, last = slave.doStep(t, step)
        calls += 1
        assert not terminate
        assert early == (last < t + step), "earlyReturn exactly when lastSuccessfulTime is short of t + h"
        if event:
            events.append(last)
            slave.enterEventMode()
            slave.updateDiscreteStates()
            slave.enterStepMode()
        t = last if early else t + step
    slave.terminate()
    slave.freeInstance()
    return events, calls


@pytest.mark.parametrize("dof,case", [(1, "empty_clean"), (1, "full_dirty"), (2, "empty_clean"), (2, "full_dirty")])
def test_early_return_lands_on_every_event_of_the_fmi2_fmu(conveyor, conveyor3, dof, case):
    stop = 8.0
    expected = fmi2_event_times(conveyor, case, dof, stop)
    found, calls = early_returns(conveyor3, case, dof, stop)
    print(f"{cc.run_name(dof, case)}: {len(found)} events in {calls} doStep calls: {found}")
    assert len(expected) >= 3, "the spool rest, the end of the first pass, the start of the next"
    assert len(found) == len(expected), (found, expected)
    # The FMI 2.0 log prints times to 1e-9 s.
    assert np.max(np.abs(np.array(found) - np.array(expected))) <= 1e-9 + 5e-10
    # One call per event and per second of steps without one.
    assert calls <= len(found) + int(stop) + 1


@pytest.mark.parametrize("dof", cc.DOFS)
def test_output_derivatives_match_differences_of_outputs(fmu_path, conveyor3, dof):
    """At times inside a zone and on the dwell: d/dt of every continuous
    output against central differences of the outputs."""
    md3 = conveyor3.model_description
    outputs = [v for v in md3.modelVariables
               if v.causality == "output" and v.type == "Float64" and v.variability == "continuous"]
    vrs = [v.valueReference for v in outputs]
    params = {**conveyor3.case_parameters("full_dirty", dof), "valve_command": 1.0}
    delta = 1e-6
    for t_probe in (0.05, 0.7, 1.9, 3.6):
        # One run read at t - delta, t, t + delta: the results do not depend on
        # the communication steps, and one trajectory's dense output is smooth,
        # where separately integrated runs differ by their own errors.
        slave = FMU3Slave(guid=md3.guid, unzipDirectory=conveyor3.unzipdir,
                          modelIdentifier="ShellConveyor", instanceName="derivatives")
        slave.instantiate(logMessage=lambda *a: None)
        variables = {v.name: v for v in md3.modelVariables}
        for name, value in params.items():
            v = variables[name]
            (slave.setInt32 if v.type == "Int32" else slave.setFloat64)([v.valueReference], [value])
        slave.enterInitializationMode(tolerance=1e-10, startTime=0.0)
        slave.exitInitializationMode()
        values, derivatives, t = [], None, 0.0
        for t_end in (t_probe - delta, t_probe, t_probe + delta):
            slave.doStep(t, t_end - t)
            t = t_end
            values.append(np.array(slave.getFloat64(vrs)))
            if t_end == t_probe:
                derivatives = np.array(slave.getOutputDerivatives(vrs, [1] * len(vrs)))
        slave.terminate()
        slave.freeInstance()
        differences = (values[2] - values[0]) / (2 * delta)
        for v, d, n in zip(outputs, derivatives, differences):
            scale = max(abs(d), abs(n), 1e-9 * abs(values[1][outputs.index(v)]) / delta)
            assert abs(d - n) <= 1e-3 * scale + 1e-9, f"t = {t_probe}: d({v.name})/dt = {d}, difference {n}"


def test_fmi2_output_derivatives_equal_fmi3(conveyor, conveyor3):
    md2 = conveyor.model_description
    s2 = FMU2Slave(guid=md2.guid, unzipDirectory=conveyor.unzipdir, modelIdentifier="ShellConveyor",
                   instanceName="d2")
    s2.instantiate()
    s2.setupExperiment(tolerance=1e-6, startTime=0.0)
    s2.enterInitializationMode()
    s2.exitInitializationMode()
    s2.doStep(0.0, 0.8)
    outputs = [v for v in md2.modelVariables if v.causality == "output" and v.variability == "continuous"]
    vrs = [v.valueReference for v in outputs]
    d2 = s2.getRealOutputDerivatives(vrs, [1] * len(vrs))
    s2.terminate()
    s2.freeInstance()
    md3 = conveyor3.model_description
    s3 = FMU3Slave(guid=md3.guid, unzipDirectory=conveyor3.unzipdir, modelIdentifier="ShellConveyor",
                   instanceName="d3")
    s3.instantiate(logMessage=lambda *a: None)
    s3.enterInitializationMode(tolerance=1e-6, startTime=0.0)
    s3.exitInitializationMode()
    s3.doStep(0.0, 0.8)
    d3 = s3.getOutputDerivatives(vrs, [1] * len(vrs))
    s3.terminate()
    s3.freeInstance()
    assert np.any(np.array(d2) != 0.0)
    assert list(d2) == list(d3)


def test_fmi2_state_is_refused_by_the_fmi3_fmu(conveyor, conveyor3):
    md2 = conveyor.model_description
    s2 = FMU2Slave(guid=md2.guid, unzipDirectory=conveyor.unzipdir, modelIdentifier="ShellConveyor",
                   instanceName="s2")
    s2.instantiate()
    s2.setupExperiment(startTime=0.0)
    s2.enterInitializationMode()
    s2.exitInitializationMode()
    s2.doStep(0.0, 0.1)
    bytes2 = s2.serializeFMUstate(s2.getFMUstate())
    s2.terminate()
    s2.freeInstance()
    log = []
    md3 = conveyor3.model_description
    s3 = FMU3Slave(guid=md3.guid, unzipDirectory=conveyor3.unzipdir, modelIdentifier="ShellConveyor",
                   instanceName="s3")
    s3.instantiate(logMessage=lambda env, status, category, message: log.append(message.decode()))
    with pytest.raises(Exception):
        s3.deserializeFMUState(bytes2)
    assert any("FMI 2.0 Co-Simulation" in m and "FMI 3.0 Co-Simulation" in m for m in log), log
    s3.freeInstance()


@pytest.mark.parametrize("dof", cc.DOFS)
def test_early_return_controller_agrees_with_the_rollback_controller(fmu_path, fmu3_path, dof):
    fmi2 = vc.run(fmu_path, dof=dof, passes=2, pause=1.0)
    fmi3 = vc.run_fmi3(fmu3_path, dof=dof, passes=2, pause=1.0)
    assert fmi3.rollbacks == 0 and len(fmi3.switch_times) == len(fmi2.switch_times) == 2
    for a, b in zip(fmi2.cycles, fmi3.cycles):
        # The bisection closes at most its bracket after the located pass end.
        assert 0.0 <= a.t_close - b.t_close <= vc.SWITCH_TOLERANCE
        assert abs(a.x_rest - b.x_rest) <= 1e-9
    assert fmi3.final_x == pytest.approx(2 * fmi3.x_step, abs=1e-9)
