"""The external valve controller (scripts/valve_controller.py) on the FMU.

The controller opens the valve, closes it at the located end of each roller
pass (rollback with getFMUstate/setFMUstate and bisection), waits a loading
pause and reopens. These tests check what the conveyor and the FMU must do
under that control (model documentation §8.3) and that the master's results do not
depend on its communication grid.

Runs (per dof, all empty_clean):
  main:  3 passes, pause 2 s, step 1e-3
  grid:  2 passes, pause 0.5 s, steps 1e-2, 1e-3, 1e-4
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))

import valve_controller as vc  # noqa: E402

DOFS = (1, 2)
MAIN = {"passes": 3, "pause": 2.0, "step": 1e-3}
GRID_PASSES, GRID_PAUSE = 2, 0.5
GRID_STEPS = (1e-2, 1e-3, 1e-4)

X_TOL = 1e-6          # m, rest position
P_MIN = -1e5          # Pa, no pressure below -0.1 MPa
T_SWITCH_AGREE = 3e-6  # s, located switching time on two grids


@pytest.fixture(scope="module")
def fmu(fmu_path):
    """(unzipdir, model description), extracted once for this module."""
    md = read_model_description(str(fmu_path))
    unzipdir = extract(str(fmu_path))
    yield fmu_path, unzipdir, md
    import shutil
    shutil.rmtree(unzipdir, ignore_errors=True)


def _slave(fmu, **kw):
    fmu_path, unzipdir, md = fmu
    return vc.ConveyorSlave(fmu_path, unzipdir=unzipdir, model_description=md, **kw)


@pytest.fixture(scope="module")
def runs(fmu):
    """Controller runs, computed on first use and cached: key (dof, step, passes, pause)."""
    cache = {}

    def get(dof, step, passes, pause):
        key = (dof, step, passes, pause)
        if key not in cache:
            slave = _slave(fmu)
            res = vc.run(dof=dof, step=step, passes=passes, pause=pause, slave=slave)
            cache[key] = (res, slave)
        return cache[key]

    return get


def main_run(runs, dof):
    return runs(dof, MAIN["step"], MAIN["passes"], MAIN["pause"])


def closed_mask(res, c):
    t = res.data["time"]
    return (t >= c.t_close) & (t <= c.t_reopen + 1e-12)


# --- geometry ------------------------------------------------------------------

@pytest.mark.parametrize("dof", DOFS)
def test_x_step_from_parameters(fmu, dof):
    """The calculated parameter x_step equals (i13*i_out*r10/i13)*2*pi/n from the parameters."""
    with _slave(fmu) as s:
        s.start({"dof": dof})
        i13, i_out, r10 = s.get("i13"), s.get("i_out"), s.get("r10")
        n = s.get("n_slots")
        x_step = s.get("x_step")
        s.stop()
    expected = (i13 * i_out * r10 / i13) * 2.0 * math.pi / n
    assert x_step == pytest.approx(expected, rel=1e-14, abs=0.0)
    assert x_step == pytest.approx(0.1885, abs=1e-4)


# --- the controlled cycle ------------------------------------------------------

@pytest.mark.parametrize("dof", DOFS)
def test_rest_at_whole_pitches_while_closed(runs, dof):
    res, _ = main_run(runs, dof)
    assert len(res.cycles) == MAIN["passes"]
    for c in res.cycles:
        m = closed_mask(res, c)
        x = res.data["x_conv"][m]
        dev = np.max(np.abs(x - c.index * res.x_step))
        assert dev < X_TOL, f"pass {c.index}: conveyor {dev:.3e} m off {c.index}*x_step while closed"


@pytest.mark.parametrize("dof", DOFS)
def test_motor_coasts_to_rest_without_reengaging(runs, dof):
    res, _ = main_run(runs, dof)
    d = res.data
    for c in res.cycles:
        m = closed_mask(res, c)
        assert abs(c.omega_end) < 1.0, f"pass {c.index}: |omega1| = {abs(c.omega_end):.3g} rad/s at the end of the pause"
        assert not d["engaged"][m].any(), f"pass {c.index}: a roller engaged while the valve was closed"
        assert np.all(d["passes"][m] == c.index), f"pass {c.index}: passes changed while closed"
        assert np.all(d["valve_command"][m][1:-1] == 0.0)


@pytest.mark.parametrize("dof", DOFS)
def test_no_cavitation(runs, dof):
    res, _ = main_run(runs, dof)
    p1, p2 = res.data["p1"], res.data["p2"]
    assert p1.min() > P_MIN, f"min p1 = {p1.min():.4g} Pa"
    assert p2.min() > P_MIN, f"min p2 = {p2.min():.4g} Pa"


@pytest.mark.parametrize("dof", DOFS)
def test_next_pass_only_after_reopening(runs, dof):
    res, _ = main_run(runs, dof)
    d = res.data
    t = d["time"]
    for prev, c in zip(res.cycles, res.cycles[1:]):
        # Between the close and the next close: engagement and the pass count
        # only after the reopen.
        window = (t > prev.t_close) & (t <= c.t_close)
        first_engaged = t[window & d["engaged"]][0]
        first_next = t[window & (d["passes"] == c.index)][0]
        assert c.t_open == pytest.approx(prev.t_reopen, abs=1e-12)
        assert first_engaged > prev.t_reopen, (first_engaged, prev.t_reopen)
        assert first_next > first_engaged
        # The conveyor did not move before the reopen either.
        before = window & (t <= prev.t_reopen)
        assert np.max(np.abs(d["x_conv"][before] - prev.index * res.x_step)) < X_TOL


@pytest.mark.parametrize("dof", DOFS)
def test_total_displacement(runs, dof):
    res, _ = main_run(runs, dof)
    assert res.data["passes"][-1] == MAIN["passes"]
    assert abs(res.final_x - MAIN["passes"] * res.x_step) < X_TOL
    assert res.data["valve_command"][-1] == 0.0


@pytest.mark.parametrize("dof", DOFS)
def test_states_are_freed(runs, dof):
    res, slave = main_run(runs, dof)
    assert res.rollbacks == MAIN["passes"]
    assert slave.states_live == 0
    assert slave.states_max == 1


# --- event-exact switching -----------------------------------------------------

@pytest.mark.parametrize("dof", DOFS)
def test_switch_time_brackets_the_fmu_event(runs, fmu, dof):
    """The located switching time lies within 1e-6 s after the pass end.

    The pass end is taken from the FMI 3.0 FMU's early return, which stops
    fmi3DoStep at the located event itself (no rollback, no bisection): the
    bisection's upper bound must be at or after it and at most 1e-6 s later.
    """
    res, _ = main_run(runs, dof)
    exact = vc.run_fmi3(fmu[0].with_name("ShellConveyor-fmi3.fmu"), dof=dof, **MAIN)
    assert len(exact.cycles) == len(res.cycles) == MAIN["passes"]
    for c, t_ev in zip(res.cycles, exact.switch_times):
        assert c.bracket <= vc.SWITCH_TOLERANCE
        assert t_ev - 1e-9 <= c.t_close <= t_ev + vc.SWITCH_TOLERANCE + 1e-9, (c.t_close, t_ev)


@pytest.mark.parametrize("dof", DOFS)
@pytest.mark.parametrize("coarse,fine", [(1e-3, 1e-4), (1e-2, 1e-3)])
def test_switch_time_independent_of_grid(runs, dof, coarse, fine):
    """Switching times on a grid and on a 10x finer grid agree within a few 1e-6 s."""
    rc, _ = runs(dof, coarse, GRID_PASSES, GRID_PAUSE)
    rf, _ = runs(dof, fine, GRID_PASSES, GRID_PAUSE)
    assert len(rc.cycles) == len(rf.cycles) == GRID_PASSES
    for a, b in zip(rc.switch_times, rf.switch_times):
        assert abs(a - b) < T_SWITCH_AGREE, f"{a!r} vs {b!r}: {abs(a - b):.3e} s"


@pytest.mark.parametrize("dof", DOFS)
def test_rest_positions_independent_of_step(runs, dof):
    """Steps 1e-4, 1e-3, 1e-2 give the same rest positions (and k*x_step) within 1e-6 m."""
    results = [runs(dof, h, GRID_PASSES, GRID_PAUSE)[0] for h in GRID_STEPS]
    ref = results[1]
    for res in results:
        assert [c.index for c in res.cycles] == list(range(1, GRID_PASSES + 1))
        for c, c_ref in zip(res.cycles, ref.cycles):
            assert abs(c.x_rest - c_ref.x_rest) < X_TOL, (res.step, c.index, c.x_rest, c_ref.x_rest)
            assert abs(c.x_rest - c.index * res.x_step) < X_TOL
            assert c.x_rest_dev < X_TOL
        assert abs(res.final_x - GRID_PASSES * res.x_step) < X_TOL


# --- rollback reproduces bit for bit -------------------------------------------

def _all_outputs(slave):
    names = [v.name for v in slave.model_description.modelVariables if v.causality == "output"]
    return tuple(slave.get(n) for n in names)


@pytest.mark.parametrize("dof", DOFS)
def test_restep_after_restore_is_bit_identical(fmu, dof):
    """save state, step, record; restore, step again: the same outputs (==).

    Checked at points of the open valve, at the pass end, during the
    spool's closing ramp, across its centring and after the reopen; the
    replayed segments include the valve_command changes.
    """
    h = 1e-3
    with _slave(fmu) as s:
        s.start({"dof": dof})
        t = 0.0
        # 1) single steps at several times of the first pass
        checkpoints = [0.02, 0.5, 3.2, 3.29]
        for t_stop in checkpoints:
            while t < t_stop - 1e-12:
                s.do_step(t, h)
                t += h
            st = s.get_state()
            s.do_step(t, h)
            first = _all_outputs(s)
            s.set_state(st)
            s.do_step(t, h)
            second = _all_outputs(s)
            s.free_state(st)
            t += h
            assert first == second, f"dof {dof}, step at t = {t - h}"

        # 2) a segment with a close and a reopen, replayed from a saved state
        def segment(t0):
            rows, tt = [], t0
            for k in range(700):
                if k == 10:
                    s.set_command(0.0)      # close (spool ramps to 0 and centres)
                if k == 400:
                    s.set_command(1.0)      # reopen
                s.do_step(tt, h if k % 3 else h / 3)
                tt += h if k % 3 else h / 3
                rows.append(_all_outputs(s))
            return rows

        st = s.get_state()
        a = segment(t)
        s.set_state(st)
        b = segment(t)
        s.free_state(st)
        assert len(a) == len(b)
        for k, (ra, rb) in enumerate(zip(a, b)):
            assert ra == rb, f"dof {dof}: replay differs at sub-step {k}"
        s.stop()


# --- model documentation §8.3: closing right after a pass ------------------------------------

@pytest.mark.parametrize("dof", DOFS)
def test_behaviour_after_closing(runs, dof):
    """One swing-back (min omega1 in -20..-8 rad/s), p2 peak 1.5..2.7 MPa, one pitch.

    model documentation §8.3 expects about -14 rad/s, 2.1 MPa, ~4 rad net motor angle
    and a creep of ~-2e-3 rad/s; the robust parts are asserted here, the
    rest is printed by the controller's summary.
    """
    res, _ = main_run(runs, dof)
    for c in res.cycles:
        assert -20.0 < c.omega_swing_min < -8.0, f"pass {c.index}: min omega1 {c.omega_swing_min:.3f}"
        assert 1.5e6 < c.p2_peak < 2.7e6, f"pass {c.index}: max p2 {c.p2_peak:.4g} Pa"
        assert c.swing_backs == 1, f"pass {c.index}: {c.swing_backs} swing-backs"
        assert abs(c.x_rest - c.x_close) < X_TOL
        assert abs(c.x_rest - c.index * res.x_step) < X_TOL
        # net motor angle over the pause: a few rad forward, far from the next edge
        assert 0.0 < c.phi_net < 20.0, c.phi_net


def test_cli_writes_csv_and_png(fmu, tmp_path, capsys):
    fmu_path = fmu[0]
    rc = vc.main(["--fmu", str(fmu_path), "--passes", "1", "--pause", "0.5", "--step", "1e-2",
                  "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "switching (close) times" in out and "final displacement" in out
    csv = tmp_path / "valve_controller_dof1_empty_clean.csv"
    png = tmp_path / "valve_controller_dof1_empty_clean.png"
    assert csv.is_file() and png.is_file() and png.stat().st_size > 10_000
    header = csv.read_text().splitlines()[0].split(",")
    for name in ("time", "x_conv", "omega1", "p1", "p2", "valve_opening", "valve_command", "passes", "locked", "bed"):
        assert name in header
