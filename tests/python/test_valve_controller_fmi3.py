"""dist/ValveController-fmi3.fmu: the controller through FMI 3.0, from the
same code and the same declaration as its FMI 2.0 FMU.

- fmpy validates it (its model description is generated from the FMI 2.0 one);
- coupled with the conveyor's FMI 3.0 FMU at h = 1e-3, the default
  stop-and-go program rests the conveyor on beds 1, 2, 3 at x = k * pitch to
  1e-6 m, and the valve commands are the FMI 2.0 pair's, sample for sample;
- a call of the wrong type is refused with fmi3Error, and its time is the
  communication point.
"""

import os
import shutil
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from test_valve_controller import H, PITCH, X_TOL, coupled, rests, run_pair


class Slave3:
    """An FMI 3.0 co-simulation with its variables by name."""

    def __init__(self, path, name):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vr = {v.name: v for v in self.md.modelVariables}
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()

    def accessors(self, name):
        v = self.vr[name]
        return {"Float64": (self.fmu.getFloat64, self.fmu.setFloat64),
                "Int32": (self.fmu.getInt32, self.fmu.setInt32),
                "Boolean": (self.fmu.getBoolean, self.fmu.setBoolean)}[v.type], v.valueReference

    def get(self, name):
        (get, _), vr = self.accessors(name)
        return get([vr])[0]

    def set(self, name, value):
        (_, put), vr = self.accessors(name)
        put([vr], [value])

    def start(self, **values):
        for name, value in values.items():
            self.set(name, value)
        self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


@pytest.fixture(scope="module")
def controller3_path(controller_path):
    path = controller_path.with_name("ValveController-fmi3.fmu")
    if not path.is_file():
        pytest.fail(f"{path} not found: build it with `bash scripts/build_fmu.sh`", pytrace=False)
    return path


@pytest.fixture(scope="module")
def conveyor3_path(fmu_path):
    path = Path(os.environ.get("SHELL_CONVEYOR_FMU3") or fmu_path.with_name("ShellConveyor-fmi3.fmu"))
    if not path.is_file():
        pytest.fail(f"FMI 3.0 FMU not found at {path}: build it with `bash scripts/build_fmu.sh`", pytrace=False)
    return path


def test_validates_and_declares_what_the_fmi2_description_does(controller_path, controller3_path):
    assert validate_fmu(str(controller3_path)) == []
    fmi3 = read_model_description(str(controller3_path))
    fmi2 = read_model_description(str(controller_path))
    assert fmi3.fmiVersion == "3.0" and fmi3.guid == fmi2.guid
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    assert [(v.name, v.valueReference, v.causality, types[v.type], v.start) for v in fmi2.modelVariables] == \
        [(v.name, v.valueReference, v.causality, v.type, v.start) for v in fmi3.modelVariables]


def coupled3(conveyor_path, controller_path, stop, dof=1):
    """As `coupled`, both FMUs through FMI 3.0."""
    conv = Slave3(conveyor_path, "conveyor")
    ctrl = Slave3(controller_path, "controller")
    conv.start(dof=dof)
    ctrl.start()
    return run_pair(conv, ctrl, stop)


def test_coupled_through_fmi3_rests_on_beds_as_through_fmi2(fmu_path, controller_path, conveyor3_path,
                                                             controller3_path):
    rows, x_step = coupled3(conveyor3_path, controller3_path, 20.0)
    assert abs(x_step - PITCH) < 1e-4
    stops = rests(rows)
    assert [bed for _, _, bed in stops] == [1, 2, 3], stops
    for t, x, bed in stops:
        assert abs(x - bed * x_step) <= X_TOL, f"t = {t}: bed {bed}, x off by {x - bed * x_step:.3e} m"
    rows2, _ = coupled(fmu_path, controller_path, 20.0, {})
    assert [r[4] for r in rows] == [r[4] for r in rows2]


def test_its_time_is_the_communication_point_and_a_wrong_type_is_refused(controller3_path):
    ctrl = Slave3(controller3_path, "wrong-type")
    ctrl.start()
    for k in range(3):
        ctrl.fmu.doStep(k * 0.25, 0.25)
    assert ctrl.get("time") == 0.75
    with pytest.raises(FMICallException):
        ctrl.fmu.getInt32([ctrl.vr["valve_command"].valueReference])
    ctrl.fmu.freeInstance()
    shutil.rmtree(ctrl.dir, ignore_errors=True)
