"""What importers read from the model descriptions, measured on the binary.

- ModelStructure dependencies: every output, derivative and initial unknown
  is measured by perturbing every known (inputs, states, time; in
  Initialization Mode the inputs, time and the exact parameters) at several
  operating points, and the declared lists of both XMLs must equal what
  changes. Generic over the variable list: a new output is measured too.
- reinit: exactly the states the event update changes are declared so.
- min/max: what the FMU refuses lies outside the declared bounds or on them.
- The FMI 2.0 logger's format string is the message (a ctypes logger that
  reads no varargs sees the text).
"""

import ctypes
import os
import xml.etree.ElementTree as ET

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Real

# Operating points of the run: parameters, time and states (by state name).
# Mid-pass (a roller in its slot), fast and slow (the friction's tanh is not
# saturated), the source's flow limit active in one of them.
POINTS = [
    ({"dof": 1}, {}, 0.3, dict(phi1=100.0, omega1=40.0, p1=4e6, p2=1.2e6, valve_opening=0.6)),
    ({"dof": 2}, {}, 0.7, dict(phi1=150.0, omega1=35.0, p1=3e6, p2=1e6, shaft_twist=2e-4,
                               shaft_twist_rate=0.05, valve_opening=1.0)),
    ({"dof": 2}, {"Q_G_max": 5e-5, "M_hand": 3.0}, 1.1, dict(phi1=60.0, omega1=1e-3, p1=2e6, p2=9e5,
                                                            shaft_twist=-1e-4, shaft_twist_rate=-0.01,
                                                            valve_opening=-0.4)),
    ({"dof": 1}, {}, 2.0, dict(phi1=250.0, omega1=-2e-3, p1=1e6, p2=3e6, valve_opening=-1.0)),
    ({"dof": 1}, {"Q_G_max": 5e-5}, 2.5, dict(phi1=200.0, omega1=40.0, p1=2e6, p2=1e6, valve_opening=0.8)),
]


@pytest.fixture(scope="module")
def fmu(fmu_path):
    return read_model_description(str(fmu_path)), extract(str(fmu_path))


@pytest.fixture(scope="module")
def fmi3_description(fmu_path):
    return read_model_description(str(fmu_path.with_name("ShellConveyor-fmi3.fmu")))


def by_name(description):
    return {v.name: v for v in description.modelVariables}


def quiet(environment, instance_name, status, category, message):
    pass


def instance(fmu, name="conformance", logger=quiet):
    """An ME instance with a plain ctypes logger of its own: fmpy's default
    one goes through a native proxy whose single global slot another test's
    addLoggerProxy may have pointed at a logger that no longer exists."""
    description, directory = fmu
    model = FMU2Model(guid=description.guid, unzipDirectory=directory, modelIdentifier="ShellConveyor",
                      instanceName=name)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = ctypes.cast(None, type(callbacks.allocateMemory))
    callbacks.freeMemory = ctypes.cast(None, type(callbacks.freeMemory))
    model._keep = callbacks  # the FMU keeps the pointer
    model.instantiate(callbacks=callbacks, loggingOn=logger is not quiet)
    return model


def set_values(model, variables, values):
    for name, value in values.items():
        v = variables[name]
        if v.type == "Integer":
            model.setInteger([v.valueReference], [int(value)])
        else:
            model.setReal([v.valueReference], [float(value)])


def read(model, unknowns):
    """Values of the unknowns (fmpy variables), by name."""
    values = {}
    for v in unknowns:
        getter = {"Real": model.getReal, "Integer": model.getInteger, "Boolean": model.getBoolean}[v.type]
        values[v.name] = getter([v.valueReference])[0]
    return values


def states_of(description):
    return [d.variable.derivative for d in description.derivatives]


def bump(value, large):
    step = (0.1 if large else 1e-6) * max(abs(value), 1e-3)
    return value + step


def run_unknowns(description):
    return [u.variable for u in description.outputs] + [d.variable for d in description.derivatives]


def measured_run_dependencies(fmu):
    """Unknown name -> set of known names that change it, over all POINTS."""
    description, _ = fmu
    variables = by_name(description)
    states = states_of(description)
    unknowns = run_unknowns(description)
    inputs = [v for v in description.modelVariables if v.causality == "input"]
    found = {u.name: set() for u in unknowns}

    def at(parameters, inputs_set, t, x, change=None):
        """The unknowns at one point, with one known changed."""
        model = instance(fmu)
        model.setupExperiment(startTime=0.0)
        set_values(model, variables, {**parameters, **inputs_set})
        model.enterInitializationMode()
        model.exitInitializationMode()
        model.newDiscreteStates()
        kind, name, large = change or (None, None, False)
        if kind == "discrete":
            # A discrete input changes in Event Mode, with the event iteration.
            v = variables[name]
            model.setReal([v.valueReference], [-model.getReal([v.valueReference])[0]])
        model.newDiscreteStates()
        model.enterContinuousTimeMode()
        values = [x.get(s.name, 0.0) for s in states]
        if kind == "state":
            i = [s.name for s in states].index(name)
            values[i] = bump(values[i], large)
        model.setTime(bump(t, large) if kind == "time" else t)
        model.setContinuousStates((fmi2Real * len(values))(*values), len(values))
        if kind == "input":
            v = variables[name]
            model.setReal([v.valueReference], [bump(model.getReal([v.valueReference])[0], large)])
        result = read(model, unknowns)
        model.terminate()
        model.freeInstance()
        return result

    for parameters, inputs_set, t, x in POINTS:
        base = at(parameters, inputs_set, t, x)
        changes = [("time", "time", large) for large in (False, True)]
        changes += [("state", s.name, large) for s in states for large in (False, True)]
        for v in inputs:
            if v.variability == "discrete":
                changes.append(("discrete", v.name, True))
            else:
                changes += [("input", v.name, large) for large in (False, True)]
        for change in changes:
            if parameters["dof"] == 1 and change[1].startswith("shaft_"):
                continue  # no shaft in the rigid model: its entries stay 0
            changed = at(parameters, inputs_set, t, x, change)
            for name, value in changed.items():
                if value != base[name]:
                    found[name].add(change[1])
    return found


# Base points of Initialization Mode: the start values; a roller inside its
# slot at phi1 = 0 with the crank and the valve set; the second roller in
# its slot, the valve centred; both models each.
INITIAL_BASES = [
    {},
    {"alpha0": -0.8, "M_hand": 2.0, "valve_command": -0.5, "I_gears2": 1e-4, "I_a": 1e-4},
    {"alpha0": 2.64, "valve_command": 0.0, "M_hand": -1.0},
]


def measured_initial_dependencies(fmu):
    description, _ = fmu
    variables = by_name(description)
    unknowns = [u.variable for u in description.initialUnknowns]
    knowns = [v for v in description.modelVariables
              if v.causality in ("input", "independent") or v.initial == "exact"]
    found = {u.name: set() for u in unknowns}
    integer_steps = {"dof": {1: 2, 2: 1}, "n_slots": {6: 5}, "n_rollers": {2: 1}}

    def at(base, known=None, large=False):
        model = instance(fmu)
        start = 0.01 if known is not None and known.causality == "independent" else 0.0
        model.setupExperiment(startTime=start)
        set_values(model, variables, base)
        if known is not None and known.causality != "independent":
            current = base.get(known.name, float(known.start))
            if known.type == "Integer":
                value = integer_steps[known.name][int(current)]
            elif known.variability == "discrete":
                value = -current if current != 0 else 1.0
            elif large:
                value = 0.5 * current if current != 0 else 1e-2
            else:
                value = current * (1 + 1e-3) if current != 0 else 1e-6
            set_values(model, variables, {known.name: value})
        model.enterInitializationMode()
        result = read(model, unknowns)
        model.freeInstance()
        return result

    for dof in (1, 2):
        for base in INITIAL_BASES:
            base = {**base, "dof": dof}
            reference = at(base)
            for known in knowns:
                for large in (False, True):
                    for name, value in at(base, known, large).items():
                        if value != reference[name]:
                            found[name].add(known.name)
    return found


def declared(unknown, knowns):
    """Declared dependencies by name; none declared means every known."""
    if unknown.dependencies is None:
        return set(knowns)
    return {d.name for d in unknown.dependencies}


def compare(description, section, measured, knowns):
    wrong = {}
    for unknown in section:
        name = unknown.variable.name
        if declared(unknown, knowns) != measured[name]:
            wrong[name] = dict(declared=sorted(declared(unknown, knowns)), measured=sorted(measured[name]))
    return wrong


def test_the_declared_dependencies_are_the_measured_ones_in_both_descriptions(fmu, fmi3_description):
    description, _ = fmu
    run = measured_run_dependencies(fmu)
    initial = measured_initial_dependencies(fmu)
    run_knowns = [v.name for v in description.modelVariables if v.causality in ("input", "independent")]
    run_knowns += [s.name for s in states_of(description)]
    initial_knowns = [v.name for v in description.modelVariables
                      if v.causality in ("input", "independent") or v.initial == "exact"]
    for md in (description, fmi3_description):
        sections = [(md.outputs, run, run_knowns), (md.derivatives, run, run_knowns),
                    (md.initialUnknowns, initial, initial_knowns)]
        for section, measured, knowns in sections:
            assert compare(md, section, measured, knowns) == {}, md.fmiVersion
    # The physics, independently: the source and the guides reach these
    # outputs directly, nothing else does (the rest goes through the states).
    feed_through = {name for name, ks in run.items() if set(ks) - {s.name for s in states_of(description)}
                    and name in {u.variable.name for u in description.outputs}}
    assert {"pG", "Q1", "Q2", "Q_G", "F_f", "M_Z", "a_conv", "M_TORZ", "P_hand"} <= feed_through
    assert {"x_conv", "v_conv", "phi1", "omega1", "p1", "p2", "valve_opening", "engaged", "passes"}.isdisjoint(
        feed_through)
    assert "time" in run["der(p1)"] and "valve_command" in run["der(valve_opening)"]


def test_exactly_the_states_the_event_update_changes_are_declared_reinit(fmu):
    description, directory = fmu
    states = states_of(description)
    model = instance(fmu, "reinit")
    model.setupExperiment(startTime=0.0)
    model.enterInitializationMode()
    model.exitInitializationMode()
    *_, time_event_defined, t = model.newDiscreteStates()
    assert time_event_defined, "the spool's arrival at the command"
    model.enterContinuousTimeMode()
    changed = set()
    # Through the spool's time event: the integrator lands a hair off u = 1.
    x = (fmi2Real * len(states))()
    model.getContinuousStates(x, len(states))
    opening = [s.name for s in states].index("valve_opening")
    x[opening] = 1.0 - 5e-16
    model.setTime(t)
    model.setContinuousStates(x, len(states))
    model.enterEventMode()
    before = list(x)
    values_changed = model.newDiscreteStates()[3]
    model.getContinuousStates(x, len(states))
    assert values_changed
    changed |= {states[i].name for i in range(len(states)) if x[i] != before[i]}
    assert changed == {"valve_opening"}
    # Read from the XML itself: fmpy drops reinit for FMI 2.0.
    xml = ET.parse(os.path.join(directory, "modelDescription.xml"))
    reinit = {sv.get("name") for sv in xml.iter("ScalarVariable")
              if any(child.get("reinit") == "true" for child in sv)}
    assert reinit == changed


def test_what_the_fmu_refuses_lies_outside_the_declared_bounds(fmu):
    description, _ = fmu
    for v in description.modelVariables:
        if v.causality not in ("parameter", "input") or v.type not in ("Real", "Integer") or v.start is None:
            continue
        start = float(v.start)
        low = float(v.min) if v.min is not None else -float("inf")
        high = float(v.max) if v.max is not None else float("inf")
        for value in sorted({-abs(start) - 1.0, -abs(start), 0.0, -1.0}):
            model = instance(fmu, f"bounds-{v.name}")
            model.setupExperiment(startTime=0.0)
            status_ok = True
            try:
                # The 2-DOF model uses every parameter.
                set_values(model, by_name(description), {"dof": 2} if v.name != "dof" else {})
                set_values(model, by_name(description), {v.name: value})
                model.enterInitializationMode()
                model.exitInitializationMode()
            except FMICallException:
                status_ok = False
            read_back = (model.getInteger if v.type == "Integer" else model.getReal)([v.valueReference])[0]
            model.freeInstance()
            taken = status_ok and read_back == value
            if not taken:
                assert value < low or value > high or value in (low, high), (v.name, value, low, high)
            elif value < low or value > high:
                pytest.fail(f"{v.name} = {value} is outside [{low}, {high}] yet taken as it is")


def test_a_logger_that_reads_no_varargs_sees_the_message(fmu):
    lines = []

    def logger(environment, instance_name, status, category, message):
        lines.append(message.decode())

    model = instance(fmu, "plain-logger", logger)
    with pytest.raises(FMICallException):
        model.setReal([99999], [1.0])
    model.freeInstance()
    assert any("unknown value reference 99999" in line for line in lines), lines
    # A '%' in the text comes doubled in the format, as printf wants it.
    model = instance(fmu, "percent%d", logger)
    model.setDebugLogging(True, ["100%"])
    model.freeInstance()
    assert any('unknown log category "100%%"' in line for line in lines), lines
