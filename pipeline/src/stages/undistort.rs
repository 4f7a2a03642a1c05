//! Distortion correction of line-pixel positions (docs/model.md §6), fast,
//! and the step that puts the line pixels into the frame seen from above
//! ([`frame_points`], docs/model.md §1 and §8).
//!
//! [`UndistortMap`] samples the raw → ideal map of a [`Lens`] on a coarse
//! grid of raw pixels; between nodes it interpolates bilinearly, which is a
//! good starting point, and [`UndistortMap::exact`] then polishes with
//! Newton steps on the exact forward model `Lens::raw_from_ideal` and its
//! analytic Jacobian, to far below 1e-6 px. A lens
//! without distortion maps identically.

use nalgebra::{Point2, UnitVector2};
use rayon::prelude::*;

use model::camera::{IdealPixel, Lens, RawPixel};
use model::frame::DiscFrame;

use super::FramePoint;
use super::filter::resize_dirty;
use super::rectify::Plane;
use super::ridges::LinePixel;
use crate::gray::BinaryImage;

/// Grid of ideal positions at raw nodes `(x0 + i·step, y0 + j·step)`.
#[derive(Debug, Clone)]
pub struct UndistortMap {
    lens: Lens,
    identity: bool,
    x0: f64,
    y0: f64,
    step: f64,
    nx: usize,
    ny: usize,
    nodes: Vec<[f64; 2]>,
    /// `1 / fx`, `1 / fy`: the Newton steps multiply rather than divide.
    inv_f: [f64; 2],
}

impl UndistortMap {
    /// A map covering the raw rectangle `[x0, x1] × [y0, y1]`.
    pub fn new(lens: &Lens, x0: f64, y0: f64, x1: f64, y1: f64, step: f64) -> Self {
        let identity = lens.distortion.is_none();
        let nx = ((x1 - x0) / step).ceil().max(1.0) as usize + 1;
        let ny = ((y1 - y0) / step).ceil().max(1.0) as usize + 1;
        let mut nodes = Vec::new();
        if !identity {
            nodes.reserve(nx * ny);
            for j in 0..ny {
                for i in 0..nx {
                    let p = RawPixel(Point2::new(x0 + i as f64 * step, y0 + j as f64 * step));
                    let q = lens.ideal_from_raw(p).0;
                    nodes.push([q.x, q.y]);
                }
            }
        }
        UndistortMap {
            lens: *lens,
            identity,
            x0,
            y0,
            step,
            nx,
            ny,
            nodes,
            inv_f: [1.0 / lens.intrinsics.fx_px, 1.0 / lens.intrinsics.fy_px],
        }
    }

    /// Bilinear interpolation of the map alone (no derivative).
    fn interp(&self, u: f64, v: f64) -> [f64; 2] {
        let fx = ((u - self.x0) / self.step).clamp(0.0, (self.nx - 1) as f64);
        let fy = ((v - self.y0) / self.step).clamp(0.0, (self.ny - 1) as f64);
        let i = (fx as usize).min(self.nx.saturating_sub(2));
        let j = (fy as usize).min(self.ny.saturating_sub(2));
        let (tx, ty) = (fx - i as f64, fy - j as f64);
        let i1 = (i + 1).min(self.nx - 1);
        let j1 = (j + 1).min(self.ny - 1);
        let n = |a: usize, b: usize| self.nodes[b * self.nx + a];
        let (p00, p10, p01, p11) = (n(i, j), n(i1, j), n(i, j1), n(i1, j1));
        let mut q = [0.0; 2];
        for k in 0..2 {
            q[k] = p00[k] * (1.0 - tx) * (1.0 - ty)
                + p10[k] * tx * (1.0 - ty)
                + p01[k] * (1.0 - tx) * ty
                + p11[k] * tx * ty;
        }
        q
    }

    /// Approximate ideal position (interpolated; within a few hundredths of
    /// a pixel for usual lenses): the reference of [`UndistortMap::approx_row`].
    #[cfg(test)]
    pub fn approx(&self, u: f64, v: f64) -> [f64; 2] {
        if self.identity {
            return [u, v];
        }
        self.interp(u, v)
    }

    /// Approximate (interpolated) ideal positions, within a few hundredths
    /// of a pixel for usual lenses, for masks: at the raw points `(u0 + k·du, v)`,
    /// `k = 0..out.len()`, in one sweep: along a row the bilinear blend
    /// between two rows of nodes is made once per node, leaving one linear
    /// interpolation per point (equal to the pointwise bilinear
    /// interpolation up to rounding).
    pub fn approx_row(&self, v: f64, u0: f64, du: f64, out: &mut [[f64; 2]]) {
        if self.identity {
            for (k, q) in out.iter_mut().enumerate() {
                *q = [u0 + k as f64 * du, v];
            }
            return;
        }
        let fy = ((v - self.y0) / self.step).clamp(0.0, (self.ny - 1) as f64);
        let j = (fy as usize).min(self.ny.saturating_sub(2));
        let ty = fy - j as f64;
        let j1 = (j + 1).min(self.ny - 1);
        let blend: Vec<[f64; 2]> = (0..self.nx)
            .map(|i| {
                let (a, b) = (self.nodes[j * self.nx + i], self.nodes[j1 * self.nx + i]);
                [a[0] * (1.0 - ty) + b[0] * ty, a[1] * (1.0 - ty) + b[1] * ty]
            })
            .collect();
        let inv = 1.0 / self.step;
        let last = (self.nx - 1) as f64;
        for (k, q) in out.iter_mut().enumerate() {
            let fx = ((u0 + k as f64 * du - self.x0) * inv).clamp(0.0, last);
            let i = (fx as usize).min(self.nx.saturating_sub(2));
            let tx = fx - i as f64;
            let (a, b) = (blend[i], blend[(i + 1).min(self.nx - 1)]);
            *q = [a[0] * (1.0 - tx) + b[0] * tx, a[1] * (1.0 - tx) + b[1] * tx];
        }
    }

    /// The forward model `raw_from_ideal` at `q` and its Jacobian
    /// ∂raw/∂ideal, from the distortion polynomial's derivatives.
    #[inline]
    fn forward(&self, q: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
        let k = &self.lens.intrinsics;
        let d = &self.lens.distortion;
        let (x, y) = (
            (q[0] - k.cx_px) * self.inv_f[0],
            (q[1] - k.cy_px) * self.inv_f[1],
        );
        let ([xd, yd], [[jxx, jxy], [_, jyy]]) = d.distort_with_jacobian(x, y);
        let raw = [k.fx_px * xd + k.cx_px, k.fy_px * yd + k.cy_px];
        // In pixels: diag(fx, fy) · J · diag(1/fx, 1/fy).
        let jac = [
            [jxx, jxy * k.fx_px * self.inv_f[1]],
            [jxy * k.fy_px * self.inv_f[0], jyy],
        ];
        (raw, jac)
    }

    /// The ideal position of a raw position, exact to the forward model:
    /// Newton's method on the distortion polynomial with its exact
    /// Jacobian, from the interpolated start, which converges
    /// quadratically (two steps to about 1e-13 px for usual lenses).
    pub fn exact(&self, u: f64, v: f64) -> [f64; 2] {
        if self.identity {
            return [u, v];
        }
        let mut q = self.interp(u, v);
        for _ in 0..8 {
            let (residual, step, regular) = self.newton_step(q, [u, v]);
            if (residual[0].abs() < 1e-10 && residual[1].abs() < 1e-10) || !regular {
                break;
            }
            q[0] -= step[0];
            q[1] -= step[1];
            // Convergence is quadratic: after a step under 1e-6 px the
            // residual is of order 1e-12 px times the distortion's
            // curvature, so a further evaluation to confirm it is skipped.
            if converged(step) {
                break;
            }
        }
        q
    }

    /// One Newton step from the ideal position `q` towards the raw position
    /// `raw`: the residual `raw_from_ideal(q) − raw`, the step to subtract
    /// from `q`, and whether the Jacobian is regular (the step is
    /// meaningless where it is not). No branch, so neighbouring positions'
    /// steps overlap in [`UndistortMap::exact_many`].
    #[inline]
    fn newton_step(&self, q: [f64; 2], raw: [f64; 2]) -> ([f64; 2], [f64; 2], bool) {
        let (f, j) = self.forward(q);
        let (ex, ey) = (f[0] - raw[0], f[1] - raw[1]);
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        let inv = 1.0 / det;
        let step = [
            (j[1][1] * ex - j[0][1] * ey) * inv,
            (j[0][0] * ey - j[1][0] * ex) * inv,
        ];
        ([ex, ey], step, det.abs() >= 1e-12)
    }

    /// [`UndistortMap::exact`] of many raw positions into `out` (same
    /// length). Each position takes the two Newton steps that usually
    /// suffice, in a loop without branches, so the work of neighbouring
    /// positions overlaps; a position whose second step is not yet below
    /// 1e-6 px (or whose Jacobian is degenerate) is redone by `exact`.
    pub fn exact_many(&self, raw: &[[f64; 2]], out: &mut [[f64; 2]]) {
        assert_eq!(raw.len(), out.len(), "exact_many: lengths");
        if self.identity {
            out.copy_from_slice(raw);
            return;
        }
        for (o, r) in out.iter_mut().zip(raw) {
            *o = self.interp(r[0], r[1]);
        }
        let mut redo = Vec::new();
        for (k, (q, r)) in out.iter_mut().zip(raw).enumerate() {
            let mut done = true;
            for last in [false, true] {
                let (_, step, regular) = self.newton_step(*q, *r);
                q[0] -= step[0];
                q[1] -= step[1];
                done &= regular & (!last | converged(step));
            }
            if !done {
                redo.push(k);
            }
        }
        for k in redo {
            out[k] = self.exact(raw[k][0], raw[k][1]);
        }
    }
}

/// The line pixels inside the ring `[inner, outer]` (radius about A_i in
/// the measurement `plane`) as points of `frame`, in pixel order, replacing the contents of
/// `points`; each is also set in `binary`. `exact` is a buffer for the
/// ideal positions. The Newton polish is the costly part: it runs on
/// rayon's threads, in fixed chunks of pixels.
#[allow(clippy::too_many_arguments)]
pub fn frame_points(
    map: &UndistortMap,
    plane: &Plane,
    frame: &DiscFrame,
    (inner, outer): (f64, f64),
    pixels: &[LinePixel],
    exact: &mut Vec<[f64; 2]>,
    points: &mut Vec<FramePoint>,
    binary: &mut BinaryImage,
) {
    // Every value is written by `exact_many`.
    resize_dirty(exact, pixels.len());
    exact
        .par_chunks_mut(1024)
        .zip(pixels.par_chunks(1024))
        .for_each_init(Vec::new, |raw, (q, px)| {
            raw.clear();
            raw.extend(px.iter().map(|p| [p.u, p.v]));
            map.exact_many(raw, q);
        });
    points.clear();
    points.reserve(pixels.len());
    let w = binary.width as usize;
    for (p, q) in pixels.iter().zip(exact.iter()) {
        let ideal = IdealPixel(Point2::new(q[0], q[1]));
        let f = frame.from_ideal(plane.plane_point(ideal));
        let r = f.0.x.hypot(f.0.y);
        // (NaN, beyond a rectified camera's horizon, fails the test.)
        if !(r >= inner && r <= outer) {
            continue;
        }
        binary.data[p.iv as usize * w + p.iu as usize] = 255;
        // The normal in the frame: v flipped (and mirrored for cw).
        points.push(FramePoint {
            pos: f,
            w: p.strength as f64,
            normal: p.normal.map(|n| {
                let n = plane.plane_normal(ideal, n);
                UnitVector2::new_unchecked(frame.vector_from_ideal(n.into_inner()))
            }),
        });
    }
}

/// A Newton step small enough to end the iteration.
#[inline]
fn converged(step: [f64; 2]) -> bool {
    step[0].abs() < 1e-6 && step[1].abs() < 1e-6
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::camera::{Distortion, Intrinsics};

    /// A strongly distorted lens with tangential terms.
    fn test_lens() -> Lens {
        Lens {
            width_px: 400,
            height_px: 300,
            intrinsics: Intrinsics {
                fx_px: 380.0,
                fy_px: 381.0,
                cx_px: 201.0,
                cy_px: 148.0,
            },
            distortion: Distortion {
                k1: -0.25,
                k2: 0.1,
                p1: 0.001,
                p2: -0.002,
                k3: -0.01,
            },
        }
    }

    #[test]
    fn exact_inverts_the_forward_model() {
        let lens = test_lens();
        let map = UndistortMap::new(&lens, 0.0, 0.0, 399.0, 299.0, 16.0);
        for k in 0..500 {
            let u = (k as f64 * 37.17) % 399.0;
            let v = (k as f64 * 11.91) % 299.0;
            let q = map.exact(u, v);
            let back = lens.raw_from_ideal(IdealPixel(Point2::new(q[0], q[1]))).0;
            assert!(
                (back.x - u).abs() < 1e-8 && (back.y - v).abs() < 1e-8,
                "{u},{v}"
            );
            // The analytic Jacobian against central differences of the
            // lens's own forward model.
            let (raw, jac) = map.forward(q);
            assert!((raw[0] - back.x).abs() < 1e-9 && (raw[1] - back.y).abs() < 1e-9);
            let h = 1e-4;
            for c in 0..2 {
                let mut qp = q;
                let mut qm = q;
                qp[c] += h;
                qm[c] -= h;
                let fp = lens.raw_from_ideal(IdealPixel(Point2::new(qp[0], qp[1]))).0;
                let fm = lens.raw_from_ideal(IdealPixel(Point2::new(qm[0], qm[1]))).0;
                let d = [(fp.x - fm.x) / (2.0 * h), (fp.y - fm.y) / (2.0 * h)];
                for r in 0..2 {
                    assert!(
                        (jac[r][c] - d[r]).abs() < 1e-6,
                        "∂raw{r}/∂ideal{c} at {u},{v}: {} vs {}",
                        jac[r][c],
                        d[r]
                    );
                }
            }
            let a = map.approx(u, v);
            assert!((a[0] - q[0]).abs() < 0.2 && (a[1] - q[1]).abs() < 0.2);
        }
    }

    #[test]
    fn batch_equals_pointwise_exact_inverse() {
        let lens = test_lens();
        let map = UndistortMap::new(&lens, -0.5, -0.5, 399.5, 299.5, 32.0);
        let raw: Vec<[f64; 2]> = (0..2000)
            .map(|k| {
                [
                    (k as f64 * 37.17) % 400.0 - 0.5,
                    (k as f64 * 11.91) % 300.0 - 0.5,
                ]
            })
            .collect();
        let mut out = vec![[0.0; 2]; raw.len()];
        map.exact_many(&raw, &mut out);
        for (r, q) in raw.iter().zip(&out) {
            let back = lens.raw_from_ideal(IdealPixel(Point2::new(q[0], q[1]))).0;
            assert!(
                (back.x - r[0]).abs() < 1e-9 && (back.y - r[1]).abs() < 1e-9,
                "{r:?} → {q:?} → {back:?}"
            );
            let e = map.exact(r[0], r[1]);
            assert!((e[0] - q[0]).abs() < 1e-9 && (e[1] - q[1]).abs() < 1e-9);
        }
    }

    #[test]
    fn row_sweep_equals_pointwise_approximation() {
        let lens = test_lens();
        let map = UndistortMap::new(&lens, -0.5, -0.5, 399.5, 299.5, 32.0);
        let mut row = vec![[0.0; 2]; 101];
        for v in [-0.5, 0.0, 17.3, 150.0, 299.5] {
            map.approx_row(v, -0.5, 4.0, &mut row);
            for (k, q) in row.iter().enumerate() {
                let p = map.approx(-0.5 + 4.0 * k as f64, v);
                assert!(
                    (q[0] - p[0]).abs() < 1e-9 && (q[1] - p[1]).abs() < 1e-9,
                    "{k} at v = {v}: {q:?} vs {p:?}"
                );
            }
        }
    }
}
