"""Scalar metrics of one run from the outputs sampled on the communication grid."""

from __future__ import annotations

import math

import numpy as np

# name -> (description, unit); the columns of the table, in this order
METRICS = {
    "pass_end_s": ("end of the first roller pass", "s"),
    "p1_max_Pa": ("maximum inlet pressure p1 over the run: the start transient's peak (the "
                  "lines filling as the spool opens), hardly changed by load or friction", "Pa"),
    "p1_pass_max_Pa": ("maximum inlet pressure p1 from the end of the start transient (as for "
                       "p_min_Pa) to the end of the first pass (or of the run, if no pass ends): "
                       "the load pressure of the pass", "Pa"),
    "p_min_Pa": ("minimum of p1 and p2 after the start transient (lines filled above the tank "
                 "pressure p0, each past its start peak): the cavitation margin", "Pa"),
    "v_max_m_s": ("maximum conveyor velocity", "m/s"),
    "M_M_absmax_Nm": ("maximum |motor torque|", "N·m"),
    "E_hyd_J": ("hydraulic energy into the motor lines per completed pass", "J"),
}


def _vertex(y: np.ndarray, i: int) -> float:
    """Value at the vertex of the parabola through samples i-1, i, i+1.

    The 1 ms grid is coarse against the ~70 ms start peak of p1; the
    parabola recovers the peak's value to well below a sample's change.
    """
    if i == 0 or i == len(y) - 1:
        return float(y[i])
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    denom = y0 - 2.0 * y1 + y2
    if denom == 0.0:
        return float(y1)
    s = 0.5 * (y0 - y2) / denom
    return float(y1 - 0.25 * (y0 - y2) * s)


def maximum(y: np.ndarray) -> float:
    return _vertex(y, int(np.argmax(y)))


def minimum(y: np.ndarray) -> float:
    return -_vertex(-y, int(np.argmin(y)))


def pass_ends(trace: dict, alpha_e: float) -> list[float]:
    """Times at which `passes` changes, located within the step by the cross angle.

    `passes` changes in the step in which a roller leaves (or, backwards,
    re-enters) its slot, at alpha = +alpha_e (or -alpha_e). alpha is smooth
    there (it wraps only between the rollers' zones), so linear
    interpolation of alpha locates the instant to a tiny fraction of the
    step; if the bracket holds no such crossing, the step's end is taken.
    """
    t, a, passes = trace["time"], trace["alpha"], trace["passes"]
    ends = []
    for k in np.flatnonzero(np.diff(passes) != 0) + 1:
        a0, a1 = float(a[k - 1]), float(a[k])
        t0, t1 = float(t[k - 1]), float(t[k])
        edge = alpha_e if a1 >= a0 else -alpha_e
        if a1 != a0 and min(a0, a1) <= edge <= max(a0, a1):
            ends.append(t0 + (edge - a0) / (a1 - a0) * (t1 - t0))
        else:
            ends.append(t1)
    return ends


def start_transient_end(p1: np.ndarray, p2: np.ndarray, p0: float) -> int:
    """Index from which the cavitation margin counts: both lines filled above the
    tank pressure p0 and each past its first maximum (the start overshoot).

    The lines start empty (0 Pa); filling them is not a cavitation risk.
    """
    filled = np.flatnonzero((p1 >= p0) & (p2 >= p0))
    if len(filled) == 0:
        return 0
    k = int(filled[0])
    ends = []
    for p in (p1, p2):
        falling = np.flatnonzero(p[k + 1:] < p[k:-1])
        if len(falling) == 0:
            return k
        ends.append(k + int(falling[0]))
    return max(ends)


def metrics_of(trace: dict, alpha_e: float, p0: float) -> dict:
    t = trace["time"]
    p1, p2 = trace["p1"], trace["p2"]
    k0 = start_transient_end(p1, p2, p0)
    ends = pass_ends(trace, alpha_e)
    m_m = trace["M_M"]
    i_m = int(np.argmax(np.abs(m_m)))
    m_abs = abs(_vertex(m_m, i_m)) if m_m[i_m] >= 0 else abs(-_vertex(-m_m, i_m))
    n_passes = abs(int(trace["passes"][-1]))
    if ends and n_passes > 0:
        power = p1 * trace["Q1"] - p2 * trace["Q2"]
        energy = np.concatenate(([0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))))
        e_hyd = float(np.interp(ends[-1], t, energy)) / n_passes
    else:
        e_hyd = math.nan
    # Samples up to the first pass's end (all of the run if no pass ends).
    window = int(np.searchsorted(t, ends[0], side="right")) if ends else len(t)
    return {
        "pass_end_s": ends[0] if ends else math.nan,
        "p1_max_Pa": maximum(p1),
        "p1_pass_max_Pa": maximum(p1[k0:window]) if k0 < window else math.nan,
        "p_min_Pa": min(minimum(p1[k0:]), minimum(p2[k0:])),
        "v_max_m_s": maximum(trace["v_conv"]),
        "M_M_absmax_Nm": m_abs,
        "E_hyd_J": e_hyd,
    }
