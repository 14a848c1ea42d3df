"""The ShellConveyor FMU as an importing tool sees it: fmpy.

Checks the FMU's metadata, the paper's scenario for the four load cases and
both models against model documentation §8.2, independence of the communication step and
the flow and torque balances in the dwell. Reference numbers quoted from
the model documentation are marked as such; everything else is computed from parameters.
"""

import math

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

import conveyor_cases as cc

RUNS = [(dof, case) for dof in cc.DOFS for case in cc.CASE_NAMES]
RUN_IDS = [cc.run_name(dof, case) for dof, case in RUNS]

# Load cases ordered by the friction force F_f (100, 400, 1063, 4250 N).
CASES_BY_LOAD = sorted(cc.CASE_NAMES, key=cc.friction_force)

# Time after the end of the pass from which the dwell counts as settled.
DWELL_SETTLE = 0.2


def dwell_mask(result, params):
    """Samples of the dwell after the first pass, once the pass's transient has died out."""
    t = result["time"]
    return t >= cc.pass_end_time(result, params) + DWELL_SETTLE


def rel_to_range(a, b, reference):
    """Largest |a - b| relative to the range (max - min) of the reference signal."""
    span = np.ptp(reference)
    return float(np.max(np.abs(a - b)) / span)


# --- metadata ----------------------------------------------------------------

def test_validate_fmu(fmu_path):
    problems = validate_fmu(str(fmu_path))
    assert problems == [], "validate_fmu found problems:\n" + "\n".join(problems)


def test_variables_documented_and_units_declared(fmu_path):
    md = fmpy.read_model_description(str(fmu_path))
    units = {u.name: {d.name for d in u.displayUnits} for u in md.unitDefinitions}
    no_description = [v.name for v in md.modelVariables if not (v.description or "").strip()]
    no_unit, undeclared, bad_display = [], [], []
    for v in md.modelVariables:
        if v.type != "Real":
            continue
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        if not unit:
            no_unit.append(v.name)
        elif unit not in units:
            undeclared.append(f"{v.name} [{unit}]")
        elif v.displayUnit and v.displayUnit not in units[unit]:
            bad_display.append(f"{v.name} [{unit} -> {v.displayUnit}]")
    assert no_description == [], f"variables without a description: {no_description}"
    assert no_unit == [], f"Real variables without a unit: {no_unit}"
    assert undeclared == [], f"units not in UnitDefinitions: {undeclared}"
    assert bad_display == [], f"display units not declared for their unit: {bad_display}"


# --- the paper's scenario: kinematics of every run -----------------------------

@pytest.mark.parametrize("dof, case", RUNS, ids=RUN_IDS)
def test_one_pitch_per_pass(paper_runs, dof, case):
    result, params = paper_runs[(dof, case)]
    expected = cc.x_step(params)  # from i13, i_out, r10, n_slots
    assert abs(expected - 0.1885) < 1e-4, "parameters differ from model documentation §5"
    x_end = result["x_conv"][-1]
    assert abs(x_end - expected) <= 1e-6, f"x_conv(4 s) = {x_end:.9f} m, x_step = {expected:.9f} m"


@pytest.mark.parametrize("dof, case", RUNS, ids=RUN_IDS)
def test_velocity_rises_from_zero_and_returns(paper_runs, dof, case):
    result, params = paper_runs[(dof, case)]
    t, v = result["time"], result["v_conv"]
    t_end = cc.pass_end_time(result, params)
    assert math.isfinite(t_end) and t_end < cc.STOP_TIME, "the first pass does not end within 4 s"
    assert abs(v[0]) < 1e-9, f"v_conv(0) = {v[0]:.3g} m/s"
    i_max = int(np.argmax(v))
    assert v[i_max] > 0.05, f"max v_conv = {v[i_max]:.4g} m/s: the conveyor barely moves"
    assert 0.2 * t_end < t[i_max] < 0.8 * t_end, (
        f"max v_conv at {t[i_max]:.3f} s, not in the middle of the pass (ends {t_end:.3f} s)")
    # 0.1 s after the edge is many time constants of the 2-DOF shaft (b_t/k_t ~ 1.7 ms).
    after = t >= t_end + 0.1
    assert np.max(np.abs(v[after])) < 1e-6, (
        f"|v_conv| after the pass up to {np.max(np.abs(v[after])):.3g} m/s")
    assert np.min(v) > -1e-4, f"conveyor moves backwards: min v_conv = {np.min(v):.3g} m/s"


# --- model documentation §8.2 claims ------------------------------------------------------------

@pytest.mark.parametrize("dof", cc.DOFS)
def test_empty_clean_matches_reference(paper_runs, dof):
    result, params = paper_runs[(dof, "empty_clean")]
    s = cc.summarize(result, params)
    # model documentation §8.2, measured on two independent implementations at rtol 1e-8.
    assert s["p1_end_Pa"] == pytest.approx(2.00463e6, rel=5e-3), "p1 at 4 s"
    assert s["p1_max_Pa"] == pytest.approx(2.6385e6, rel=1e-3), "max p1 (start overshoot)"
    assert s["t_p1_max_s"] == pytest.approx(0.0705, abs=1e-3), "time of max p1"
    assert s["t_pass_end_s"] == pytest.approx(3.2912, abs=1e-3), "end of the first pass"
    assert s["v_max_m_s"] == pytest.approx(0.11588, rel=1e-3), "max v_conv"


@pytest.mark.parametrize("dof", cc.DOFS)
def test_full_dirty_matches_reference(paper_runs, dof):
    result, params = paper_runs[(dof, "full_dirty")]
    s = cc.summarize(result, params)
    # model documentation §8.2. The mid-pass maximum is broad with the 15 Hz supply ripple on
    # top, so its time is only defined to a fraction of the ripple period (67 ms).
    assert s["p1_max_Pa"] == pytest.approx(2.6693e6, rel=1e-3), "max p1 (mid-pass)"
    assert s["t_p1_max_s"] == pytest.approx(1.829, abs=0.01), "time of max p1"
    assert s["omega1_min_rad_s"] == pytest.approx(88.88, rel=1e-3), "min omega1 after 0.5 s"
    assert s["t_pass_end_s"] == pytest.approx(3.5323, abs=1e-3), "end of the first pass"


@pytest.mark.parametrize("dof", cc.DOFS)
def test_heavier_loads_raise_mid_pass_pressure(paper_runs, dof):
    p_mid = {case: cc.summarize(*paper_runs[(dof, case)])["p1_mid_pass_Pa"] for case in CASES_BY_LOAD}
    values = [p_mid[case] for case in CASES_BY_LOAD]
    assert all(np.diff(values) > 0), (
        "p1 at mid-pass does not rise with the load: "
        + ", ".join(f"{c} {p_mid[c] / 1e6:.4f} MPa" for c in CASES_BY_LOAD))
    # model documentation §8.2: full, dirty ~ 2.67 MPa at mid-pass.
    assert p_mid["full_dirty"] == pytest.approx(2.67e6, rel=5e-3)


@pytest.mark.parametrize("dof", cc.DOFS)
def test_motor_never_stalls_full_dirty(paper_runs, dof):
    result, _ = paper_runs[(dof, "full_dirty")]
    t, w = result["time"], result["omega1"]
    after_start = t >= 0.05  # the spool needs 40 ms to open
    assert np.all(w[after_start] > 0.0), f"omega1 drops to {np.min(w[after_start]):.4g} rad/s"


@pytest.mark.parametrize("dof", cc.DOFS)
def test_dwell_pressure_alike_for_all_cases(paper_runs, dof):
    # The common dwell of all cases: after the latest pass end (full, dirty).
    t = paper_runs[(dof, "empty_clean")][0]["time"]
    t_settled = max(cc.pass_end_time(*paper_runs[(dof, c)]) for c in cc.CASE_NAMES) + DWELL_SETTLE
    window = t >= t_settled
    assert window.sum() > 50, "no common dwell before 4 s"
    ref = paper_runs[(dof, "empty_clean")][0]["p1"][window]
    for case in cc.CASE_NAMES:
        p1 = paper_runs[(dof, case)][0]["p1"][window]
        worst = float(np.max(np.abs(p1 - ref) / ref))
        assert worst < 1e-3, f"{case}: dwell p1 differs from empty_clean by {worst:.3g} relative"


@pytest.mark.parametrize("case", cc.CASE_NAMES)
def test_two_dof_settles_to_one_dof(paper_runs, case):
    r1, params = paper_runs[(1, case)]
    r2, _ = paper_runs[(2, case)]
    assert np.allclose(r1["time"], r2["time"])
    # model documentation §3: with Table I's shaft the models differ by ~1e-5 relative
    # (1.9e-4 in v); allow 10x (5x for v).
    limits = {"x_conv": 1e-4, "omega1": 1e-4, "p1": 1e-4, "p2": 1e-4, "Q1": 1e-4, "M_M": 1e-4,
              "v_conv": 1e-3}
    errors = {name: rel_to_range(r2[name], r1[name], r1[name]) for name in limits}
    bad = {n: f"{e:.3g}" for n, e in errors.items() if not e <= limits[n]}
    assert not bad, f"2-DOF differs from 1-DOF (relative to range): {bad}"
    # After the pass both rest at the same state.
    dwell = dwell_mask(r1, params)
    for name in ("omega1", "p1", "p2", "Q1", "M_M"):
        rel = np.max(np.abs(r2[name][dwell] - r1[name][dwell]) / np.abs(r1[name][dwell]))
        assert rel < 1e-4, f"{name} in the dwell: 2-DOF differs from 1-DOF by {rel:.3g}"


# --- independence of the communication step ------------------------------------

STEP_SIGNALS = ("x_conv", "v_conv", "omega1", "p1", "p2", "M_M")
COMMON_DT = 1e-2


@pytest.mark.parametrize("dof, case", [(1, "empty_clean"), (2, "full_dirty")],
                         ids=["dof1_empty_clean", "dof2_full_dirty"])
def test_results_independent_of_step_size(conveyor, paper_runs, dof, case):
    runs = {h: conveyor.simulate(case, dof, output_interval=h) for h in (1e-4, 1e-2)}
    runs[1e-3] = paper_runs[(dof, case)][0]
    # Sample every run at the common grid 0, 0.01, ..., 4 s.
    common = {}
    for h, r in runs.items():
        stride = int(round(COMMON_DT / h))
        common[h] = r[::stride]
        n = int(round(cc.STOP_TIME / COMMON_DT)) + 1
        assert len(common[h]) == n, f"h = {h}: {len(r)} samples"
        assert np.allclose(common[h]["time"], np.linspace(0.0, cc.STOP_TIME, n), atol=1e-9, rtol=0)
    bad = []
    steps = sorted(runs)
    for name in STEP_SIGNALS:
        span = np.ptp(runs[1e-3][name])
        for i, ha in enumerate(steps):
            for hb in steps[i + 1:]:
                err = float(np.max(np.abs(common[ha][name] - common[hb][name])) / span)
                if not err <= 1e-5:
                    bad.append(f"{name}: h = {ha:g} vs {hb:g}: {err:.3g}")
    assert not bad, "results depend on the communication step (error / range):\n" + "\n".join(bad)


# --- balances in the dwell ----------------------------------------------------------------

@pytest.mark.parametrize("dof, case", RUNS, ids=RUN_IDS)
def test_dwell_steady_balances(paper_runs, dof, case):
    """Dwell, valve open: Q1 = q*omega1 + Z1*p1 and M_M = M_D within 1 %."""
    result, params = paper_runs[(dof, case)]
    dwell = dwell_mask(result, params)
    assert dwell.sum() > 50, "no settled dwell before 4 s"
    r = result[dwell]
    assert np.all(r["valve_opening"] > 1.0 - 1e-9), "valve not fully open in the dwell"
    q = params["V_G"] / (2.0 * math.pi)
    flow = np.max(np.abs(r["Q1"] - (q * r["omega1"] + params["Z1"] * r["p1"])) / np.abs(r["Q1"]))
    assert flow < 0.01, f"flow balance of line 1 off by {flow:.3g} relative"
    # In the dwell i3 = 0: no load, no inertia variation, no shaft reaction.
    torque = np.max(np.abs(r["M_M"] - r["M_D"]) / np.abs(r["M_M"]))
    assert torque < 0.01, f"torque balance off by {torque:.3g} relative"


@pytest.mark.parametrize("dof, case", RUNS, ids=RUN_IDS)
def test_dwell_dynamic_balances(paper_runs, dof, case):
    """The same balances with the storage terms C1*dp1/dt and I_M1*domega1/dt.

    The supply ripple leaves ~1e-3 in the steady balances; with the storage
    terms (central differences) the residual is ~1e-5, so 1e-3 catches a
    missing leakage Z1*p1 (~4e-3 of Q1) or a missing damping torque.
    """
    result, params = paper_runs[(dof, case)]
    t = result["time"]
    dp1 = np.gradient(result["p1"], t)
    dw = np.gradient(result["omega1"], t)
    dwell = dwell_mask(result, params)
    dwell[-1] = False  # one-sided difference at the end
    r = result[dwell]
    q = params["V_G"] / (2.0 * math.pi)
    flow = r["Q1"] - q * r["omega1"] - params["Z1"] * r["p1"] - params["C1"] * dp1[dwell]
    flow_rel = float(np.max(np.abs(flow) / np.abs(r["Q1"])))
    assert flow_rel < 1e-3, f"dynamic flow balance of line 1 off by {flow_rel:.3g} relative"
    torque = r["M_M"] - r["M_D"] - params["I_M1"] * dw[dwell]
    torque_rel = float(np.max(np.abs(torque) / np.abs(r["M_M"])))
    assert torque_rel < 1e-3, f"dynamic torque balance off by {torque_rel:.3g} relative"
