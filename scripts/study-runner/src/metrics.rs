//! The metrics of scripts/studies/metrics.py, operation for operation in the
//! same order, so that every value equals the Python path's bit for bit.

/// The outputs of one run at the communication points `t[k] = k * h`.
#[derive(Debug, Default)]
pub struct Trace {
    pub h: f64,
    pub p1: Vec<f64>,
    pub p2: Vec<f64>,
    pub v_conv: Vec<f64>,
    pub m_m: Vec<f64>,
    pub q1: Vec<f64>,
    pub q2: Vec<f64>,
    pub alpha: Vec<f64>,
    /// `passes` less its value at t = 0.
    pub passes: Vec<i32>,
}

impl Trace {
    pub fn clear(&mut self) {
        for v in
            [&mut self.p1, &mut self.p2, &mut self.v_conv, &mut self.m_m, &mut self.q1, &mut self.q2, &mut self.alpha]
        {
            v.clear();
        }
        self.passes.clear();
    }

    /// The outputs at the next communication point, in the order of the fields.
    pub fn push(&mut self, reals: &[f64; 7], passes: i32) {
        self.p1.push(reals[0]);
        self.p2.push(reals[1]);
        self.v_conv.push(reals[2]);
        self.m_m.push(reals[3]);
        self.q1.push(reals[4]);
        self.q2.push(reals[5]);
        self.alpha.push(reals[6]);
        self.passes.push(passes);
    }

    fn time(&self, k: usize) -> f64 {
        k as f64 * self.h
    }
}

/// `_vertex`: the parabola's vertex through samples i-1, i, i+1 of `y(j)`.
fn vertex(n: usize, y: impl Fn(usize) -> f64, i: usize) -> f64 {
    if i == 0 || i == n - 1 {
        return y(i);
    }
    let (y0, y1, y2) = (y(i - 1), y(i), y(i + 1));
    let denom = y0 - 2.0 * y1 + y2;
    if denom == 0.0 {
        return y1;
    }
    let s = 0.5 * (y0 - y2) / denom;
    y1 - 0.25 * (y0 - y2) * s
}

/// numpy's argmax: the first maximum, or the first NaN.
fn argmax(y: &[f64]) -> usize {
    let mut best = 0;
    for (i, &v) in y.iter().enumerate() {
        if v.is_nan() {
            return i;
        }
        if v > y[best] {
            best = i;
        }
    }
    best
}

/// numpy's argmin: the first minimum, or the first NaN.
fn argmin(y: &[f64]) -> usize {
    let mut best = 0;
    for (i, &v) in y.iter().enumerate() {
        if v.is_nan() {
            return i;
        }
        if v < y[best] {
            best = i;
        }
    }
    best
}

fn maximum(y: &[f64]) -> f64 {
    vertex(y.len(), |j| y[j], argmax(y))
}

fn minimum(y: &[f64]) -> f64 {
    -vertex(y.len(), |j| -y[j], argmin(y))
}

/// Python's min(a, b).
fn py_min(a: f64, b: f64) -> f64 {
    if b < a {
        b
    } else {
        a
    }
}

/// `pass_ends`: the instants `passes` changes, located by the cross angle.
fn pass_ends(trace: &Trace, alpha_e: f64) -> Vec<f64> {
    let a = &trace.alpha;
    (1..trace.passes.len())
        .filter(|&k| trace.passes[k] != trace.passes[k - 1])
        .map(|k| {
            let (a0, a1) = (a[k - 1], a[k]);
            let (t0, t1) = (trace.time(k - 1), trace.time(k));
            let edge = if a1 >= a0 { alpha_e } else { -alpha_e };
            if a1 != a0 && py_min(a0, a1) <= edge && edge <= if a1 > a0 { a1 } else { a0 } {
                t0 + (edge - a0) / (a1 - a0) * (t1 - t0)
            } else {
                t1
            }
        })
        .collect()
}

/// `start_transient_end`: both lines filled above p0 and each past its first maximum.
fn start_transient_end(p1: &[f64], p2: &[f64], p0: f64) -> usize {
    let Some(k) = (0..p1.len()).find(|&i| p1[i] >= p0 && p2[i] >= p0) else {
        return 0;
    };
    let mut end = k;
    for p in [p1, p2] {
        match (k..p.len() - 1).find(|&i| p[i + 1] < p[i]) {
            Some(i) => end = end.max(i),
            None => return k,
        }
    }
    end
}

/// `pass_window_end`: one past the last sample up to the first pass's end.
fn pass_window_end(trace: &Trace, first_end: Option<f64>) -> usize {
    match first_end {
        Some(end) => (0..trace.p1.len()).take_while(|&k| trace.time(k) <= end).count(),
        None => trace.p1.len(),
    }
}

/// numpy's interp of one value in strictly increasing `xp(j)`.
fn interp(x: f64, n: usize, xp: impl Fn(usize) -> f64, fp: &[f64]) -> f64 {
    if x.is_nan() {
        return x;
    }
    if x < xp(0) {
        return fp[0];
    }
    if x > xp(n - 1) {
        return fp[n - 1];
    }
    // xp(j) <= x < xp(j + 1), or j = n - 1 at the last point.
    let j = (0..n).rev().find(|&j| xp(j) <= x).unwrap_or(0);
    if j == n - 1 || xp(j) == x {
        return fp[j];
    }
    let slope = (fp[j + 1] - fp[j]) / (xp(j + 1) - xp(j));
    let mut y = slope * (x - xp(j)) + fp[j];
    if y.is_nan() {
        y = slope * (x - xp(j + 1)) + fp[j + 1];
        if y.is_nan() && fp[j] == fp[j + 1] {
            y = fp[j];
        }
    }
    y
}

/// `metrics_of`, in the order of METRICS in metrics.py: pass_end_s,
/// p1_max_Pa, p1_pass_max_Pa, p_min_Pa, v_max_m_s, M_M_absmax_Nm, E_hyd_J.
pub fn metrics_of(trace: &Trace, alpha_e: f64, p0: f64) -> [f64; 7] {
    let n = trace.p1.len();
    let (p1, p2) = (&trace.p1[..], &trace.p2[..]);
    let k0 = start_transient_end(p1, p2, p0);
    let ends = pass_ends(trace, alpha_e);
    let m_m = &trace.m_m[..];
    let abs: Vec<f64> = m_m.iter().map(|v| v.abs()).collect();
    let i_m = argmax(&abs);
    let m_abs = if m_m[i_m] >= 0.0 { vertex(n, |j| m_m[j], i_m).abs() } else { (-vertex(n, |j| -m_m[j], i_m)).abs() };
    let n_passes = trace.passes[n - 1].unsigned_abs();
    let e_hyd = match ends.last() {
        Some(&last) if n_passes > 0 => {
            let power: Vec<f64> = (0..n).map(|k| p1[k] * trace.q1[k] - p2[k] * trace.q2[k]).collect();
            let mut energy = Vec::with_capacity(n);
            energy.push(0.0);
            for k in 1..n {
                let part = 0.5 * (power[k] + power[k - 1]) * (trace.time(k) - trace.time(k - 1));
                // numpy's cumsum starts from its first element, not from 0 + it.
                energy.push(if k == 1 { part } else { energy[k - 1] + part });
            }
            interp(last, n, |j| trace.time(j), &energy) / f64::from(n_passes)
        }
        _ => f64::NAN,
    };
    let window = pass_window_end(trace, ends.first().copied());
    let pass_max = if k0 < window { maximum(&p1[k0..window]) } else { f64::NAN };
    [
        ends.first().copied().unwrap_or(f64::NAN),
        maximum(p1),
        pass_max,
        py_min(minimum(&p1[k0..]), minimum(&p2[k0..])),
        maximum(&trace.v_conv),
        m_abs,
        e_hyd,
    ]
}
