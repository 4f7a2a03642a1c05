//! Distortion correction of line-pixel positions (MODEL.md §6), fast.
//!
//! [`UndistortMap`] samples the raw → ideal map of a [`Lens`] on a coarse
//! grid of raw pixels; between nodes it interpolates bilinearly, which is a
//! good starting point and gives the local inverse Jacobian, and
//! [`UndistortMap::exact`] then polishes with Newton steps on the exact
//! forward model `Lens::raw_from_ideal`, to far below 1e-6 px. A lens
//! without distortion maps identically.

use nalgebra::Point2;

use crate::camera::{IdealPixel, Lens, RawPixel};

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
        }
    }

    /// Bilinear interpolation of the map and its derivative (∂ideal/∂raw).
    fn interp(&self, u: f64, v: f64) -> ([f64; 2], [[f64; 2]; 2]) {
        let fx = ((u - self.x0) / self.step).clamp(0.0, (self.nx - 1) as f64);
        let fy = ((v - self.y0) / self.step).clamp(0.0, (self.ny - 1) as f64);
        let i = (fx.floor() as usize).min(self.nx.saturating_sub(2));
        let j = (fy.floor() as usize).min(self.ny.saturating_sub(2));
        let (tx, ty) = (fx - i as f64, fy - j as f64);
        let i1 = (i + 1).min(self.nx - 1);
        let j1 = (j + 1).min(self.ny - 1);
        let n = |a: usize, b: usize| self.nodes[b * self.nx + a];
        let (p00, p10, p01, p11) = (n(i, j), n(i1, j), n(i, j1), n(i1, j1));
        let mut q = [0.0; 2];
        let mut jac = [[0.0; 2]; 2];
        for k in 0..2 {
            q[k] = p00[k] * (1.0 - tx) * (1.0 - ty)
                + p10[k] * tx * (1.0 - ty)
                + p01[k] * (1.0 - tx) * ty
                + p11[k] * tx * ty;
            jac[k][0] = ((p10[k] - p00[k]) * (1.0 - ty) + (p11[k] - p01[k]) * ty) / self.step;
            jac[k][1] = ((p01[k] - p00[k]) * (1.0 - tx) + (p11[k] - p10[k]) * tx) / self.step;
        }
        (q, jac)
    }

    /// Approximate ideal position (interpolated; within a few hundredths of
    /// a pixel for usual lenses), for masks.
    pub fn approx(&self, u: f64, v: f64) -> [f64; 2] {
        if self.identity {
            return [u, v];
        }
        self.interp(u, v).0
    }

    /// The ideal position of a raw position, exact to the forward model.
    pub fn exact(&self, u: f64, v: f64) -> [f64; 2] {
        if self.identity {
            return [u, v];
        }
        let (mut q, jinv) = self.interp(u, v);
        for _ in 0..6 {
            let r = self
                .lens
                .raw_from_ideal(IdealPixel(Point2::new(q[0], q[1])))
                .0;
            let (ex, ey) = (r.x - u, r.y - v);
            if ex.abs() < 1e-10 && ey.abs() < 1e-10 {
                break;
            }
            q[0] -= jinv[0][0] * ex + jinv[0][1] * ey;
            q[1] -= jinv[1][0] * ex + jinv[1][1] * ey;
        }
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Distortion, Intrinsics};

    #[test]
    fn exact_inverts_the_forward_model() {
        let lens = Lens {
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
        };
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
            let a = map.approx(u, v);
            assert!((a[0] - q[0]).abs() < 0.2 && (a[1] - q[1]).abs() < 0.2);
        }
    }
}
