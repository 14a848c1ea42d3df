"""The communication step's bound (README, "Using the FMU"): at the default
tolerance any step up to 1000 s works, valve open or closed, in both models,
and gives what 1 s steps give (the integrator runs ahead and interpolates);
one doStep takes at most 2 000 000 integrator steps, so a step of 1e6 s
answers Discard, naming that bound, and the instance goes on from a restored
state. FMI 3.0 answers the same.
"""

import pytest

import valve_controller as vc
from test_fmi3 import fmu3_path  # noqa: F401  (fixture)

SAFE = 1000.0


def started(slave, dof, command):
    slave.start({"dof": dof}, valve_command=command)
    return slave


@pytest.mark.parametrize("dof", (1, 2))
@pytest.mark.parametrize("command", (1.0, 0.0))
def test_a_step_of_1000_s_works_and_equals_1_s_steps(fmu_path, dof, command):
    with vc.ConveyorSlave(fmu_path) as one, vc.ConveyorSlave(fmu_path) as many:
        started(one, dof, command).do_step(0.0, SAFE)
        started(many, dof, command)
        for k in range(int(SAFE)):
            many.do_step(float(k), 1.0)
        for name in ("phi1", "x_conv", "p1", "p2"):
            a, b = one.get(name), many.get(name)
            assert abs(a - b) <= 1e-6 * max(1.0, abs(b)), (name, a, b)
        assert one.get("bed") == many.get("bed")


def test_a_step_beyond_the_bound_is_discarded_and_a_restored_state_goes_on(fmu_path):
    with vc.ConveyorSlave(fmu_path) as slave:
        started(slave, 1, 1.0)
        state = slave.get_state()
        with pytest.raises(Exception, match="discard"):
            slave.slave.doStep(0.0, 1e6)
        assert slave.slave.getRealStatus(2) == 0.0  # fmi2LastSuccessfulTime
        slave.set_state(state)
        slave.free_state(state)
        slave.do_step(0.0, SAFE)
        assert slave.get("bed") > 100  # the valve stayed open: ~3.3 s a bed


def test_fmi2_discard_message_names_the_bound(fmu_path):
    with vc.ConveyorSlave(fmu_path, log_events=True) as slave:
        started(slave, 1, 1.0)
        with pytest.raises(Exception):
            slave.slave.doStep(0.0, 1e6)
        assert any("more than 2000000 integrator steps" in m for m in slave.log), slave.log[-3:]


def test_fmi3_discards_the_same_step(fmu3_path):  # noqa: F811
    with vc.ConveyorSlave3(fmu3_path, event_mode=False) as slave:
        started(slave, 1, 1.0)
        with pytest.raises(Exception, match="(?i)discard"):
            slave.slave.doStep(0.0, 1e6)

