//! Ziou's recursive line filter (MODEL.md §8.2).
//!
//! Two sampled kernels, `f` (line detection) and `g` (smoothing), both of
//! the form `h(n) = (P sin ω|n| + Q cos ω|n|) e^{−α|n|}`, are applied as the
//! sum of a causal part (`n ≥ 0`) and an anticausal part (`n ≥ 1` mirrored),
//! each a second-order recursion with the denominator
//! `1 − 2e^{−α}cos ω z⁻¹ + e^{−2α} z⁻²`. Main types:
//! - [`KernelCoefficients`]: the continuous-form constants `a, b, A, B` of
//!   the paper for given `α, ω`, and the sampled kernels;
//! - [`Recursion`]: the recursion coefficients of one kernel, with the
//!   steady states used at the borders;
//! - [`ZiouFilter`]: both kernels, ready to run on `f32` images;
//! - [`Responses`]: the 2-D outputs (smoothed image, responses across
//!   columns and across rows) over a rectangular window.
//!
//! Borders are handled by replicating the edge sample to infinity: the
//! recursions start from their exact steady state for a constant input, so
//! the result equals direct convolution of the replicate-extended signal.
//!
//! Layout for speed: the row passes run on blocks of `LANES` rows at once
//! (one row per vector lane, the block interleaved in a small scratch), the
//! column passes sweep whole row segments (one column per lane), so no
//! image-sized transpose is made. Image-sized buffers are taken from and
//! returned to a small pool ([`crate::pool`]): fresh
//! pages fault on first touch, which cost as much as the filter itself.

use std::ops::{Add, Mul, Sub};

use rayon::prelude::*;

use crate::pool::{recycle_buffer, take_buffer_dirty};

/// Scalars the recursions run on (`f32` for images, `f64` for tests). The
/// inner kernels are written per concrete type (by a macro) so the compiler
/// vectorises them.
pub trait Real:
    Copy
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Send
    + Sync
    + 'static
{
    fn from_f64(v: f64) -> Self;
    fn zero() -> Self {
        Self::from_f64(0.0)
    }
    /// The larger of two values (either, if one is NaN: the other).
    fn max_of(self, other: Self) -> Self;
    /// The largest absolute value of a slice (0 for an empty one).
    fn max_abs(v: &[Self]) -> Self;
    /// `cur = c0 x + c1 xp + c2 p1 + c3 p2`, element-wise (equal lengths).
    fn causal_row(
        cur: &mut [Self],
        x: &[Self],
        xp: &[Self],
        p1: &[Self],
        p2: &[Self],
        c: [Self; 4],
    );
    /// The causal recursion `y[u] = c0 x[u] + c1 x[u−1] + c2 y[u−1] +
    /// c3 y[u−2]` along `u`, in every lane of `x` and `y` (one row each),
    /// started from the steady states `g · x[0]` (`x[−1] = x[0]`).
    fn causal_lanes(y: &mut [[Self; LANES]], x: &[[Self; LANES]], c: [Self; 4], g: Self);
    /// The anticausal recursion `z[u] = c0 x[u+1] + c1 x[u+2] + c2 z[u+1] +
    /// c3 z[u+2]` along `u` in every lane, started from the steady state
    /// `g · x[n−1]` (`x[n] = x[n+1] = x[n−1]`), added to `y`.
    fn anticausal_lanes(y: &mut [[Self; LANES]], x: &[[Self; LANES]], c: [Self; 4], g: Self);
    /// `y = c0 x1 + c1 x2 + c2 y1 + c3 y2; y2 ← y; cur += y`, element-wise.
    fn anticausal_row(
        cur: &mut [Self],
        y2: &mut [Self],
        y1: &[Self],
        x1: &[Self],
        x2: &[Self],
        c: [Self; 4],
    );
}

/// Lanes of the fixed-width inner loops.
const LANES: usize = 8;

macro_rules! impl_real {
    ($t:ty) => {
        impl Real for $t {
            fn from_f64(v: f64) -> Self {
                v as $t
            }

            fn max_of(self, other: Self) -> Self {
                self.max(other)
            }

            // Eight running maxima the compiler can vectorise (a maximum
            // does not depend on the order of its operands).
            fn max_abs(v: &[$t]) -> $t {
                let mut acc = [0.0 as $t; 8];
                let chunks = v.chunks_exact(8);
                let tail = chunks
                    .remainder()
                    .iter()
                    .fold(0.0 as $t, |m, x| m.max(x.abs()));
                for c in chunks {
                    for (a, x) in acc.iter_mut().zip(c) {
                        *a = a.max(x.abs());
                    }
                }
                acc.iter().fold(tail, |m, x| m.max(*x))
            }

            // Not inlined on purpose: as a function its slice arguments are
            // known not to alias, which lets the compiler vectorise it. Plain
            // zipped element loops: the compiler picks the vector width.
            #[inline(never)]
            fn causal_row(cur: &mut [$t], x: &[$t], xp: &[$t], p1: &[$t], p2: &[$t], c: [$t; 4]) {
                let n = cur.len();
                let (x, xp, p1, p2) = (&x[..n], &xp[..n], &p1[..n], &p2[..n]);
                for ((((o, a), b), y1), y2) in cur.iter_mut().zip(x).zip(xp).zip(p1).zip(p2) {
                    *o = c[0] * a + c[1] * b + c[2] * y1 + c[3] * y2;
                }
            }

            #[inline(never)]
            fn causal_lanes(y: &mut [[$t; LANES]], x: &[[$t; LANES]], c: [$t; 4], g: $t) {
                let Some(x0) = x.first() else {
                    return;
                };
                let mut xp = *x0;
                let mut p1 = [0.0; LANES];
                for l in 0..LANES {
                    p1[l] = g * x0[l];
                }
                let mut p2 = p1;
                for (o, xi) in y.iter_mut().zip(x) {
                    let mut v = [0.0; LANES];
                    for l in 0..LANES {
                        v[l] = c[0] * xi[l] + c[1] * xp[l] + c[2] * p1[l] + c[3] * p2[l];
                    }
                    *o = v;
                    xp = *xi;
                    p2 = p1;
                    p1 = v;
                }
            }

            #[inline(never)]
            fn anticausal_lanes(y: &mut [[$t; LANES]], x: &[[$t; LANES]], c: [$t; 4], g: $t) {
                let Some(xl) = x.last() else {
                    return;
                };
                let (mut x1, mut x2) = (*xl, *xl);
                let mut p1 = [0.0; LANES];
                for l in 0..LANES {
                    p1[l] = g * xl[l];
                }
                let mut p2 = p1;
                for (o, xi) in y.iter_mut().zip(x).rev() {
                    let mut v = [0.0; LANES];
                    for l in 0..LANES {
                        v[l] = c[0] * x1[l] + c[1] * x2[l] + c[2] * p1[l] + c[3] * p2[l];
                    }
                    for l in 0..LANES {
                        o[l] += v[l];
                    }
                    x2 = x1;
                    x1 = *xi;
                    p2 = p1;
                    p1 = v;
                }
            }

            #[inline(never)]
            fn anticausal_row(
                cur: &mut [$t],
                y2: &mut [$t],
                y1: &[$t],
                x1: &[$t],
                x2: &[$t],
                c: [$t; 4],
            ) {
                let n = cur.len();
                let (y2, y1, x1, x2) = (&mut y2[..n], &y1[..n], &x1[..n], &x2[..n]);
                for ((((o, z2), z1), a), b) in cur.iter_mut().zip(y2).zip(y1).zip(x1).zip(x2) {
                    let y = c[0] * a + c[1] * b + c[2] * z1 + c[3] * *z2;
                    *z2 = y;
                    *o += y;
                }
            }
        }
    };
}

impl_real!(f32);
impl_real!(f64);

/// The paper's constants for given α and ω.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KernelCoefficients {
    pub alpha: f64,
    pub omega: f64,
    /// Detection kernel `f(n) = (a sin ω|n| + b cos ω|n|) e^{−α|n|}`.
    pub a: f64,
    pub b: f64,
    /// Smoothing kernel `g(n) = (A sin ω|n| + B cos ω|n|) e^{−α|n|}`.
    pub big_a: f64,
    pub big_b: f64,
}

impl KernelCoefficients {
    /// MODEL.md §8.2's closed forms.
    pub fn new(alpha: f64, omega: f64) -> Self {
        let e1 = (-alpha).exp();
        let e2 = (-2.0 * alpha).exp();
        let (s, co) = omega.sin_cos();
        let q = alpha * alpha + omega * omega;
        let c = (1.0 - 2.0 * e1 * co + e2) * q * q
            / (8.0 * alpha * omega * e2 * s * s + 2.0 * alpha * omega * (e2 - 1.0).powi(2));
        let a = c * (e2 - 1.0);
        let b = 2.0 * c * e1 * s;
        let aw = alpha * alpha - omega * omega;
        let big_a = -(a * aw - 2.0 * alpha * omega * b) / (q * q);
        let big_b = -(b * aw + 2.0 * alpha * omega * a) / (q * q);
        KernelCoefficients {
            alpha,
            omega,
            a,
            b,
            big_a,
            big_b,
        }
    }

    /// The sampled detection kernel `f(n)`.
    pub fn f(&self, n: i64) -> f64 {
        let m = n.unsigned_abs() as f64;
        (self.a * (self.omega * m).sin() + self.b * (self.omega * m).cos())
            * (-self.alpha * m).exp()
    }

    /// The sampled smoothing kernel `g(n)`.
    pub fn g(&self, n: i64) -> f64 {
        let m = n.unsigned_abs() as f64;
        (self.big_a * (self.omega * m).sin() + self.big_b * (self.omega * m).cos())
            * (-self.alpha * m).exp()
    }

    /// Half-width beyond which both kernels are below `tol` of their peak.
    pub fn support(&self, tol: f64) -> usize {
        // The envelope decays as e^{−α n}; the sine term grows at most linearly.
        let mut n = 1usize;
        while (-self.alpha * n as f64).exp() * (1.0 + self.omega * n as f64 * 1e3) > tol
            && n < 100_000
        {
            n += 1;
        }
        n
    }
}

/// Recursion coefficients of one symmetric kernel
/// `h(n) = (P sin ω|n| + Q cos ω|n|) e^{−α|n|}`:
///
/// causal `y⁺(n) = n0 x(n) + n1 x(n−1) + d1 y⁺(n−1) + d2 y⁺(n−2)` (taps `n ≥ 0`),
/// anticausal `y⁻(n) = m1 x(n+1) + m2 x(n+2) + d1 y⁻(n+1) + d2 y⁻(n+2)` (taps `n ≥ 1`),
/// output `y⁺ + y⁻`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recursion<T> {
    pub n0: T,
    pub n1: T,
    pub m1: T,
    pub m2: T,
    pub d1: T,
    pub d2: T,
    /// Sum of the causal taps: the causal output for a constant unit input.
    pub causal_gain: T,
    /// Sum of the anticausal taps.
    pub anticausal_gain: T,
}

impl Recursion<f64> {
    /// From the kernel's sine and cosine weights `P, Q` and `α, ω`.
    pub fn new(p: f64, q: f64, alpha: f64, omega: f64) -> Self {
        let e1 = (-alpha).exp();
        let e2 = (-2.0 * alpha).exp();
        let (s, co) = omega.sin_cos();
        let n0 = q;
        let n1 = e1 * (p * s - q * co);
        let m1 = e1 * (p * s + q * co);
        let m2 = -q * e2;
        let d1 = 2.0 * e1 * co;
        let d2 = -e2;
        let den = 1.0 - d1 - d2;
        Recursion {
            n0,
            n1,
            m1,
            m2,
            d1,
            d2,
            causal_gain: (n0 + n1) / den,
            anticausal_gain: (m1 + m2) / den,
        }
    }

    /// The same coefficients in another scalar type.
    pub fn cast<T: Real>(&self) -> Recursion<T> {
        Recursion {
            n0: T::from_f64(self.n0),
            n1: T::from_f64(self.n1),
            m1: T::from_f64(self.m1),
            m2: T::from_f64(self.m2),
            d1: T::from_f64(self.d1),
            d2: T::from_f64(self.d2),
            causal_gain: T::from_f64(self.causal_gain),
            anticausal_gain: T::from_f64(self.anticausal_gain),
        }
    }
}

/// Filters one signal: `out = h * x` with the edges replicated.
pub fn filter_1d<T: Real>(r: &Recursion<T>, x: &[T], out: &mut [T]) {
    let n = x.len();
    assert_eq!(out.len(), n, "filter_1d: output length");
    if n == 0 {
        return;
    }
    // Causal pass, started from the steady state of a constant x[0].
    let mut xp = x[0];
    let mut y1 = r.causal_gain * x[0];
    let mut y2 = y1;
    for i in 0..n {
        let y = r.n0 * x[i] + r.n1 * xp + r.d1 * y1 + r.d2 * y2;
        out[i] = y;
        xp = x[i];
        y2 = y1;
        y1 = y;
    }
    // Anticausal pass, started from the steady state of a constant x[n−1].
    let last = x[n - 1];
    let (mut x1, mut x2) = (last, last);
    let mut y1 = r.anticausal_gain * last;
    let mut y2 = y1;
    for i in (0..n).rev() {
        let y = r.m1 * x1 + r.m2 * x2 + r.d1 * y1 + r.d2 * y2;
        out[i] = out[i] + y;
        x2 = x1;
        x1 = x[i];
        y2 = y1;
        y1 = y;
    }
}

/// Both kernels of the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZiouFilter {
    pub coefficients: KernelCoefficients,
    /// Detection kernel `f`.
    pub f: Recursion<f64>,
    /// Smoothing kernel `g`.
    pub g: Recursion<f64>,
}

impl ZiouFilter {
    /// The filter for given α and ω (the paper: 0.75 and 0.01).
    pub fn new(alpha: f64, omega: f64) -> Self {
        let k = KernelCoefficients::new(alpha, omega);
        ZiouFilter {
            coefficients: k,
            f: Recursion::new(k.a, k.b, alpha, omega),
            g: Recursion::new(k.big_a, k.big_b, alpha, omega),
        }
    }
}

/// The filter's outputs over a `w × h` window, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Responses<T> {
    pub w: usize,
    pub h: usize,
    /// `g` along rows × `g` along columns: the smoothed image.
    pub smooth: Vec<T>,
    /// `f` along rows × `g` along columns: the response across columns
    /// (large on the axis of a bright, roughly vertical line).
    pub across_columns: Vec<T>,
    /// `g` along rows × `f` along columns: the response across rows.
    pub across_rows: Vec<T>,
    /// The largest absolute value of the filtered window (the magnitude of
    /// the image's values, for noise floors).
    pub input_max_abs: T,
}

/// A disc of the window that need not be filtered (the inside of the
/// ring, less a margin): centre and radius in window pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hole {
    pub cx: f64,
    pub cy: f64,
    pub radius: f64,
}

impl Hole {
    /// Row intervals of the columns `c0..c1` (length `n`) outside the hole.
    fn intervals(hole: Option<&Hole>, c0: usize, c1: usize, n: usize) -> Vec<(usize, usize)> {
        let Some(hl) = hole else {
            return vec![(0, n)];
        };
        // The strip column farthest from the centre bounds the hole's extent.
        let far = ((c0 as f64 - hl.cx).abs()).max((c1 as f64 - 1.0 - hl.cx).abs());
        let half2 = hl.radius * hl.radius - far * far;
        if half2 <= 0.0 {
            return vec![(0, n)];
        }
        let half = half2.sqrt();
        let top = (hl.cy - half).ceil().max(0.0) as usize;
        let bot = ((hl.cy + half).floor() + 1.0).max(0.0) as usize;
        if bot <= top + 1 || top >= n {
            return vec![(0, n)];
        }
        let mut v = Vec::new();
        if top > 0 {
            v.push((0, top.min(n)));
        }
        if bot < n {
            v.push((bot, n));
        }
        v
    }
}

/// Returns the three buffers of a [`Responses`] to the pool.
pub fn recycle_responses<T: Real>(r: Responses<T>) {
    recycle_buffer(r.smooth);
    recycle_buffer(r.across_columns);
    recycle_buffer(r.across_rows);
}

/// Rows per block of the row pass: the recursions of `LANES` neighbouring
/// rows run side by side in the lanes of `[T; LANES]` arrays, which the
/// compiler maps onto vector registers.
type Lanes<T> = [T; LANES];

/// Width of the column strips handed to the threads: wide enough for
/// vectorised inner loops, narrow enough that a strip of every buffer stays
/// in cache during its two sweeps.
const STRIP: usize = 64;

/// Per-thread scratch of the row pass: a block of `LANES` rows interleaved
/// (`x[u][l]` is pixel `u` of the block's row `l`) and the causal outputs
/// of both kernels in the same layout.
struct RowScratch<T> {
    x: Vec<Lanes<T>>,
    ya: Vec<Lanes<T>>,
    yb: Vec<Lanes<T>>,
}

impl<T: Real> RowScratch<T> {
    fn new(w: usize) -> Self {
        let z = [T::zero(); LANES];
        RowScratch {
            x: vec![z; w],
            ya: vec![z; w],
            yb: vec![z; w],
        }
    }
}

/// The row pass of two recursions `ra`, `rb` over the `nl ≤ LANES` rows
/// of one block starting at row `r0` of `src` (`w` wide), on the column
/// intervals `cols` (each filtered on its own, its ends replicated). The
/// results go to `oa`, `ob` (the block's rows, row-major); columns outside
/// every interval are left as they are. Lanes past `nl` repeat the last
/// row and are discarded. Returns the largest absolute value of the rows.
#[allow(clippy::too_many_arguments)]
fn row_block<T: Real>(
    ra: &Recursion<T>,
    rb: &Recursion<T>,
    src: &[T],
    w: usize,
    r0: usize,
    nl: usize,
    cols: &[(usize, usize)],
    oa: &mut [T],
    ob: &mut [T],
    s: &mut RowScratch<T>,
) -> T {
    let mut level = T::zero();
    let rows: [&[T]; LANES] = std::array::from_fn(|l| {
        let r = r0 + l.min(nl - 1);
        &src[r * w..(r + 1) * w]
    });
    for row in &rows[..nl] {
        level = level.max_of(T::max_abs(row));
    }
    // Interleaved in 8 × 8 tiles, a fixed-size transpose the compiler can
    // turn into shuffles.
    let tiles = w / LANES;
    for (t, tile) in s.x[..tiles * LANES].chunks_exact_mut(LANES).enumerate() {
        let u = t * LANES;
        let block: [[T; LANES]; LANES] = std::array::from_fn(|l| {
            rows[l][u..u + LANES]
                .try_into()
                .unwrap_or([T::zero(); LANES])
        });
        for (k, xu) in tile.iter_mut().enumerate() {
            *xu = std::array::from_fn(|l| block[l][k]);
        }
    }
    for (u, xu) in s.x.iter_mut().enumerate().skip(tiles * LANES) {
        *xu = std::array::from_fn(|l| rows[l][u]);
    }
    // The columns outside every interval (the hole) are set to zero.
    let mut next = 0;
    for &(u0, u1) in cols.iter().chain(std::iter::once(&(w, w))) {
        let (u0, u1) = (u0.min(w), u1.min(w));
        if u0 > next {
            for l in 0..nl {
                oa[l * w + next..l * w + u0].fill(T::zero());
                ob[l * w + next..l * w + u0].fill(T::zero());
            }
        }
        next = next.max(u1);
        if u0 >= u1 {
            continue;
        }
        let x = &s.x[u0..u1];
        let (ya, yb) = (&mut s.ya[u0..u1], &mut s.yb[u0..u1]);
        let (ca, cb) = ([ra.n0, ra.n1, ra.d1, ra.d2], [rb.n0, rb.n1, rb.d1, rb.d2]);
        T::causal_lanes(ya, x, ca, ra.causal_gain);
        T::causal_lanes(yb, x, cb, rb.causal_gain);
        let (ca, cb) = ([ra.m1, ra.m2, ra.d1, ra.d2], [rb.m1, rb.m2, rb.d1, rb.d2]);
        T::anticausal_lanes(ya, x, ca, ra.anticausal_gain);
        T::anticausal_lanes(yb, x, cb, rb.anticausal_gain);
        // Back to the block's rows.
        for l in 0..nl {
            let row_a = &mut oa[l * w + u0..l * w + u1];
            for (o, y) in row_a.iter_mut().zip(ya.iter()) {
                *o = y[l];
            }
            let row_b = &mut ob[l * w + u0..l * w + u1];
            for (o, y) in row_b.iter_mut().zip(yb.iter()) {
                *o = y[l];
            }
        }
    }
    level
}

/// Row pass of two recursions over the whole window, blocks of `LANES`
/// rows in parallel. Pixels inside `hole` (the conservative intervals of
/// [`Hole::intervals`], per block) are left at zero.
fn row_pass<T: Real>(
    ra: &Recursion<T>,
    rb: &Recursion<T>,
    src: &[T],
    w: usize,
    h: usize,
    hole: Option<&Hole>,
) -> (Vec<T>, Vec<T>, T) {
    // Every pixel is written, the hole's with zeros.
    let mut a = take_buffer_dirty::<T>(w * h);
    let mut b = take_buffer_dirty::<T>(w * h);
    if w == 0 || h == 0 {
        return (a, b, T::zero());
    }
    // The hole with its axes swapped: its "columns" are the window's rows.
    let hole_t = hole.map(|hl| Hole {
        cx: hl.cy,
        cy: hl.cx,
        radius: hl.radius,
    });
    // The input's largest magnitude comes along, from the rows as they are
    // copied (the order of a maximum's operands does not matter).
    let level = a
        .par_chunks_mut(LANES * w)
        .zip(b.par_chunks_mut(LANES * w))
        .enumerate()
        .map_init(
            || RowScratch::new(w),
            |s, (k, (ca, cb))| {
                let r0 = k * LANES;
                let nl = ca.len() / w;
                let cols = Hole::intervals(hole_t.as_ref(), r0, r0 + nl, w);
                row_block(ra, rb, src, w, r0, nl, &cols, ca, cb, s)
            },
        )
        .reduce(T::zero, T::max_of);
    (a, b, level)
}

/// One `STRIP`-wide block of columns of the column pass: its columns
/// `j0..j1` relative to its group's first column, and its row intervals
/// (from [`Hole::intervals`] on the block alone, so they do not depend on
/// how the blocks are grouped onto threads).
struct ColumnBlock {
    j0: usize,
    j1: usize,
    rows: Vec<(usize, usize)>,
}

impl ColumnBlock {
    /// The interval holding row `r`, if any.
    #[inline]
    fn interval(&self, r: usize) -> Option<(usize, usize)> {
        self.rows
            .iter()
            .copied()
            .find(|&(r0, r1)| r >= r0 && r < r1)
    }
}

/// A run of adjacent columns of a group that share one row interval at a
/// given row (or that all lie in the hole there): one call of the inner
/// kernels serves them all.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Span {
    j0: usize,
    j1: usize,
    rows: Option<(usize, usize)>,
}

/// For each of the `h` rows, the group's blocks merged into spans (most
/// rows, away from the hole, are a single span).
fn row_spans(blocks: &[ColumnBlock], h: usize) -> Vec<Vec<Span>> {
    (0..h)
        .map(|r| {
            let mut spans: Vec<Span> = Vec::new();
            for b in blocks {
                let rows = b.interval(r);
                match spans.last_mut() {
                    Some(s) if s.rows == rows && s.j1 == b.j0 => s.j1 = b.j1,
                    _ => spans.push(Span {
                        j0: b.j0,
                        j1: b.j1,
                        rows,
                    }),
                }
            }
            spans
        })
        .collect()
}

/// One recursion of the column pass over a group: its coefficients, its
/// source (`w` wide, row-major) and the group's row segments of its output,
/// with its scratch rows.
struct ColumnJob<'a, T> {
    rec: Recursion<T>,
    src: &'a [T],
    out: Vec<&'a mut [T]>,
    init: Vec<T>,
    ym: [Vec<T>; 2],
}

/// The column pass of several recursions over a group of columns starting
/// at column `c0`: `job.out[r]` is row `r`'s segment of a job's output over
/// the group. The sweeps go row by row across the whole group and, within a
/// row, through every job, so memory is read in order, a source row read
/// by two jobs is read from cache the second time, and the inner loops
/// vectorise over long runs. Each span's row interval is filtered on its
/// own, its ends replicated; rows outside every interval are set to zero.
fn column_group<T: Real>(jobs: &mut [ColumnJob<T>], w: usize, c0: usize, spans: &[Vec<Span>]) {
    let h = spans.len();
    for job in jobs.iter_mut() {
        let n = job.out.first().map_or(0, |r| r.len());
        job.init.resize(n, T::zero());
        job.ym[0].resize(n, T::zero());
        job.ym[1].resize(n, T::zero());
    }
    // Causal pass: rows r0−1 and r0−2 of an interval take the steady state
    // of its row r0. Rows outside every interval (the hole) are set to zero.
    for (r, row_spans) in spans.iter().enumerate() {
        for job in jobs.iter_mut() {
            let rec = job.rec;
            let src = job.src;
            let row = |r: usize, s: &Span| &src[r * w + c0 + s.j0..r * w + c0 + s.j1];
            let (done, rest) = job.out.split_at_mut(r);
            let cur = &mut *rest[0];
            for sp in row_spans {
                let Some((r0, _)) = sp.rows else {
                    cur[sp.j0..sp.j1].fill(T::zero());
                    continue;
                };
                let x = row(r, sp);
                let ini = &mut job.init[sp.j0..sp.j1];
                if r == r0 {
                    for (i, v) in ini.iter_mut().zip(x) {
                        *i = rec.causal_gain * *v;
                    }
                }
                let xp = row(if r > r0 { r - 1 } else { r0 }, sp);
                let p1: &[T] = if r > r0 {
                    &done[r - 1][sp.j0..sp.j1]
                } else {
                    ini
                };
                let p2: &[T] = if r > r0 + 1 {
                    &done[r - 2][sp.j0..sp.j1]
                } else {
                    ini
                };
                let c = [rec.n0, rec.n1, rec.d1, rec.d2];
                T::causal_row(&mut cur[sp.j0..sp.j1], x, xp, p1, p2, c);
            }
        }
    }
    // Anticausal pass: rows r1 and r1+1 of an interval replicate its row
    // r1−1. y⁻(r+2) and y⁻(r+1) live in the scratch rows of parities r and
    // r+1; the new y⁻(r) overwrites y⁻(r+2).
    for r in (0..h).rev() {
        for job in jobs.iter_mut() {
            let rec = job.rec;
            let src = job.src;
            let row = |r: usize, s: &Span| &src[r * w + c0 + s.j0..r * w + c0 + s.j1];
            let [ya, yb] = &mut job.ym;
            let (y2, y1) = if r % 2 == 0 { (ya, yb) } else { (yb, ya) };
            let cur = &mut *job.out[r];
            for sp in &spans[r] {
                let Some((_, r1)) = sp.rows else {
                    continue;
                };
                let (z2, z1) = (&mut y2[sp.j0..sp.j1], &mut y1[sp.j0..sp.j1]);
                if r + 1 == r1 {
                    for ((p, q), v) in z1.iter_mut().zip(z2.iter_mut()).zip(row(r, sp)) {
                        *p = rec.anticausal_gain * *v;
                        *q = *p;
                    }
                }
                let x1 = row((r + 1).min(r1 - 1), sp);
                let x2 = row((r + 2).min(r1 - 1), sp);
                let c = [rec.m1, rec.m2, rec.d1, rec.d2];
                T::anticausal_row(&mut cur[sp.j0..sp.j1], z2, z1, x1, x2, c);
            }
        }
    }
}

/// Splits a row-major `w`-wide buffer into per-group lists of row segments
/// (`gw` columns each), so threads own disjoint column groups.
fn group_rows<T>(buf: &mut [T], w: usize, gw: usize) -> Vec<Vec<&mut [T]>> {
    let h = buf.len() / w;
    let mut groups: Vec<Vec<&mut [T]>> =
        (0..w.div_ceil(gw)).map(|_| Vec::with_capacity(h)).collect();
    for row in buf.chunks_mut(w) {
        for (group, seg) in groups.iter_mut().zip(row.chunks_mut(gw)) {
            group.push(seg);
        }
    }
    groups
}

/// Runs the separable 2-D filter on a row-major `w × h` window: the row
/// passes of `g` and `f` in blocks of rows (lanes across rows), then the
/// three column passes on whole row segments (lanes across columns), each
/// written straight into the window's layout.
/// Pixels inside `hole` are skipped where whole blocks allow (zero there;
/// elsewhere inside it they are meaningless); outside it, the results
/// equal those without a hole up to the replicated-border transient, which
/// has decayed by e^{−α·margin} at a distance `margin` from the hole.
/// Every output value is computed by the same operations whatever the
/// rayon thread count.
pub fn responses<T: Real>(
    filter: &ZiouFilter,
    src: &[T],
    w: usize,
    h: usize,
    hole: Option<Hole>,
) -> Responses<T> {
    assert_eq!(src.len(), w * h, "responses: window size");
    let f: Recursion<T> = filter.f.cast();
    let g: Recursion<T> = filter.g.cast();
    // g and f along the rows.
    let (gx, fx, input_max_abs) = row_pass(&g, &f, src, w, h, hole.as_ref());
    // Every pixel is written, the hole's with zeros.
    let mut smooth = take_buffer_dirty::<T>(w * h);
    let mut across_columns = take_buffer_dirty::<T>(w * h);
    let mut across_rows = take_buffer_dirty::<T>(w * h);
    if w > 0 && h > 0 {
        // Along the columns: smooth = g·(g x), across columns = g·(f x),
        // across rows = f·(g x). One group of whole blocks per thread.
        let n_blocks = w.div_ceil(STRIP);
        let per = n_blocks.div_ceil(rayon::current_num_threads().max(1));
        let gw = per * STRIP;
        let jobs: Vec<_> = group_rows(&mut smooth, w, gw)
            .into_iter()
            .zip(group_rows(&mut across_columns, w, gw))
            .zip(group_rows(&mut across_rows, w, gw))
            .enumerate()
            .collect();
        jobs.into_par_iter().for_each(|(k, ((sm, cx), ry))| {
            let c0 = k * gw;
            let c1 = (c0 + gw).min(w);
            let blocks: Vec<ColumnBlock> = (c0..c1)
                .step_by(STRIP)
                .map(|b0| {
                    let b1 = (b0 + STRIP).min(c1);
                    ColumnBlock {
                        j0: b0 - c0,
                        j1: b1 - c0,
                        rows: Hole::intervals(hole.as_ref(), b0, b1, h),
                    }
                })
                .collect();
            let spans = row_spans(&blocks, h);
            let job = |rec: Recursion<T>, src, out| ColumnJob {
                rec,
                src,
                out,
                init: Vec::new(),
                ym: [Vec::new(), Vec::new()],
            };
            let mut jobs = [job(g, &gx, sm), job(f, &gx, ry), job(g, &fx, cx)];
            column_group(&mut jobs, w, c0, &spans);
        });
    }
    recycle_buffer(gx);
    recycle_buffer(fx);
    Responses {
        w,
        h,
        smooth,
        across_columns,
        across_rows,
        input_max_abs,
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    fn paper() -> ZiouFilter {
        ZiouFilter::new(0.75, 0.01)
    }

    /// Direct convolution with the sampled kernel over a long support, the
    /// signal extended by replicating its ends.
    fn direct(kernel: impl Fn(i64) -> f64, x: &[f64], half: i64) -> Vec<f64> {
        let n = x.len() as i64;
        (0..n)
            .map(|i| {
                (-half..=half)
                    .map(|k| kernel(k) * x[(i - k).clamp(0, n - 1) as usize])
                    .sum()
            })
            .collect()
    }

    fn signal(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|i| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let noise = (s >> 11) as f64 / (1u64 << 53) as f64;
                10.0 * noise + if i % 37 < 3 { 50.0 } else { 0.0 } + 0.1 * i as f64
            })
            .collect()
    }

    #[test]
    fn kernel_sums_are_zero_and_one() {
        let k = paper().coefficients;
        let sf: f64 = (-2000..=2000).map(|n| k.f(n)).sum();
        let sg: f64 = (-2000..=2000).map(|n| k.g(n)).sum();
        assert!(sf.abs() < 1e-12, "Σf = {sf:e}");
        assert!((sg - 1.0).abs() < 1e-12, "Σg = {sg}");
        // A bright line gives a positive ridge with negative side lobes.
        assert!(k.f(0) > 0.0 && k.f(3) < 0.0 && k.g(0) > 0.0);
    }

    #[test]
    fn recursion_reproduces_the_sampled_kernels_exactly() {
        let filt = paper();
        let k = filt.coefficients;
        // The impulse response of the recursion is the sampled kernel.
        let n = 201;
        let mut imp = vec![0.0; n];
        imp[100] = 1.0;
        let mut out = vec![0.0; n];
        filter_1d(&filt.f, &imp, &mut out);
        for i in 0..n {
            let want = k.f(i as i64 - 100);
            assert!(
                (out[i] - want).abs() <= 1e-12 * k.f(0),
                "f({}) {} vs {want}",
                i as i64 - 100,
                out[i]
            );
        }
        filter_1d(&filt.g, &imp, &mut out);
        for i in 0..n {
            assert!((out[i] - k.g(i as i64 - 100)).abs() <= 1e-12 * k.g(0));
        }
    }

    #[test]
    fn recursion_equals_direct_convolution_with_replicated_borders() {
        let filt = paper();
        let k = filt.coefficients;
        for (len, seed) in [(300usize, 1u64), (17, 2), (1, 3), (2, 4)] {
            let x = signal(len, seed);
            for (rec, kernel) in [
                (filt.f, Box::new(|n| k.f(n)) as Box<dyn Fn(i64) -> f64>),
                (filt.g, Box::new(|n| k.g(n))),
            ] {
                let want = direct(&kernel, &x, 200);
                let mut got = vec![0.0; len];
                filter_1d(&rec, &x, &mut got);
                // Relative to the largest output the kernel could give on this
                // signal (a constant signal gives f * x ≈ 0 exactly).
                let l1: f64 = (-200..=200).map(|n| kernel(n).abs()).sum();
                let scale = l1 * x.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                for i in 0..len {
                    let err = (got[i] - want[i]).abs() / scale;
                    assert!(
                        err < 1e-9,
                        "len {len} i {i}: {} vs {} (rel {err:e})",
                        got[i],
                        want[i]
                    );
                }
            }
        }
    }

    #[test]
    fn a_hole_changes_nothing_outside_its_margin() {
        let filt = paper();
        let (w, h) = (400usize, 380usize);
        let img: Vec<f32> = signal(w * h, 5).iter().map(|v| *v as f32).collect();
        let full = responses(&filt, &img, w, h, None);
        let (cx, cy, rad) = (200.0, 190.0, 150.0);
        let hole = Hole {
            cx,
            cy,
            radius: rad,
        };
        let holed = responses(&filt, &img, w, h, Some(hole));
        let mut skipped = 0;
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let d = (x as f64 - cx).hypot(y as f64 - cy);
                if d < rad && holed.smooth[i] == 0.0 {
                    skipped += 1;
                }
                if d > rad + 24.0 {
                    for (a, b) in [
                        (full.smooth[i], holed.smooth[i]),
                        (full.across_columns[i], holed.across_columns[i]),
                        (full.across_rows[i], holed.across_rows[i]),
                    ] {
                        assert!(
                            (a - b).abs() <= 1e-4 * full.smooth[i].abs().max(1.0),
                            "({x},{y}): {a} vs {b}"
                        );
                    }
                }
            }
        }
        assert!(skipped > 2000, "only {skipped} pixels skipped");
    }

    #[test]
    fn recycled_buffers_do_not_change_the_results() {
        let filt = paper();
        let (w, h) = (150usize, 130usize);
        let hole = Some(Hole {
            cx: 70.0,
            cy: 60.0,
            radius: 40.0,
        });
        let a: Vec<f32> = signal(w * h, 11).iter().map(|v| *v as f32).collect();
        let b: Vec<f32> = signal(w * h, 12).iter().map(|v| 3.0 * *v as f32).collect();
        let fresh = responses(&filt, &b, w, h, hole);
        // Buffers that held another image's responses, and one larger.
        for _ in 0..3 {
            recycle_responses(responses(&filt, &a, w, h, hole));
            {
                let big: Vec<f32> = signal((w + 10) * (h - 5), 13)
                    .iter()
                    .map(|v| *v as f32)
                    .collect();
                recycle_responses(responses(&filt, &big, w + 10, h - 5, None));
            }
            let again = responses(&filt, &b, w, h, hole);
            assert_eq!(again, fresh);
            recycle_responses(again);
        }
    }

    #[test]
    fn two_d_responses_equal_separable_direct_convolution() {
        let filt = paper();
        let k = filt.coefficients;
        let (w, h) = (70usize, 45usize);
        let img = signal(w * h, 9);
        let r = responses(&filt, &img, w, h, None);
        // Reference: direct 2-D convolution with the product kernels.
        let at = |x: i64, y: i64| {
            img[(y.clamp(0, h as i64 - 1) * w as i64 + x.clamp(0, w as i64 - 1)) as usize]
        };
        let half = 60i64;
        for &(x, y) in &[(0i64, 0i64), (35, 20), (69, 44), (3, 40), (50, 1)] {
            let mut want = [0.0f64; 3];
            for dy in -half..=half {
                for dx in -half..=half {
                    let v = at(x - dx, y - dy);
                    want[0] += k.g(dx) * k.g(dy) * v;
                    want[1] += k.f(dx) * k.g(dy) * v;
                    want[2] += k.g(dx) * k.f(dy) * v;
                }
            }
            let i = y as usize * w + x as usize;
            let got = [r.smooth[i], r.across_columns[i], r.across_rows[i]];
            for c in 0..3 {
                let err = (got[c] - want[c]).abs() / want[0].abs().max(1.0);
                assert!(
                    err < 1e-9,
                    "({x},{y}) output {c}: {} vs {}",
                    got[c],
                    want[c]
                );
            }
        }
    }
}
