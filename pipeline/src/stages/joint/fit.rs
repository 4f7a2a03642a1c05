//! K Gaussian ridges fitted together to a strip of cross-profiles
//! (issue 10 item 1), in slice coordinates: no image, no frame.
//!
//! A strip is a list of [`Window`]s, each a run of unit-spaced samples
//! `y(x)` across the ridges at one slice (a raw pixel column or row). In a
//! window the model is a common background plus one Gaussian per active
//! ridge,
//!
//! `m(x) = b + Σ_j a_j exp(−(x − c_j)² / 2 s_j²)`,
//!
//! with a background `b` and amplitudes `a_j` of the window's own (local
//! parameters: a streak's brightness varies along it, and one may start or
//! end inside the strip), and each ridge's centre on a track common to all
//! its windows (global parameters): `c_j = seed_j + δ_j + φ_j t + κ_j (t²
//! − 1/3)`, `t ∈ [−1, 1]` the window's place along the ridge, `seed_j` the
//! seed line's crossing and `s_j` the ridge's width. The quadratic term
//! takes up gravity's bend (the ballistic stage models it from the straight
//! fit of the track's points); `t² − 1/3` is orthogonal to 1 and t over a
//! uniform t, so it leaves δ and φ nearly uncorrelated.
//!
//! [`fit`] runs Levenberg–Marquardt with the analytic Jacobian. The normal
//! equations are block-arrow shaped (each window's locals touch only the
//! globals of its ridges), so [`step`] eliminates the locals window by
//! window (Schur complement) and solves a 4K system; [`step_dense`] is the
//! plain reference that builds the whole Jacobian, kept for the tests.

use nalgebra::{DMatrix, DVector};

/// Global parameters per ridge: δ, φ, κ, s.
pub const NG: usize = 4;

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

/// The parameters: per ridge `[δ, φ, κ, s]`, per window `[b, a_1 …]` in
/// the order of its `active`.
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
    /// Covariance of the global parameters (4K × 4K, the locals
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

/// One window's residuals and Jacobian: `(r, J_local, J_global)`, the
/// latter with `NG` columns per active ridge in `active`'s order.
fn window_jacobian(
    w: &Window,
    global: &[[f64; NG]],
    local: &[f64],
) -> (DVector<f64>, DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (w.y.len(), w.active.len());
    let mut r = DVector::zeros(n);
    let mut jl = DMatrix::zeros(n, m + 1);
    let mut jg = DMatrix::zeros(n, NG * m);
    for i in 0..n {
        let x = w.x0 + i as f64;
        let mut model = local[0];
        jl[(i, 0)] = 1.0;
        for (q, a) in w.active.iter().enumerate() {
            let g = &global[a.ridge];
            let (c, s) = (centre(g, a), g[3]);
            let d = x - c;
            let e = (-0.5 * d * d / (s * s)).exp();
            let amp = local[q + 1];
            model += amp * e;
            jl[(i, q + 1)] = e;
            let dc = amp * e * d / (s * s);
            jg[(i, NG * q)] = dc;
            jg[(i, NG * q + 1)] = dc * a.t;
            jg[(i, NG * q + 2)] = dc * (a.t * a.t - 1.0 / 3.0);
            jg[(i, NG * q + 3)] = amp * e * d * d / (s * s * s);
        }
        r[i] = w.y[i] - model;
    }
    (r, jl, jg)
}

/// The sum of squared residuals.
pub fn ssr(windows: &[Window], p: &Params) -> f64 {
    windows
        .iter()
        .zip(&p.local)
        .map(|(w, l)| window_jacobian(w, &p.global, l).0.norm_squared())
        .sum()
}

/// Global column of active entry `q`'s parameter `k`.
fn gcol(w: &Window, q: usize, k: usize) -> usize {
    NG * w.active[q].ridge + k
}

/// Damped diagonal: `A + μ diag(A)`, with a tiny floor so a ridge absent
/// from every window (zero columns) stays solvable.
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

fn reduce(windows: &[Window], p: &Params, mu: f64) -> Option<Reduced> {
    let ng = NG * p.global.len();
    let mut s = DMatrix::zeros(ng, ng);
    let mut rhs = DVector::zeros(ng);
    let mut blocks = Vec::with_capacity(windows.len());
    let mut u = DMatrix::<f64>::zeros(ng, ng);
    for (w, l) in windows.iter().zip(&p.local) {
        let (r, jl, jg) = window_jacobian(w, &p.global, l);
        let mut v = jl.transpose() * &jl;
        damp(&mut v, mu);
        let vinv = v.cholesky()?.inverse();
        let wm = jg.transpose() * &jl; // (NG m) × (m + 1)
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

/// One Levenberg–Marquardt step from `p` with damping `mu` by the Schur
/// complement; `None` when a system is singular.
pub fn step(windows: &[Window], p: &Params, mu: f64) -> Option<Params> {
    let (s, rhs, blocks) = reduce(windows, p, mu)?;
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

#[cfg(test)]
/// Index of every parameter in the dense vector: globals first, then the
/// windows' locals in order.
fn local_offsets(windows: &[Window], k: usize) -> Vec<usize> {
    let mut off = Vec::with_capacity(windows.len());
    let mut at = NG * k;
    for w in windows {
        off.push(at);
        at += w.active.len() + 1;
    }
    off
}

#[cfg(test)]
/// [`step`]'s plain reference: the whole Jacobian, `(JᵀJ + μ diag JᵀJ) Δ
/// = Jᵀr` solved at once.
pub fn step_dense(windows: &[Window], p: &Params, mu: f64) -> Option<Params> {
    let k = p.global.len();
    let off = local_offsets(windows, k);
    let np = off
        .last()
        .map_or(NG * k, |&o| o + windows.last().unwrap().active.len() + 1);
    let n: usize = windows.iter().map(|w| w.y.len()).sum();
    let mut j = DMatrix::zeros(n, np);
    let mut r = DVector::zeros(n);
    let mut row = 0;
    for ((w, l), &o) in windows.iter().zip(&p.local).zip(&off) {
        let (rw, jl, jg) = window_jacobian(w, &p.global, l);
        for i in 0..w.y.len() {
            r[row + i] = rw[i];
            for c in 0..jl.ncols() {
                j[(row + i, o + c)] = jl[(i, c)];
            }
            for a in 0..jg.ncols() {
                j[(row + i, gcol(w, a / NG, a % NG))] = jg[(i, a)];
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
    for (l, &o) in q.local.iter_mut().zip(&off) {
        for (c, x) in l.iter_mut().enumerate() {
            *x += d[o + c];
        }
    }
    Some(q)
}

/// The locals that minimise the residuals for the given globals: in each
/// window the model is linear in `b` and the `a_j` (a small least-squares
/// solve). The start of [`fit`].
pub fn linear_locals(windows: &[Window], global: &[[f64; NG]]) -> Vec<Vec<f64>> {
    windows
        .iter()
        .map(|w| {
            let zero = vec![0.0; w.active.len() + 1];
            let (_, jl, _) = window_jacobian(w, global, &zero);
            let y = DVector::from_column_slice(&w.y);
            let mut a = jl.transpose() * &jl;
            damp(&mut a, 1e-9);
            a.cholesky()
                .map(|c| c.solve(&(jl.transpose() * y)).iter().copied().collect())
                .unwrap_or(zero)
        })
        .collect()
}

/// Widths allowed for a ridge, samples.
pub const WIDTH_RANGE: (f64, f64) = (0.3, 4.0);

/// Levenberg–Marquardt from the globals `start`; `None` when it fails or a
/// width leaves [`WIDTH_RANGE`].
pub fn fit(windows: &[Window], start: &[[f64; NG]], max_iter: usize) -> Option<Fit> {
    let mut p = Params {
        global: start.to_vec(),
        local: linear_locals(windows, start),
    };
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
            let small = cur - s <= 1e-10 * cur.max(1e-30);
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
    let (s, _, _) = reduce(windows, &p, 0.0)?;
    let n_obs: usize = windows.iter().map(|w| w.y.len()).sum();
    let n_params = NG * p.global.len() + p.local.iter().map(Vec::len).sum::<usize>();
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
