"""dist/ValveController.fmu: the loading program as an FMU of its own.

- fmpy validates it;
- its bad calls are answered with fmi2Error and a log line, and the
  instance refuses to go on (Error state);
- saved and serialized states restore it: a run continued from a restored
  state gives the same outputs as the run that was not interrupted;
- coupled with the conveyor in an fmpy loop at h = 1e-3 (outputs of both
  read at t, the controller's valve_command set on the conveyor for the next
  step), the default stop-and-go program makes its 3 passes within 20 s and
  the conveyor rests on bed positions x = k * pitch to 1e-6 m, and the bed
  selection program brings a requested bed the shortest way on a loop.
"""

import math
import shutil

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                        fmi2CallbackLoggerTYPE, fmi2StepFinishedTYPE)
from fmpy.validation import validate_fmu

H = 1e-3
X_TOL = 1e-6
# One roller pass indexes the conveyor by one bed pitch (the model's spec).
PITCH = 0.1885


class Slave:
    """An fmpy slave with its variables by name and its log lines."""

    def __init__(self, path, name):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vr = {v.name: v for v in self.md.modelVariables}
        self.log = []
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        # An own logger: the lines are the test's, whatever fmpy's default callbacks do.
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda env, instance, status, category, message: self.log.append(message.decode().replace("%%", "%")))
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(0)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(0)
        self.callbacks.stepFinished = fmi2StepFinishedTYPE(0)
        self.fmu.instantiate(loggingOn=False, callbacks=self.callbacks)

    def get(self, name):
        v = self.vr[name]
        kind = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger, "Boolean": self.fmu.getBoolean}[v.type]
        return kind([v.valueReference])[0]

    def set(self, name, value):
        v = self.vr[name]
        kind = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean}[v.type]
        kind([v.valueReference], [value])

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def start(slave, **values):
    slave.fmu.setupExperiment(startTime=0.0)
    for name, value in values.items():
        slave.set(name, value)
    slave.fmu.enterInitializationMode()
    slave.fmu.exitInitializationMode()


def test_validates(controller_path):
    assert validate_fmu(str(controller_path)) == []


def coupled(conveyor_path, controller_path, stop, controller_values, dof=1):
    """Runs both at H to `stop`; returns the samples (t, x, bed, locked, valve) and x_step."""
    conv = Slave(conveyor_path, "conveyor")
    ctrl = Slave(controller_path, "controller")
    start(conv, dof=dof)
    start(ctrl, **controller_values)
    return run_pair(conv, ctrl, stop)


def run_pair(conv, ctrl, stop):
    """Steps two started slaves (with get, set, fmu.doStep and close) to
    `stop`; returns the samples and x_step."""
    x_step = conv.get("x_step")
    rows = []
    for k in range(round(stop / H)):
        t = k * H
        bed, locked = conv.get("bed"), conv.get("locked")
        rows.append((t, conv.get("x_conv"), bed, locked, ctrl.get("valve_command")))
        conv.set("valve_command", ctrl.get("valve_command"))
        ctrl.set("bed", bed)
        ctrl.set("locked", locked)
        conv.fmu.doStep(t, H)
        ctrl.fmu.doStep(t, H)
    conv.close()
    ctrl.close()
    return rows, x_step


def rests(rows):
    """(t, x, bed) at the end of each stretch with the valve closed."""
    out = []
    for (t, x, bed, locked, valve), nxt in zip(rows, rows[1:] + [None]):
        if valve == 0.0 and locked and (nxt is None or nxt[4] != 0.0):
            out.append((t, x, bed))
    return out


@pytest.mark.parametrize("dof", [1, 2])
def test_default_stop_and_go_rests_on_beds(fmu_path, controller_path, dof):
    rows, x_step = coupled(fmu_path, controller_path, 20.0, {}, dof)
    assert abs(x_step - PITCH) < 1e-4
    stops = rests(rows)
    # 3 passes forwards with two pauses: rests on beds 1 and 2, the last on 3.
    assert [bed for _, _, bed in stops] == [1, 2, 3], stops
    for t, x, bed in stops:
        assert abs(x - bed * x_step) <= X_TOL, f"t = {t}: bed {bed}, x off by {x - bed * x_step:.3e} m"
    # The pauses last the parameter's 2 s (to a step or two).
    closed = [t for t, _, _, _, valve in rows if valve == 0.0]
    assert closed and closed[-1] > 19.9
    assert rows[-1][2] == 3


def test_bed_selection_takes_the_shortest_way(fmu_path, controller_path):
    # Bed 5 on a loop of 6: one bed backwards, then held.
    rows, x_step = coupled(fmu_path, controller_path, 8.0, {"program": 2, "beds": 6, "bed_request": 5})
    assert min(bed for _, _, bed, _, _ in rows) == -1
    assert max(bed for _, _, bed, _, _ in rows) == 0
    t, x, bed, locked, valve = rows[-1]
    assert (bed, locked, valve) == (-1, True, 0.0)
    assert abs(x + x_step) <= X_TOL


@pytest.mark.parametrize(
    "case, words",
    [
        ("step_before_init", ["fmi2DoStep", "illegal call sequence"]),
        ("set_output", ["valve_command", "cannot be set"]),
        ("unknown_vr", ["unknown value reference 99"]),
        ("wrong_type", ["bed", "not Real"]),
        ("nan_pause", ["pause", "not finite"]),
        ("bad_program", ["program = 7"]),
        ("fixed_after_init", ["n_passes", "fixed parameter"]),
        ("wrong_time", ["currentCommunicationPoint = 1"]),
        ("negative_step", ["communicationStepSize = -0.001"]),
        ("junk_state", ["not a state of this FMU"]),
    ],
)
def test_bad_call_raises_and_logs(controller_path, case, words):
    """Each bad call is answered with fmi2Error (fmpy raises) and a log line saying why."""
    s = Slave(controller_path, case)
    s.fmu.setupExperiment(startTime=0.0)
    vr = {name: v.valueReference for name, v in s.vr.items()}
    with pytest.raises(FMICallException) as error:
        if case == "step_before_init":
            s.fmu.doStep(0.0, H)
        elif case == "set_output":
            s.fmu.setReal([vr["valve_command"]], [1.0])
        elif case == "nan_pause":
            s.fmu.setReal([vr["pause"]], [math.nan])
        elif case == "bad_program":
            s.fmu.setInteger([vr["program"]], [7])
            s.fmu.enterInitializationMode()
            s.fmu.exitInitializationMode()
        elif case == "junk_state":
            s.fmu.deSerializeFMUstate(bytes(16))
        else:
            s.fmu.enterInitializationMode()
            s.fmu.exitInitializationMode()
            if case == "unknown_vr":
                s.fmu.getReal([99])
            elif case == "wrong_type":
                s.fmu.getReal([vr["bed"]])
            elif case == "fixed_after_init":
                s.fmu.setInteger([vr["n_passes"]], [4])
            elif case == "wrong_time":
                s.fmu.doStep(1.0, H)
            else:
                s.fmu.doStep(0.0, -H)
    assert "error" in str(error.value).lower()
    assert s.log and all(word in s.log[-1] for word in words), s.log
    # The instance is in the Error state now: a step is refused too.
    with pytest.raises(FMICallException):
        s.fmu.doStep(0.0, H)
    s.fmu.freeInstance()
    shutil.rmtree(s.dir, ignore_errors=True)


def test_saved_and_serialized_states_restore(controller_path):
    """A run restored mid-way (while pausing) gives the uninterrupted run's outputs."""
    def drive(slave, t0, t1, locked_after):
        out = []
        for k in range(round(t0 / H), round(t1 / H)):
            t = k * H
            # A fake conveyor: unlocked 0.2 s into a pass, locked on the next bed 1 s in.
            slave.set("locked", locked_after(t))
            slave.set("bed", int(t // 1.0 >= 1) + int(t // 1.0 >= 4))
            slave.fmu.doStep(t, H)
            out.append((slave.get("valve_command"), slave.get("stage"), slave.get("passes_done")))
        return out

    def locked_after(t):
        return not (0.2 <= t < 1.0 or 3.2 <= t < 4.0)

    a = Slave(controller_path, "a")
    start(a)
    first = drive(a, 0.0, 2.0, locked_after)
    state = a.fmu.getFMUstate()
    blob = a.fmu.serializeFMUstate(state)
    rest = drive(a, 2.0, 5.0, locked_after)
    # Restored in the same instance.
    a.fmu.setFMUstate(state)
    assert drive(a, 2.0, 5.0, locked_after) == rest
    a.fmu.freeFMUstate(state)
    # Deserialized into a fresh instance.
    b = Slave(controller_path, "b")
    start(b)
    b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
    assert drive(b, 2.0, 5.0, locked_after) == rest
    # The run did what the program says: a pass done at 1 s, the pause, the next.
    assert first[-1] == (0.0, 1, 1)
    assert rest[-1][2] == 2
    a.close()
    b.close()
