"""dist/ShellConveyor.ssp in three SSP engines: libcosim, Ecos and fmpy's master.

Each engine loads the archive built by scripts/make_ssp.py and runs a load
case with the valve open for 4 s at h = 1e-3 (scripts/run_ssp.py). The
results are compared with the FMU alone, driven step by step through fmpy's
FMU2Slave with the load case's values of model documentation §5
(conveyor_cases.LOAD_CASES), and checked against the kinematics: the
conveyor moves, and wherever no roller is in a slot it rests at
passes x pitch, pitch = 2*pi*r10*i_out/n (MODEL.md: r10 = 0.09 m, i_out = 2,
n = 6).
"""

from __future__ import annotations

import math
import shutil
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

REPO_ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO_ROOT / "scripts"))

import conveyor_cases as cc  # noqa: E402
import make_ssp  # noqa: E402
import run_ssp  # noqa: E402

STOP, H = 4.0, 1e-3
PITCH = 2 * math.pi * 0.09 * 2 / 6
COMPARED = ("p1", "p2", "omega1", "x_conv")


@pytest.fixture(scope="module")
def ssp(tmp_path_factory, fmu_path):
    return make_ssp.make_ssp(fmu_path, make_ssp.DEFAULT_SSV_DIR, tmp_path_factory.mktemp("ssp") / "ShellConveyor.ssp")


@pytest.fixture(scope="module")
def reference(fmu_path):
    """(case, dof) -> the FMU alone through FMU2Slave, sampled after each step."""
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(str(fmu_path))

    @lru_cache(maxsize=None)
    def run(case: str, dof: int, m_conveyor: float | None = None) -> dict:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="reference")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.setInteger([vr["dof"]], [dof])
        values = dict(cc.LOAD_CASES[case])
        if m_conveyor is not None:
            values["m_conveyor"] = m_conveyor
        for name, value in values.items():
            fmu.setReal([vr[name]], [value])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        n = round(STOP / H)
        out = {name: np.empty(n) for name in COMPARED + ("F_f",)}
        out["passes"], out["engaged"] = np.empty(n, dtype=int), np.empty(n, dtype=bool)
        for k in range(n):
            fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
            for name in COMPARED + ("F_f",):
                out[name][k] = fmu.getReal([vr[name]])[0]
            out["passes"][k] = fmu.getInteger([vr["passes"]])[0]
            out["engaged"][k] = fmu.getBoolean([vr["engaged"]])[0]
        fmu.terminate()
        fmu.freeInstance()
        return out

    yield run
    shutil.rmtree(unzipdir, ignore_errors=True)


@pytest.mark.parametrize("dof", (1, 2))
@pytest.mark.parametrize("case", make_ssp.CASES)
@pytest.mark.parametrize("engine", run_ssp.ENGINES)
def test_engine_runs_the_load_case(engine, case, dof, ssp, reference):
    r = run_ssp.run(engine, ssp, case, STOP, H, {"dof": dof} if dof != 1 else None)
    ref = reference(case, dof)
    assert r["time"][-1] == pytest.approx(STOP, abs=1e-12) and len(r["time"]) == round(STOP / H)

    # The engine applied the case: F_f = f*F_N of model documentation §5.
    assert r["F_f"] == pytest.approx(np.full(len(r["F_f"]), cc.friction_force(case)), rel=1e-12)

    # It agrees with the FMU alone.
    for name in COMPARED:
        scale = np.ptp(ref[name])
        assert scale > 0, name
        err = np.max(np.abs(r[name] - ref[name]))
        assert err <= 1e-9 * scale, f"{engine} {case} dof {dof}: {name} off by {err:g} (range {scale:g})"
    np.testing.assert_array_equal(r["passes"], ref["passes"])
    np.testing.assert_array_equal(r["engaged"], ref["engaged"])

    # Kinematics: one pass in 4 s (one pass takes about 3.3 s), forwards,
    # and at rest on a bed wherever the cross holds the conveyor.
    assert r["passes"][-1] == 1
    assert np.all(np.diff(r["x_conv"]) > -1e-9)
    held = ~r["engaged"]
    assert held.any() and r["engaged"].any()
    np.testing.assert_allclose(r["x_conv"][held], r["passes"][held] * PITCH, rtol=0, atol=1e-6)
    moving = r["engaged"]
    assert np.all(r["x_conv"][moving] > r["passes"][moving] * PITCH - 1e-6)
    assert np.all(r["x_conv"][moving] < (r["passes"][moving] + 1) * PITCH + 1e-6)


@pytest.mark.parametrize("dof", (1, 2))
def test_the_comparison_sees_the_mass(reference, dof):
    """F_f shows f and F_N arrived; the trajectories show the mass: the full
    conveyor with the empty one's mass is off by far more than 1e-9 of range."""
    full = reference("full_clean", dof)
    light = reference("full_clean", dof, cc.LOAD_CASES["empty_clean"]["m_conveyor"])
    for name in COMPARED:
        assert np.max(np.abs(full[name] - light[name])) > 1e-5 * np.ptp(full[name]), name


def test_engines_agree_on_a_dirty_case(ssp):
    """The three engines against each other, where the cases differ most (full, dirty, 2-DOF)."""
    runs = {e: run_ssp.run(e, ssp, "full_dirty", STOP, H, {"dof": 2}) for e in run_ssp.ENGINES}
    base = runs["libcosim"]
    for engine, r in runs.items():
        for name in COMPARED:
            assert np.max(np.abs(r[name] - base[name])) <= 1e-9 * np.ptp(base[name]), (engine, name)
        np.testing.assert_array_equal(r["passes"], base["passes"])


def test_fmpy_master_moves_the_conveyor_without_inputs(ssp):
    """fmpy drives every declared input connector with 0; the SSD declares none.

    With no input and no parameter set the default variant (empty_clean,
    the FMU's own start values) runs with the valve open: one pass.
    """
    from fmpy.ssp.simulation import simulate_ssp
    r = simulate_ssp(str(ssp), stop_time=STOP - H / 2, step_size=H)
    assert abs(r["ShellConveyor.x_conv"][-1] - PITCH) < 1e-6
    assert r["ShellConveyor.passes"][-1] == 1
    assert r["ShellConveyor.F_f"][-1] == pytest.approx(100.0, rel=1e-12)


@pytest.mark.parametrize("case", ("empty_clean", "full_clean"))
def test_libcosim_runs_the_archive_itself(case, ssp, tmp_path):
    """libcosim takes the .ssp as it is and applies its default variant's binding."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    archive = run_ssp.case_archive(ssp, case, tmp_path)
    ex = CosimExecution.from_ssp_file(str(archive), step_size=1_000_000)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    index = ex.slave_index_from_instance_name(make_ssp.COMPONENT)
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(index)}
    assert ex.simulate_until(round(STOP * 1e9))
    x, f_f = obs.last_real_values(index, [vr["x_conv"], vr["F_f"]])
    assert f_f == pytest.approx(cc.friction_force(case), rel=1e-12)
    assert obs.last_integer_values(index, [vr["passes"]]) == [1]
    assert abs(x - PITCH) < 1e-6


def readme_examples(start: str, end: str, first_lines: list, ssp: Path, tmp_path, monkeypatch, capsys) -> list:
    """Runs the README's Python blocks between the headings `start` and `end`
    (checked by their first lines) in a folder with `ssp` in dist/ and its
    full_dirty variant as out/<prefix>full_dirty.ssp; the numbers each printed."""
    import re
    text = (REPO_ROOT / "README.md").read_text()
    section = text[text.index(start):]
    section = section[:section.index(end, len(start))]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert [b.splitlines()[0] for b in blocks] == first_lines
    (tmp_path / "dist").mkdir()
    shutil.copy(ssp, tmp_path / "dist" / ssp.name)
    prefix = "" if ssp.name == make_ssp.DEFAULT_OUT.name else "cycle_"
    make_ssp.select_variant(ssp, "full_dirty", tmp_path / "out" / f"{prefix}full_dirty.ssp")
    monkeypatch.chdir(tmp_path)
    printed = []
    for block in blocks:
        capsys.readouterr()
        exec(compile(block, "README.md", "exec"), {})
        numbers = [float(v) for v in re.findall(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", capsys.readouterr().out)]
        assert len(numbers) == 2, (block.splitlines()[0], numbers)
        printed.append(numbers)
    return printed


def test_readme_systems_examples_run(ssp, tmp_path, monkeypatch, capsys):
    """The README's Python examples for the three engines run as written and
    print x_conv at one pitch and F_f of full_dirty."""
    for x, f_f in readme_examples("## Systems", "### Load cases", [
            "# libcosim: times and step sizes in nanoseconds", "# Ecos",
            "# fmpy: simulate_ssp wants hierarchical names, <component>.<variable>"], ssp, tmp_path, monkeypatch, capsys):
        assert abs(x - PITCH) < 1e-6 and f_f == pytest.approx(cc.friction_force("full_dirty"))


# --- dist/LoadingCycle.ssp: the conveyor under the valve controller ------------------
#
# The program is the controller FMU's default (its start values): N passes
# forwards with a pause P between them, sampled every h. Each engine's run is
# checked on its own (cycle_problems) and against the other engines and the
# event-exact Python controller (scripts/valve_controller.py, which locates
# each lock to 1e-6 s by rollback and closes the valve right there).
#
# The bound against the event-exact controller. In an engine at step h the
# lock of pass n at T'_n shows at the next communication point t_n, with
# 0 <= t_n - T'_n < h (t_n is the pass end read from the results); the
# controller samples it there and its command 0 reaches the conveyor one
# step later, at t_n + h; the pause counts from that sample, so the valve
# reopens at t_n + h + P. The valve is thus closed for P as with the
# event-exact controller, but it closes, and so reopens, up to delta = 2h
# later after the lock. Pass n + 1 starts from rest on the same bed; the
# crank turned on in the dwell while the valve was still open, a turn the
# next pass then does not need. So a cycle moves the next lock by at most
# delta either way: |T'_{n+1} - T_{n+1}| <= |T'_n - T_n| + delta. The first
# pass starts when the command 1 first reaches the conveyor: at 0, or at h
# in a master that steps first with every input at 0 (fmpy), so
# |T'_1 - T_1| <= h. Summed, with the reading on the grid:
#     |t_n - T_n| <= h + (n - 1) * 2h + h = 2n * h.
# Between engines the pass ends may differ by one step per pass so far
# (a master that orders its calls differently sees a pass one step later).

CYCLE_CASES = ("empty_clean", "full_dirty")  # the lightest and the heaviest
X_TOL = 1e-6


@pytest.fixture(scope="module")
def cycle_ssp(tmp_path_factory, fmu_path, controller_path):
    return make_ssp.make_loading_cycle(fmu_path, controller_path, make_ssp.DEFAULT_SSV_DIR,
                                       tmp_path_factory.mktemp("cycle") / "LoadingCycle.ssp")


@pytest.fixture(scope="module")
def program(controller_path):
    """(n_passes, pause) of the controller's default program, its start values."""
    fmu = make_ssp.Fmu(controller_path)
    assert float(fmu.start("sample_period")) == H, "the checks assume a sample at every step"
    return int(fmu.start("n_passes")), float(fmu.start("pause"))


@pytest.fixture(scope="module")
def cycle_run(cycle_ssp):
    @lru_cache(maxsize=None)
    def run(engine: str, case: str, dof: int) -> dict:
        return run_ssp.run(engine, cycle_ssp, case, None, H, {"dof": dof} if dof != 1 else None)
    return run


@pytest.fixture(scope="module")
def exact_ends(cycle_ssp):
    """(case, dof) -> the event-exact controller's pass ends (valve closed there)."""
    @lru_cache(maxsize=None)
    def ends(case: str, dof: int) -> tuple:
        return tuple(run_ssp.run_python(cycle_ssp, case, H, {"dof": dof}).switch_times)
    return ends


def cycle_problems(r: dict, exact: tuple, n_passes: int, pause: float, h: float = H) -> list:
    """What is wrong with a run of the stop-and-go program (empty: nothing)."""
    problems = []
    ends = run_ssp.pass_ends(r)
    if len(ends) != n_passes or r["passes"][-1] != n_passes or len(exact) != n_passes:
        return [f"{len(ends)} pass ends in the run, {len(exact)} in the event-exact one, "
                f"passes = {r['passes'][-1]} at {r['time'][-1]:g} s; the program has {n_passes}"]
    # At rest on a bed wherever the cross holds the conveyor, and held wherever the valve is closed.
    locked = r["locked"]
    rest = np.max(np.abs(r["x_conv"][locked] - r["bed"][locked] * PITCH))
    if rest > X_TOL:
        problems.append(f"held off a bed position by {rest:.3g} m")
    closed = r["valve_command"] == 0.0
    if not np.all(locked[closed]) or not np.all(r["bed"][closed] == r["passes"][closed]):
        problems.append("the valve is closed off a bed")
    # Closed at the next communication point after each pass end, open again after the pause.
    switches = run_ssp.command_switches(r["time"], r["valve_command"])
    if [c for _, c in switches] != [0.0, 1.0] * (n_passes - 1) + [0.0]:
        return problems + [f"valve switches {switches}"]
    closes, reopens = [t for t, c in switches if c == 0.0], [t for t, c in switches if c == 1.0]
    for n, (end, close) in enumerate(zip(ends, closes), 1):
        if not 0 < close - end <= h * (1 + 1e-6):
            problems.append(f"pass {n} ended at {end} s, the valve closed at {close} s")
    for close, reopen in zip(closes, reopens):
        if abs(reopen - close - pause) > h / 2:
            problems.append(f"closed at {close} s for {reopen - close} s, the pause is {pause} s")
    for n, (end, t_exact) in enumerate(zip(ends, exact), 1):
        if abs(end - t_exact) > 2 * n * h * (1 + 1e-6):
            problems.append(f"pass {n}: ends at {end} s, event-exact at {t_exact:.6f} s, beyond 2n*h")
    return problems


@pytest.mark.parametrize("dof", (1, 2))
@pytest.mark.parametrize("case", CYCLE_CASES)
@pytest.mark.parametrize("engine", run_ssp.ENGINES)
def test_engine_runs_the_loading_cycle(engine, case, dof, cycle_run, exact_ends, program):
    n_passes, pause = program
    r = cycle_run(engine, case, dof)
    assert r["time"][-1] == pytest.approx(20.0, abs=1e-12), "the SSD's DefaultExperiment: 20 s"
    assert n_passes >= 2, "the default program stops and goes"
    # The engine applied the case to the conveyor.
    assert r["F_f"] == pytest.approx(np.full(len(r["F_f"]), cc.friction_force(case)), rel=1e-12)
    assert cycle_problems(r, exact_ends(case, dof), n_passes, pause) == []
    assert np.all(np.diff(r["x_conv"]) > -1e-9)


@pytest.mark.parametrize("dof", (1, 2))
@pytest.mark.parametrize("case", CYCLE_CASES)
def test_engines_agree_on_the_loading_cycle(case, dof, cycle_run):
    ends = {e: run_ssp.pass_ends(cycle_run(e, case, dof)) for e in run_ssp.ENGINES}
    base = ends["libcosim"]
    for engine, t in ends.items():
        assert len(t) == len(base), (engine, t, base)
        n = np.arange(1, len(base) + 1)
        assert np.all(np.abs(t - base) <= n * H * (1 + 1e-6)), (engine, t, base)


def test_the_cycle_sees_dof_and_case(cycle_run):
    """dof and the load case reach the conveyor: the runs differ beyond the tolerances above."""
    base = cycle_run("libcosim", "full_dirty", 1)
    for other in (cycle_run("libcosim", "full_dirty", 2), cycle_run("libcosim", "empty_clean", 1)):
        assert np.max(np.abs(other["p1"] - base["p1"])) > 1e-6 * np.ptp(base["p1"])
    heavy, light = run_ssp.pass_ends(base), run_ssp.pass_ends(cycle_run("libcosim", "empty_clean", 1))
    assert np.all(heavy - light > 2 * H), "the full, dirty conveyor is slower"


@pytest.mark.parametrize("dropped", ("bed", "valve_command"))
def test_a_wrong_wiring_is_caught(dropped, fmu_path, controller_path, tmp_path, exact_ends, program):
    """Without the conveyor's bed the controller never sees a pass end; without
    its command the conveyor's valve stays at its start value, open. Either way
    the conveyor runs past the program's passes, and the checks say so."""
    wiring = [c for c in make_ssp.CYCLE_CONNECTIONS if c.end_connector != dropped]
    assert len(wiring) == len(make_ssp.CYCLE_CONNECTIONS) - 1
    ssp = make_ssp.make_loading_cycle(fmu_path, controller_path, make_ssp.DEFAULT_SSV_DIR,
                                      tmp_path / "miswired.ssp", wiring)
    r = run_ssp.run("libcosim", ssp, "empty_clean", None, H)
    problems = cycle_problems(r, exact_ends("empty_clean", 1), *program)
    assert problems and "pass ends" in problems[0], problems
    assert r["passes"][-1] > program[0]


def test_readme_loading_cycle_examples_run(cycle_ssp, tmp_path, monkeypatch, capsys):
    """The README's loading-cycle examples for the three engines run as written
    and print x_conv at three pitches and 3 passes."""
    for x, passes in readme_examples("### The loading cycle: LoadingCycle.ssp", "\n## ", [
            "# libcosim: the loading cycle, 20 s", "# Ecos: the loading cycle",
            "# fmpy: the loading cycle; the case's parameters by hierarchical names"],
            cycle_ssp, tmp_path, monkeypatch, capsys):
        assert abs(x - 3 * PITCH) < 1e-6 and passes == 3


def test_a_late_controller_is_caught(cycle_ssp, exact_ends, program):
    """A controller that samples every 5 steps closes the valve up to 5 steps
    after a pass end: the checks see it."""
    r = run_ssp.run("libcosim", cycle_ssp, "empty_clean", None, H, {"ValveController.sample_period": 5 * H})
    problems = cycle_problems(r, exact_ends("empty_clean", 1), *program)
    assert any("the valve closed at" in p for p in problems), problems
