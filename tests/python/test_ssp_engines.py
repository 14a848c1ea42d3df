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


def test_readme_systems_examples_run(ssp, tmp_path, monkeypatch, capsys):
    """The README's Python examples for the three engines run as written and
    print x_conv at one pitch and F_f of full_dirty."""
    import re
    text = (REPO_ROOT / "README.md").read_text()
    section = text[text.index("## Systems"):text.index("### Load cases")]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert [b.splitlines()[0] for b in blocks] == ["# libcosim: times and step sizes in nanoseconds", "# Ecos",
                                                   "# fmpy: simulate_ssp wants hierarchical names, <component>.<variable>"]
    (tmp_path / "dist").mkdir()
    shutil.copy(ssp, tmp_path / "dist" / "ShellConveyor.ssp")
    make_ssp.select_variant(ssp, "full_dirty", tmp_path / "out" / "full_dirty.ssp")
    monkeypatch.chdir(tmp_path)
    for block in blocks:
        capsys.readouterr()
        exec(compile(block, "README.md", "exec"), {})
        numbers = [float(v) for v in re.findall(r"[-+]?\d+\.\d+(?:e[-+]?\d+)?", capsys.readouterr().out)]
        assert len(numbers) == 2, (block.splitlines()[0], numbers)
        assert abs(numbers[0] - PITCH) < 1e-6 and numbers[1] == pytest.approx(cc.friction_force("full_dirty"))
