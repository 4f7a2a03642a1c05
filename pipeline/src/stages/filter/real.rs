//! The scalar types the filter's recursions run on, and their inner
//! kernels written per concrete type (by a macro) so the compiler
//! vectorises them: plain zipped loops and `[T; LANES]` lane arrays, no
//! intrinsics.

use std::ops::{Add, Mul, Sub};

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
pub const LANES: usize = 8;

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
