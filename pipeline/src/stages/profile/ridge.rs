//! The Gaussian ridge `b + a exp(−(x − c)² / 2 s²)` fitted to one slice:
//! [`fit_ridge`], the plain Levenberg–Marquardt reference, and
//! [`fit_ridge_unit`], the fast path the profile fit runs on every slice
//! (tens of thousands per image), which reaches the same least-squares
//! minimum in a few iterations:
//!
//! - Newton steps on the exact Hessian (JᵀJ less the residuals' second
//!   derivatives) wherever it is positive definite: a slice's residuals
//!   are noise of a tenth of the ridge or more, so Gauss–Newton converges
//!   only linearly (the reference takes 24 iterations on average, an
//!   eighth of the slices reaching its cap of 50), Newton quadratically;
//!   Levenberg–Marquardt steps where it is not (far from the minimum);
//! - the samples at unit spacing, so the nine exponentials of a pass are
//!   three and a recurrence (`e_{k+1} = e_k r_k`, `r_{k+1} = r_k g`);
//! - 4 × 4 arrays and a hand-written Cholesky instead of nalgebra's
//!   generic one, which was a sixth of the whole measurement.
//!
//! A test holds the two to the same fits on noisy slices.
//!
//! [`fit_ridge_pair`], two ridges on one offset (a neighbour's flank in
//! the profile's slices, a twin in `stages::twin`), takes the second and
//! third shortcuts on its 7 parameters (it stays Levenberg–Marquardt):
//! without them its exponentials, nalgebra's solves and its divisions
//! were half of a measurement's time since the twins. A test holds it to
//! the plain fit on 600 noisy pairs 0.8–7 px apart.

#[cfg(test)]
use nalgebra::{Matrix4, Vector4};

/// One Gaussian ridge fitted to a slice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RidgeFit {
    /// Offset b, amplitude a, centre c and width s (the sample axis' units).
    pub offset: f64,
    pub amplitude: f64,
    pub centre: f64,
    pub width: f64,
    /// (JᵀJ)⁻¹ of the centre: its variance per unit noise variance.
    pub centre_var_unit: f64,
    /// Residual sum of squares.
    pub ssr: f64,
}

/// Accepted widths, the sample axis' units.
const WIDTH_OK: (f64, f64) = (0.3, 4.0);

/// The fit's result, when it is a positive ridge of accepted width with a
/// positive centre variance.
fn accepted(p: [f64; 4], centre_var_unit: f64, ssr: f64) -> Option<RidgeFit> {
    let ok = p[1] > 0.0 && p[3] > WIDTH_OK.0 && p[3] < WIDTH_OK.1 && centre_var_unit > 0.0;
    ok.then_some(RidgeFit {
        offset: p[0],
        amplitude: p[1],
        centre: p[2],
        width: p[3],
        centre_var_unit,
        ssr,
    })
}

/// The reference: Levenberg–Marquardt from centre `c0` and width `s0` on
/// samples `(x, y)` anywhere (what the tests hold the fast path to); `None` when it does not converge to a
/// positive ridge of width in (0.3, 4) samples' units.
#[cfg(test)]
pub fn fit_ridge(x: &[f64], y: &[f64], c0: f64, s0: f64) -> Option<RidgeFit> {
    let n = x.len();
    if n < 6 || y.len() != n {
        return None;
    }
    let b0 = 0.5 * (y[0] + y[n - 1]);
    let peak = y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut p = Vector4::new(b0, peak - b0, c0, s0);
    let eval = |p: &Vector4<f64>| -> (Matrix4<f64>, Vector4<f64>, f64) {
        let (mut jtj, mut jtr, mut ss) = (Matrix4::zeros(), Vector4::zeros(), 0.0);
        for (&xk, &yk) in x.iter().zip(y) {
            let (d, s2) = (xk - p[2], p[3] * p[3]);
            let e = (-0.5 * d * d / s2).exp();
            let r = yk - (p[0] + p[1] * e);
            let j = Vector4::new(1.0, e, p[1] * e * d / s2, p[1] * e * d * d / (s2 * p[3]));
            jtj += j * j.transpose();
            jtr += j * r;
            ss += r * r;
        }
        (jtj, jtr, ss)
    };
    let (mut jtj, mut jtr, mut ss) = eval(&p);
    let mut mu = 1e-3;
    for _ in 0..50 {
        let mut a = jtj;
        for k in 0..4 {
            a[(k, k)] *= 1.0 + mu;
        }
        let step = a.cholesky()?.solve(&jtr);
        let q = p + step;
        let (jtj_q, jtr_q, ss_q) = eval(&q);
        if ss_q.is_finite() && ss_q <= ss && q[3] > 0.0 {
            let small = step[2].abs() < 1e-9 && (ss - ss_q) <= 1e-12 * ss.max(1e-30);
            (p, jtj, jtr, ss) = (q, jtj_q, jtr_q, ss_q);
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
    let cov = jtj.try_inverse()?;
    accepted([p[0], p[1], p[2], p[3]], cov[(2, 2)], ss)
}

type M4 = [[f64; 4]; 4];

/// The sums of one pass over the samples at a parameter point.
struct Pass {
    ss: f64,
    /// Jᵀr.
    g: [f64; 4],
    /// JᵀJ (both triangles).
    jtj: M4,
    /// Σ r ∇²f, the residuals' curvature (both triangles).
    curv: M4,
}

/// Beyond this exponent the recurrence's first factor would underflow (a
/// far too narrow trial width): each exponential is then taken alone.
const MAX_RECURRENCE_EXP: f64 = 600.0;

const EMPTY: Pass = Pass {
    ss: 0.0,
    g: [0.0; 4],
    jtj: [[0.0; 4]; 4],
    curv: [[0.0; 4]; 4],
};

/// One pass at `p = (b, a, c, s)` over `y[k]` at `x0 + k`, into `out`
/// (the fit keeps two and swaps their roles instead of moving them).
fn pass(x0: f64, y: &[f64], p: &[f64; 4], out: &mut Pass) {
    let [b, a, c, s] = *p;
    let mut exps = Exps::new(x0, y.len(), c, s);
    let inv_s = exps.inv_s;
    *out = EMPTY;
    for (k, &yk) in y.iter().enumerate() {
        let (d, e) = exps.at(k);
        let res = yk - (b + a * e);
        // u = d / s², w = d² / s³: J = (1, e, a e u, a e w).
        let u = d * inv_s * inv_s;
        let w = u * d * inv_s;
        let ae = a * e;
        let j = [1.0, e, ae * u, ae * w];
        for m in 0..4 {
            out.g[m] += j[m] * res;
            for l in m..4 {
                out.jtj[m][l] += j[m] * j[l];
            }
        }
        // ∂²f: (a, c) e u, (a, s) e w, (c, c) a e (u² − 1/s²),
        // (c, s) a e (u w − 2u/s), (s, s) a e (w² − 3w/s).
        out.curv[1][2] += res * e * u;
        out.curv[1][3] += res * e * w;
        out.curv[2][2] += res * ae * (u * u - inv_s * inv_s);
        out.curv[2][3] += res * ae * (u * w - 2.0 * u * inv_s);
        out.curv[3][3] += res * ae * (w * w - 3.0 * w * inv_s);
        out.ss += res * res;
    }
    for m in 0..4 {
        for l in 0..m {
            out.jtj[m][l] = out.jtj[l][m];
            out.curv[m][l] = out.curv[l][m];
        }
    }
}

/// Solves `A x = b` for a symmetric positive definite `A` by its LDLᵀ
/// factors (one reciprocal per pivot, no square roots: this solve runs
/// once per iteration); `None` when `A` is not positive definite.
fn cholesky_solve<const N: usize>(a: &[[f64; N]; N], b: &[f64; N]) -> Option<[f64; N]> {
    let mut l = [[0.0; N]; N];
    let (mut dd, mut inv_d) = ([0.0; N], [0.0; N]);
    for i in 0..N {
        for j in 0..i {
            let mut sum = a[i][j];
            for k in 0..j {
                sum -= l[i][k] * l[j][k] * dd[k];
            }
            l[i][j] = sum * inv_d[j];
        }
        let mut d = a[i][i];
        for k in 0..i {
            d -= l[i][k] * l[i][k] * dd[k];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        dd[i] = d;
        inv_d[i] = 1.0 / d;
    }
    // L z = b, D y = z, Lᵀ x = y.
    let mut x = *b;
    for i in 0..N {
        for k in 0..i {
            x[i] -= l[i][k] * x[k];
        }
    }
    for i in 0..N {
        x[i] *= inv_d[i];
    }
    for i in (0..N).rev() {
        for k in i + 1..N {
            x[i] -= l[k][i] * x[k];
        }
    }
    Some(x)
}

/// Most iterations, as the reference.
const MAX_ITERATIONS: usize = 50;

/// Most passes over the samples (one per trial step) before a fit is
/// given up: a slice with one clear ridge converges in 5–9 (Newton from
/// the reference's start), and the few that take longer are slices a
/// second ridge or none makes hard, whose fits `profile_line` mostly
/// rejects afterwards. Without it they were half of all passes: a
/// Levenberg–Marquardt loop may raise its damping a dozen times in each
/// of its iterations. On the density scenarios (concave KCl × 0.05, × 1,
/// × 4, 4 exposures) the strict figures move by less than their noise.
const MAX_PASSES: usize = 32;

/// Converged once a Newton step moves the centre and the width by less
/// than this (the sample axis' units): the error left is of the order of
/// its square, far below the reference's own stopping point.
const STEP_TOL: f64 = 1e-6;

/// The same for a Levenberg–Marquardt step, which converges only
/// linearly: the reference's tolerance.
const LM_STEP_TOL: f64 = 1e-9;

/// A descending step to a width this far past the accepted range (four
/// times its top) has run off along the flat direction of a slice without a ridge (offset and
/// amplitude trading against a wide Gaussian): no fit, where the
/// reference spends its 50 iterations to reject it by width.
const WIDTH_GIVE_UP: f64 = 4.0 * WIDTH_OK.1;

/// The reference's start for samples `y`, centre `c0` and width `s0`:
/// offset from the end samples, amplitude from the peak.
fn ridge_start(y: &[f64], c0: f64, s0: f64) -> [f64; 4] {
    let n = y.len();
    let b0 = 0.5 * (y[0] + y[n - 1]);
    let peak = y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    [b0, peak - b0, c0, s0]
}

/// [`fit_ridge`]'s fit of `y[k]` at `x0 + k`, from the same start, by
/// Newton steps (Levenberg–Marquardt where the Hessian is not positive
/// definite or the step does not descend).
pub fn fit_ridge_unit(x0: f64, y: &[f64], c0: f64, s0: f64) -> Option<RidgeFit> {
    if y.len() < 6 {
        return None;
    }
    fit_ridge_from(x0, y, ridge_start(y, c0, s0))
}

/// [`fit_ridge_unit`] from the start `p0` = (b, a, c, s).
fn fit_ridge_from(x0: f64, y: &[f64], p0: [f64; 4]) -> Option<RidgeFit> {
    if y.len() < 6 {
        return None;
    }
    let mut p = p0;
    // bufs[c] is the pass at p, bufs[1 − c] the trial's.
    let mut bufs = [EMPTY; 2];
    let mut c = 0;
    pass(x0, y, &p, &mut bufs[0]);
    let mut mu = 1e-3;
    let mut passes = 1;
    let add = |p: &[f64; 4], d: &[f64; 4]| [p[0] + d[0], p[1] + d[1], p[2] + d[2], p[3] + d[3]];
    let small = |d: &[f64; 4], tol: f64| d[2].abs() < tol && d[3].abs() < tol;
    'outer: for _ in 0..MAX_ITERATIONS {
        if passes >= MAX_PASSES {
            return None;
        }
        let cur = &bufs[c];
        let mut h = cur.jtj;
        for (m, row) in h.iter_mut().enumerate() {
            for (l, v) in row.iter_mut().enumerate() {
                *v -= cur.curv[m][l];
            }
        }
        if let Some(step) = cholesky_solve(&h, &cur.g) {
            let q = add(&p, &step);
            passes += 1;
            if q[3] > 0.0 && descends(x0, y, &q, &mut bufs, c) {
                (p, c) = (q, 1 - c);
                if p[3] > WIDTH_GIVE_UP {
                    return None;
                }
                if small(&step, STEP_TOL) {
                    break;
                }
                continue;
            }
            if small(&step, STEP_TOL) {
                // At the minimum to rounding: the step only lost ulps.
                break;
            }
        }
        // Levenberg–Marquardt, damping raised until a step descends.
        loop {
            let mut a = bufs[c].jtj;
            for (k, row) in a.iter_mut().enumerate() {
                row[k] *= 1.0 + mu;
            }
            let step = cholesky_solve(&a, &bufs[c].g)?;
            let q = add(&p, &step);
            if passes >= MAX_PASSES {
                return None;
            }
            passes += 1;
            if q[3] > 0.0 && descends(x0, y, &q, &mut bufs, c) {
                (p, c) = (q, 1 - c);
                if p[3] > WIDTH_GIVE_UP {
                    return None;
                }
                mu = (mu * 0.3).max(1e-9);
                if small(&step, LM_STEP_TOL) {
                    break 'outer;
                }
                break;
            }
            mu *= 10.0;
            if mu > 1e8 || small(&step, LM_STEP_TOL) {
                break 'outer;
            }
        }
    }
    // The centre's entry of (JᵀJ)⁻¹: the solution of JᵀJ z = e_c.
    let z = cholesky_solve(&bufs[c].jtj, &[0.0, 0.0, 1.0, 0.0])?;
    accepted(p, z[2], bufs[c].ss)
}

/// The pass at `q` into `bufs[1 − c]`; true when its residual is finite
/// and no larger than that of `bufs[c]` (the reference's test).
fn descends(x0: f64, y: &[f64], q: &[f64; 4], bufs: &mut [Pass; 2], c: usize) -> bool {
    let (lo, hi) = bufs.split_at_mut(1);
    let (cur, next) = if c == 0 {
        (&lo[0], &mut hi[0])
    } else {
        (&hi[0], &mut lo[0])
    };
    pass(x0, y, q, next);
    next.ss.is_finite() && next.ss <= cur.ss
}

/// [`fit_ridge_pair`]'s result: the two ridges' fits (with the common
/// offset and the window's residual) and the residual's degrees of freedom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RidgePair {
    pub ridges: [RidgeFit; 2],
    pub dof: usize,
}

/// A pair's fit has converged once a step moves its centres and widths
/// by less than this (pixels): a thousandth of the strict tolerance's
/// 0.35 px of ρ.
const PAIR_STEP_TOL: f64 = 1e-5;

/// Most iterations of a pair's fit: one that has not converged by then
/// is a neighbour without a ridge where its seed is (its amplitude and
/// width trading along a flat direction), and the slice keeps its lone fit.
const PAIR_ITERATIONS: usize = 25;

/// Parameters of a pair: `(b, a₁, c₁, s₁, a₂, c₂, s₂)`.
type P7 = [f64; 7];
type M7 = [[f64; 7]; 7];

/// One ridge's exponentials `e_k = exp(−q d_k²)`, `d_k = x0 + k − c`,
/// `q = 1 / 2 s²`, along a window by a recurrence: `e_{k+1} / e_k =
/// exp(−q (2 d_k + 1))`, whose ratio from one k to the next is `exp(−2q)`
/// (three exponentials instead of one a sample), each taken alone where
/// the recurrence's first factor would underflow. The lone fit's
/// [`pass`] and the pair's [`pair_pass`] take theirs from it.
struct Exps {
    e: f64,
    r: f64,
    ratio: f64,
    q: f64,
    d0: f64,
    inv_s: f64,
    direct: bool,
}

impl Exps {
    fn new(x0: f64, n: usize, c: f64, s: f64) -> Exps {
        let inv_s = 1.0 / s;
        let q = 0.5 * inv_s * inv_s;
        let d0 = x0 - c;
        let d_last = d0 + (n - 1) as f64;
        Exps {
            e: (-q * d0 * d0).exp(),
            r: (-q * (2.0 * d0 + 1.0)).exp(),
            ratio: (-2.0 * q).exp(),
            q,
            d0,
            inv_s,
            direct: q * d0.abs().max(d_last.abs()).powi(2) > MAX_RECURRENCE_EXP,
        }
    }

    /// Sample `k`'s offset d and exponential (`k` counted up from 0, one
    /// call each).
    fn at(&mut self, k: usize) -> (f64, f64) {
        let d = self.d0 + k as f64;
        let e = if self.direct {
            (-self.q * d * d).exp()
        } else {
            self.e
        };
        self.e *= self.r;
        self.r *= self.ratio;
        (d, e)
    }
}

/// One pass of the pair's model at `p` over `y[k]` at `x0 + k`: JᵀJ, Jᵀr
/// and the residual sum of squares. JᵀJ's upper triangle only, mirrored
/// after (the pairs are a third of a dense measurement).
fn pair_pass(x0: f64, y: &[f64], p: &P7) -> (M7, P7, f64) {
    let (mut jtj, mut jtr, mut ss) = ([[0.0; 7]; 7], [0.0; 7], 0.0);
    let mut exps = [0, 1].map(|r| Exps::new(x0, y.len(), p[2 + 3 * r], p[3 + 3 * r]));
    for (k, &yk) in y.iter().enumerate() {
        let mut f = p[0];
        let mut j = [0.0; 7];
        j[0] = 1.0;
        for (r, ex) in exps.iter_mut().enumerate() {
            let a = p[1 + 3 * r];
            let (d, e) = ex.at(k);
            // u = d / s², w = d² / s³: J = (e, a e u, a e w).
            let u = d * ex.inv_s * ex.inv_s;
            let w = u * d * ex.inv_s;
            let ae = a * e;
            f += ae;
            j[1 + 3 * r] = e;
            j[2 + 3 * r] = ae * u;
            j[3 + 3 * r] = ae * w;
        }
        let res = yk - f;
        for a in 0..7 {
            jtr[a] += j[a] * res;
            for b in a..7 {
                jtj[a][b] += j[a] * j[b];
            }
        }
        ss += res * res;
    }
    let mirrored = std::array::from_fn(|a| std::array::from_fn(|b| jtj[a.min(b)][a.max(b)]));
    (mirrored, jtr, ss)
}

/// Two Gaussian ridges on one offset, `b + Σ a_j exp(−(x − c_j)² / 2 s_j²)`,
/// fitted together to `y[k]` at `x0 + k` by Levenberg–Marquardt (as
/// [`fit_ridge`]) from centres `c0` and width `s0`: a slice of one streak
/// with a neighbour's ridge beside it, whose flank a lone Gaussian would
/// lean toward. Each ridge's `centre_var_unit` is its centre's entry of
/// (JᵀJ)⁻¹. `None` unless both converge to positive ridges of accepted
/// width, with at least two samples more than parameters. The passes take
/// the lone fit's shortcuts (the exponentials' recurrence, the LDLᵀ
/// solve on arrays); the tests hold them to a plain fit on nalgebra's
/// matrices with every exponential taken.
pub fn fit_ridge_pair(x0: f64, y: &[f64], c0: [f64; 2], s0: [f64; 2]) -> Option<RidgePair> {
    let n = y.len();
    if n < 9 {
        return None;
    }
    // The offset from the window's darkest sample (an end may lie on the
    // neighbour's flank), each amplitude from the sample nearest its centre.
    let b0 = y.iter().copied().fold(f64::INFINITY, f64::min);
    let amp = |c: f64| {
        let at = ((c - x0).round().max(0.0) as usize).min(n - 1);
        (y[at] - b0).max(1e-3)
    };
    let mut p: P7 = [b0, amp(c0[0]), c0[0], s0[0], amp(c0[1]), c0[1], s0[1]];
    let (mut jtj, mut jtr, mut ss) = pair_pass(x0, y, &p);
    // Nearly Gauss–Newton from the start: the start is the lone fit's
    // centre and width and the partner's seed, close to the minimum.
    let mut mu = 1e-6;
    let mut converged = false;
    for _ in 0..PAIR_ITERATIONS {
        let mut a = jtj;
        for (d, row) in a.iter_mut().enumerate() {
            row[d] *= 1.0 + mu;
        }
        let step = cholesky_solve(&a, &jtr)?;
        let q: P7 = std::array::from_fn(|d| p[d] + step[d]);
        let (jtj_q, jtr_q, ss_q) = pair_pass(x0, y, &q);
        let small = [2, 3, 5, 6].iter().all(|&d| step[d].abs() < PAIR_STEP_TOL);
        if ss_q.is_finite() && ss_q <= ss && q[3] > 0.0 && q[6] > 0.0 {
            (p, jtj, jtr, ss) = (q, jtj_q, jtr_q, ss_q);
            mu = (mu * 0.3).max(1e-9);
            if p[3] > WIDTH_GIVE_UP || p[6] > WIDTH_GIVE_UP {
                return None;
            }
            if small {
                converged = true;
                break;
            }
        } else {
            // A step this small that does not descend is at the minimum
            // to rounding: raising the damping would only shrink it.
            mu *= 10.0;
            if mu > 1e8 || small {
                converged = true;
                break;
            }
        }
    }
    if !converged {
        return None;
    }
    // Each centre's entry of (JᵀJ)⁻¹: the solution of JᵀJ z = e_c.
    let ridge = |r: usize| {
        let c = 2 + 3 * r;
        let z = cholesky_solve(&jtj, &std::array::from_fn(|d| f64::from(d == c)))?;
        accepted([p[0], p[1 + 3 * r], p[c], p[3 + 3 * r]], z[c], ss)
    };
    Some(RidgePair {
        ridges: [ridge(0)?, ridge(1)?],
        dof: n - 7,
    })
}

#[cfg(test)]
mod tests;
