//! K Gaussian ridges fitted together to a strip of cross-profiles
//! (issue 10 item 1), in slice coordinates: no image, no frame.
//!
//! A strip is a list of [`Window`]s, each a run of unit-spaced samples
//! `y(x)` across the ridges at one slice (a raw pixel column or row). In a
//! window the model is a background of the window's own plus one Gaussian
//! per active ridge,
//!
//! `m(x) = b + Σ_j a_j(t) exp(−(x − c_j)² / 2 s_j²)`,
//!
//! with every ridge's parameters common to all its windows (global):
//! its centre on the track `c_j = seed_j + δ_j + φ_j t + κ_j (t² − 1/3)`,
//! its width `s_j` and its amplitude `a_j(t)`, piecewise linear through
//! [`NA`] nodes evenly spaced over `t ∈ [−1, 1]`, the window's place along
//! the ridge's own extent (a ridge is active only in the slices its seed
//! covers, so a streak that starts or ends inside the strip is not forced
//! over all of it). The amplitude is smooth because one streak's
//! brightness varies smoothly with its speed; a free amplitude per window
//! made every ridge cost (its windows) × ln n in BIC, more than a real
//! second streak gains, and let one ridge follow a brightness step that
//! marks two. The quadratic term takes up gravity's bend (the ballistic
//! stage models it from the straight fit of the track's points); `t² −
//! 1/3` is orthogonal to 1 and t over a uniform t, so it leaves δ and φ
//! nearly uncorrelated.
//!
//! [`fit`] runs Levenberg–Marquardt with the analytic Jacobian, from the
//! exact linear solution for the backgrounds and amplitudes at the start's
//! shape ([`linear`]). The normal equations are block-arrow shaped (each
//! window's background touches only the globals of its ridges), so
//! [`step`] eliminates the backgrounds window by window (Schur complement)
//! and solves an [`NG`] K system; [`step_dense`] is the plain reference
//! that builds the whole Jacobian, kept for the tests. [`local_fit`] is a
//! diagnostic: one window's background and amplitudes fitted freely at the
//! joint fit's centres and widths.

use nalgebra::{DMatrix, DVector};

/// Shape parameters per ridge: δ, φ, κ, s.
pub const NS: usize = 4;
/// Amplitude nodes per ridge: enough for a brightness that varies with
/// speed along a strip, too few to follow a step.
pub const NA: usize = 4;
/// Global parameters per ridge: the shape, then the amplitude nodes.
pub const NG: usize = NS + NA;

/// One ridge's presence in a window: its index, the seed track's centre
/// here and the window's place `t` along the ridge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Active {
    pub ridge: usize,
    pub seed: f64,
    pub t: f64,
}

/// One slice's samples across the ridges: `y[i]` at `x0 + i`.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    pub x0: f64,
    pub y: Vec<f64>,
    pub active: Vec<Active>,
}

/// The parameters: per ridge `[δ, φ, κ, s, a_0 … a_{NA−1}]`, per window
/// its background `[b]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    pub global: Vec<[f64; NG]>,
    pub local: Vec<Vec<f64>>,
}

/// The outcome of [`fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    pub params: Params,
    pub ssr: f64,
    /// Samples and parameters, for the penalised comparison.
    pub n_obs: usize,
    pub n_params: usize,
    /// Covariance of the global parameters (NG K × NG K, the backgrounds
    /// marginalised), scaled by the residual variance.
    pub cov: DMatrix<f64>,
}

impl Fit {
    /// The residual variance per sample.
    pub fn noise_var(&self) -> f64 {
        self.ssr / (self.n_obs.saturating_sub(self.n_params)).max(1) as f64
    }

    /// The Bayesian information criterion `n ln(SSR / n) + p ln n`.
    pub fn bic(&self) -> f64 {
        let n = self.n_obs as f64;
        n * (self.ssr.max(1e-300) / n).ln() + self.n_params as f64 * n.ln()
    }
}

/// Centre of ridge `g` at an active entry.
pub fn centre(g: &[f64; NG], a: &Active) -> f64 {
    a.seed + g[0] + g[1] * a.t + g[2] * (a.t * a.t - 1.0 / 3.0)
}

/// The amplitude nodes about `t`: the lower node's index and the weight
/// `f` of the upper one (`1 − f` of the lower).
pub fn hat(t: f64) -> (usize, f64) {
    let u = (t.clamp(-1.0, 1.0) + 1.0) * 0.5 * (NA - 1) as f64;
    let k = (u.floor() as usize).min(NA - 2);
    (k, u - k as f64)
}

/// Ridge `g`'s amplitude at `t`.
pub fn amplitude(g: &[f64; NG], t: f64) -> f64 {
    let (k, f) = hat(t);
    (1.0 - f) * g[NS + k] + f * g[NS + k + 1]
}

/// One window's residuals and Jacobian: `(r, J_local, J_global)`, the
/// latter with `NG` columns per active ridge in `active`'s order; with
/// `shape` false the shape columns are left zero (the linear solve).
fn window_jacobian(
    w: &Window,
    global: &[[f64; NG]],
    local: &[f64],
    shape: bool,
) -> (DVector<f64>, DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (w.y.len(), w.active.len());
    let mut r = DVector::zeros(n);
    let mut jl = DMatrix::zeros(n, 1);
    let mut jg = DMatrix::zeros(n, NG * m);
    let hats: Vec<(usize, f64)> = w.active.iter().map(|a| hat(a.t)).collect();
    for i in 0..n {
        let x = w.x0 + i as f64;
        let mut model = local[0];
        jl[(i, 0)] = 1.0;
        for (q, a) in w.active.iter().enumerate() {
            let g = &global[a.ridge];
            let (c, s) = (centre(g, a), g[3]);
            let d = x - c;
            let e = (-0.5 * d * d / (s * s)).exp();
            let (k, f) = hats[q];
            let amp = (1.0 - f) * g[NS + k] + f * g[NS + k + 1];
            model += amp * e;
            jg[(i, NG * q + NS + k)] = (1.0 - f) * e;
            jg[(i, NG * q + NS + k + 1)] = f * e;
            if shape {
                let dc = amp * e * d / (s * s);
                jg[(i, NG * q)] = dc;
                jg[(i, NG * q + 1)] = dc * a.t;
                jg[(i, NG * q + 2)] = dc * (a.t * a.t - 1.0 / 3.0);
                jg[(i, NG * q + 3)] = amp * e * d * d / (s * s * s);
            }
        }
        r[i] = w.y[i] - model;
    }
    (r, jl, jg)
}

/// One window's residuals.
pub fn residuals(w: &Window, global: &[[f64; NG]], local: &[f64]) -> Vec<f64> {
    window_jacobian(w, global, local, false)
        .0
        .iter()
        .copied()
        .collect()
}

/// One window's sum of squared residuals.
pub fn window_ssr(w: &Window, global: &[[f64; NG]], local: &[f64]) -> f64 {
    window_jacobian(w, global, local, false).0.norm_squared()
}

/// The sum of squared residuals.
pub fn ssr(windows: &[Window], p: &Params) -> f64 {
    windows
        .iter()
        .zip(&p.local)
        .map(|(w, l)| window_ssr(w, &p.global, l))
        .sum()
}

/// Global column of active entry `q`'s parameter `k`.
fn gcol(w: &Window, q: usize, k: usize) -> usize {
    NG * w.active[q].ridge + k
}

/// Damped diagonal: `A + μ diag(A)`, with a tiny floor so a parameter
/// no window sees (zero columns) stays solvable, with a zero step.
fn damp(a: &mut DMatrix<f64>, mu: f64) {
    for k in 0..a.nrows() {
        a[(k, k)] = a[(k, k)] * (1.0 + mu) + 1e-12;
    }
}

/// The Schur complement of the normal equations with damping `mu`:
/// `(S, rhs)` of the global step, and per window `(V⁻¹, W, g_l)`.
type Reduced = (
    DMatrix<f64>,
    DVector<f64>,
    Vec<(DMatrix<f64>, DMatrix<f64>, DVector<f64>)>,
);

fn reduce(windows: &[Window], p: &Params, mu: f64, shape: bool) -> Option<Reduced> {
    let ng = NG * p.global.len();
    let mut s = DMatrix::zeros(ng, ng);
    let mut rhs = DVector::zeros(ng);
    let mut blocks = Vec::with_capacity(windows.len());
    let mut u = DMatrix::<f64>::zeros(ng, ng);
    for (w, l) in windows.iter().zip(&p.local) {
        let (r, jl, jg) = window_jacobian(w, &p.global, l, shape);
        let mut v = jl.transpose() * &jl;
        damp(&mut v, mu);
        let vinv = v.cholesky()?.inverse();
        let wm = jg.transpose() * &jl; // (NG m) × 1
        let gl = jl.transpose() * &r;
        let gg = jg.transpose() * &r;
        let jgg = jg.transpose() * &jg;
        let wv = &wm * &vinv;
        let red = &jgg - &wv * wm.transpose();
        let rr = &gg - &wv * &gl;
        let nq = NG * w.active.len();
        for a in 0..nq {
            let ca = gcol(w, a / NG, a % NG);
            rhs[ca] += rr[a];
            for b in 0..nq {
                let cb = gcol(w, b / NG, b % NG);
                s[(ca, cb)] += red[(a, b)];
                u[(ca, cb)] += jgg[(a, b)];
            }
        }
        blocks.push((vinv, wm, gl));
    }
    // The damping of the global block: on U's diagonal, as the dense
    // reference damps the whole JᵀJ.
    for k in 0..ng {
        s[(k, k)] += mu * u[(k, k)] + 1e-12;
    }
    Some((s, rhs, blocks))
}

/// The step of the reduced system applied to `p`.
fn apply(windows: &[Window], p: &Params, red: Reduced) -> Option<Params> {
    let (s, rhs, blocks) = red;
    let dg = s.cholesky()?.solve(&rhs);
    let mut q = p.clone();
    for (j, g) in q.global.iter_mut().enumerate() {
        for k in 0..NG {
            g[k] += dg[NG * j + k];
        }
    }
    for ((w, l), (vinv, wm, gl)) in windows.iter().zip(q.local.iter_mut()).zip(&blocks) {
        let nq = NG * w.active.len();
        let dgq = DVector::from_fn(nq, |a, _| dg[gcol(w, a / NG, a % NG)]);
        let dl = vinv * (gl - wm.transpose() * dgq);
        for (x, d) in l.iter_mut().zip(dl.iter()) {
            *x += d;
        }
    }
    Some(q)
}

/// One Levenberg–Marquardt step from `p` with damping `mu` by the Schur
/// complement; `None` when a system is singular.
pub fn step(windows: &[Window], p: &Params, mu: f64) -> Option<Params> {
    apply(windows, p, reduce(windows, p, mu, true)?)
}

/// The backgrounds and amplitudes that minimise the residuals at `p`'s
/// shape: the model is linear in them, so one undamped Gauss–Newton step
/// with the shape held lands on the least-squares solution.
pub fn linear(windows: &[Window], p: &Params) -> Option<Params> {
    apply(windows, p, reduce(windows, p, 0.0, false)?)
}

#[cfg(test)]
/// [`step`]'s plain reference: the whole Jacobian, globals first and then
/// the windows' backgrounds, `(JᵀJ + μ diag JᵀJ) Δ = Jᵀr` solved at once.
pub fn step_dense(windows: &[Window], p: &Params, mu: f64) -> Option<Params> {
    let k = p.global.len();
    let np = NG * k + windows.len();
    let n: usize = windows.iter().map(|w| w.y.len()).sum();
    let mut j = DMatrix::zeros(n, np);
    let mut r = DVector::zeros(n);
    let mut row = 0;
    for (i, (w, l)) in windows.iter().zip(&p.local).enumerate() {
        let (rw, jl, jg) = window_jacobian(w, &p.global, l, true);
        for x in 0..w.y.len() {
            r[row + x] = rw[x];
            j[(row + x, NG * k + i)] = jl[(x, 0)];
            for a in 0..jg.ncols() {
                j[(row + x, gcol(w, a / NG, a % NG))] = jg[(x, a)];
            }
        }
        row += w.y.len();
    }
    let mut a = j.transpose() * &j;
    damp(&mut a, mu);
    let d = a.cholesky()?.solve(&(j.transpose() * r));
    let mut q = p.clone();
    for (jr, g) in q.global.iter_mut().enumerate() {
        for kk in 0..NG {
            g[kk] += d[NG * jr + kk];
        }
    }
    for (i, l) in q.local.iter_mut().enumerate() {
        l[0] += d[NG * k + i];
    }
    Some(q)
}

/// Window `w`'s background and amplitudes fitted freely (a small linear
/// least-squares solve) at the centres and widths of `global`:
/// `([b, a_1 …] in active's order, residuals)`. A diagnostic of the joint
/// fit: an amplitude far from the smooth one, or a bad fit even with free
/// amplitudes, marks a window something unmodelled crosses.
pub fn local_fit(w: &Window, global: &[[f64; NG]]) -> (Vec<f64>, Vec<f64>) {
    let (n, m) = (w.y.len(), w.active.len());
    let a = DMatrix::from_fn(n, m + 1, |i, q| {
        if q == 0 {
            return 1.0;
        }
        let act = &w.active[q - 1];
        let g = &global[act.ridge];
        let d = w.x0 + i as f64 - centre(g, act);
        (-0.5 * d * d / (g[3] * g[3])).exp()
    });
    let y = DVector::from_column_slice(&w.y);
    let mut ata = a.transpose() * &a;
    damp(&mut ata, 1e-9);
    let Some(c) = ata.cholesky() else {
        return (vec![0.0; m + 1], w.y.clone());
    };
    let x = c.solve(&(a.transpose() * &y));
    let r = y - &a * &x;
    (x.iter().copied().collect(), r.iter().copied().collect())
}

/// The relative fall of the SSR below which the fit has converged: a
/// BIC moves by n × this, far below any margin it is compared with.
pub const TOL: f64 = 1e-8;

/// Widths allowed for a ridge, samples.
pub const WIDTH_RANGE: (f64, f64) = (0.3, 4.0);

/// Levenberg–Marquardt from the globals `start` (their amplitudes are
/// replaced by the linear solution at their shape); `None` when it fails
/// or a width leaves [`WIDTH_RANGE`].
pub fn fit(windows: &[Window], start: &[[f64; NG]], max_iter: usize) -> Option<Fit> {
    let p0 = Params {
        global: start.to_vec(),
        local: vec![vec![0.0]; windows.len()],
    };
    let mut p = linear(windows, &p0)?;
    let mut cur = ssr(windows, &p);
    let mut mu = 1e-3;
    for _ in 0..max_iter {
        let Some(q) = step(windows, &p, mu) else {
            mu *= 10.0;
            if mu > 1e8 {
                break;
            }
            continue;
        };
        let widths_ok = q.global.iter().all(|g| g[3] > WIDTH_RANGE.0 * 0.5);
        let s = ssr(windows, &q);
        if widths_ok && s.is_finite() && s <= cur {
            let small = cur - s <= TOL * cur.max(1e-30);
            (p, cur) = (q, s);
            mu = (mu * 0.3).max(1e-9);
            if small {
                break;
            }
        } else {
            mu *= 10.0;
            if mu > 1e8 {
                break;
            }
        }
    }
    if !p
        .global
        .iter()
        .all(|g| (WIDTH_RANGE.0..WIDTH_RANGE.1).contains(&g[3]))
    {
        return None;
    }
    let (s, _, _) = reduce(windows, &p, 0.0, true)?;
    let n_obs: usize = windows.iter().map(|w| w.y.len()).sum();
    let n_params = NG * p.global.len() + windows.len();
    let mut f = Fit {
        params: p,
        ssr: cur,
        n_obs,
        n_params,
        cov: DMatrix::zeros(0, 0),
    };
    f.cov = s.try_inverse()? * f.noise_var();
    Some(f)
}
