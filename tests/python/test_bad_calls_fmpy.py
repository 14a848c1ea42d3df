"""Bad calls through a real importer, fmpy's FMU2Slave: each raises fmpy's
FMICallException (or fails to instantiate), the FMU's log line says why,
and the process goes on to run a healthy instance."""

import math
from ctypes import byref

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy


@pytest.fixture(scope="module")
def unpacked(fmu_path):
    return read_model_description(str(fmu_path)), extract(str(fmu_path))


def slave(unpacked, name, guid=None):
    description, directory = unpacked
    return FMU2Slave(
        guid=guid or description.guid,
        unzipDirectory=directory,
        modelIdentifier="ShellConveyor",
        instanceName=name,
    )


def vr(unpacked, name):
    return next(v.valueReference for v in unpacked[0].modelVariables if v.name == name)


def initialised(unpacked, name):
    s = slave(unpacked, name)
    s.instantiate()
    s.setupExperiment(tolerance=1e-6)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s


def test_wrong_guid_fails_to_instantiate_with_a_reason(unpacked, capfd):
    s = slave(unpacked, "wrong-guid", guid="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception, match="Failed to instantiate"):
        s.instantiate()
    assert "fmuGUID" in capfd.readouterr().out


@pytest.mark.parametrize(
    "case, words",
    [
        ("nan_parameter", ["V_G", "NaN", "not finite"]),
        ("step_before_init", ["fmi2DoStep", "illegal call sequence"]),
        ("unknown_vr", ["unknown value reference 4242"]),
        ("fixed_after_init", ["V_G", "fixed parameter"]),
        ("wrong_time", ["currentCommunicationPoint = 1", "instance's time 0"]),
        ("negative_step", ["communicationStepSize = -0.001"]),
    ],
)
def test_bad_call_raises_and_logs(unpacked, capfd, case, words):
    s = slave(unpacked, case)
    s.instantiate()
    s.setupExperiment(tolerance=1e-6)
    v_g = vr(unpacked, "V_G")
    with pytest.raises(FMICallException) as error:
        if case == "nan_parameter":
            s.setReal([v_g], [math.nan])
        elif case == "step_before_init":
            s.doStep(0.0, 1e-3)
        else:
            s.enterInitializationMode()
            s.exitInitializationMode()
            if case == "unknown_vr":
                s.getReal([4242])
            elif case == "fixed_after_init":
                s.setReal([v_g], [40e-6])
            elif case == "wrong_time":
                s.doStep(1.0, 1e-3)
            else:
                s.doStep(0.0, -1e-3)
    assert "error" in str(error.value)
    out = capfd.readouterr().out
    for word in words:
        assert word in out, out
    s.freeInstance()


def test_corrupted_state_is_refused_and_the_instance_goes_on(unpacked, capfd):
    s = initialised(unpacked, "corrupted-state")
    s.doStep(0.0, 0.5)
    state = s.getFMUstate()
    data = bytearray(s.serializeFMUstate(state))
    data[len(data) // 2] ^= 0x10
    with pytest.raises(FMICallException):
        s.deSerializeFMUstate(bytes(data))
    assert "checksum" in capfd.readouterr().out
    # The instance is in the Error state now; reset brings it back.
    s.reset()
    s.setupExperiment(tolerance=1e-6)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.5)
    assert s.getReal([vr(unpacked, "omega1")])[0] > 0
    s.freeInstance()


def test_clamped_valve_command_warns_once(unpacked, capfd):
    s = initialised(unpacked, "clamp")
    command = vr(unpacked, "valve_command")
    s.setReal([command], [2.0])  # fmpy does not raise on fmi2Warning
    s.setReal([command], [3.0])
    assert s.getReal([command]) == [1.0]
    assert capfd.readouterr().out.count("clamped") == 1
    s.freeInstance()


def test_log_messages_carry_the_importers_environment_and_the_instance_name(unpacked):
    from ctypes import c_void_p

    seen = []

    def logger(environment, instance_name, status, category, message):
        seen.append((environment, instance_name.decode(), status, category.decode(), message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = defaultCallbacks.allocateMemory
    callbacks.freeMemory = defaultCallbacks.freeMemory
    callbacks.componentEnvironment = c_void_p(0x5EED)
    addLoggerProxy(byref(callbacks))
    s = slave(unpacked, "environment-check")
    s.instantiate(callbacks=callbacks)
    s.setupExperiment(tolerance=1e-6)
    with pytest.raises(FMICallException):
        s.setReal([vr(unpacked, "V_G")], [math.inf])
    s.freeInstance()
    environment, name, status, category, message = seen[-1]
    assert environment == 0x5EED
    assert name == "environment-check"
    assert status == 3 and category == "logStatusError"
    assert "V_G" in message and "inf" in message
