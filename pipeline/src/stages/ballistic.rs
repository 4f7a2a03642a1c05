//! The ballistic path (docs/model.md §18): the outlet direction at the
//! ejection point from a straight-line fit to a gravity-bent streak.
//!
//! The refinement fits a straight line (the weighted principal axis) to a
//! streak whose image is bent by gravity: the granule rises or falls while
//! it flies, and a camera that does not look along the axle's vertical
//! through the streak sees that height as a radial shift about the
//! principal point. eq. 18 is exact only for the image of the straight 3-D
//! outlet path, the tangent of the flight at E. So the line is corrected by
//! the bias the same fit has on a model of the path:
//!
//! 1. the outlet state the line implies: θ_out and θ_vane by eqs. 10, 11,
//!    18, the velocity by eqs. 2–6 ([`outlet_from_theta_out`]);
//! 2. the model path: that state flown from E under gravity and the drag
//!    of the granule the rig names (`[measurement] granule`; none if it
//!    names none) ([`model::flight`]) and projected by the rig's
//!    straight-down pinhole ([`Camera`]);
//! 3. the model points: for every sample the line was fitted to (member
//!    pixels or profile slice centres), the model path's point at the same
//!    λ along the measured line, with the sample's weight, so the model is
//!    sampled exactly as the image was;
//! 4. their fit by [`principal_axis`], the refinement's own, and the tangent
//!    line at E, the image of the straight outlet path;
//! 5. the corrected line = measured line + (tangent − model fit), in
//!    (θ_T, ρ); back to step 1 with it, [`ITERATIONS`] times.
//!
//! At the fixed point the model path runs through the member pixels when
//! they lie on a flight of the model's drag, so the correction is exact
//! there (a proptest holds it to 1e-6° on drag-free flights, a test to
//! 1e-7° on a KCl granule's flight with its drag); a drag the rig does not
//! name bends the path a little more (about 3 % of gravity's bias for KCl,
//! more the further out the ring lies).
//!
//! [`Ballistic`] holds the rig's constants; [`Ballistic::correct_lines`]
//! corrects the extraction's lines in place.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use model::camera::{Attitude, Camera, Distortion, IdealPixel, Lens};
use model::flight::{FlightParams, FlightPath, fly_until};
use model::frame::{DiscFrame, DiscPoint};
use model::kinematics::{concave_correction, outlet_from_theta_out};
use model::rig::Rig;

use super::extract::{FittedLine, Refinement, principal_axis};
use super::geometry::{Kinematics, line_geometry};
use super::{FramePoint, PolarLine};

/// Gravity, m/s²: the rig states none; the simulator's default too.
pub const GRAVITY_M_S2: f64 = 9.81;

/// Fixed-point iterations of the correction: each shrinks the error by
/// the slope of the bias in θ_out (well under 1 %), so three leave far
/// below 1e-9°.
pub const ITERATIONS: usize = 3;

/// Spacing of the model path's nodes along the image, pixels: δ(λ) is
/// interpolated between them by cubics, whose error (h⁴ δ'''') is
/// ~1e-8 px at 4 px.
const NODE_SPACING_PX: f64 = 4.0;

/// Most nodes of one model path.
const MAX_NODES: usize = 4096;

/// RK4 step of the model flight, s: exact for a drag-free flight whatever
/// the step (the acceleration is constant), so only the node count matters;
/// with a granule's drag (K |v| ≈ 3 /s for KCl) its error is of order
/// (K |v| h)⁴, far below the 1e-7° the tests hold it to.
const FLIGHT_STEP_S: f64 = 1e-3;

/// The rig's constants for the correction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ballistic {
    kin: Kinematics,
    camera: Camera,
    params: FlightParams,
}

/// The model path of one outlet state, in the frame.
struct ModelPath {
    /// The image of the straight outlet path (the tangent at E).
    tangent: PolarLine,
    /// Projected positions at uniform times from E.
    nodes: Vec<DiscPoint>,
}

impl Ballistic {
    /// The correction for a rig: its straight-down camera (ideal pinhole at
    /// height H, placed so that A is the image of the axle).
    pub fn new(rig: &Rig, kin: Kinematics) -> Self {
        let mut lens = Lens {
            distortion: Distortion::NONE,
            ..rig.lens()
        };
        if rig.pose().is_some() {
            // The measurement plane of a posed camera is the virtual
            // straight-down camera's, with square pixels f̄ (docs/model.md §15).
            let f = rig.f_over_dp();
            lens.intrinsics.fx_px = f;
            lens.intrinsics.fy_px = f;
        }
        let h = rig.camera.height_above_ejection_plane_m;
        let k = &lens.intrinsics;
        let a = kin.frame.center.0;
        // The nominal camera images world (0, 0, 0) at
        // (c_x − f_x C_x / H, c_y + f_y C_y / H): A there fixes C.
        let centre = Point3::new(
            (k.cx_px - a.x) * h / k.fx_px,
            (a.y - k.cy_px) * h / k.fy_px,
            h,
        );
        Ballistic {
            kin,
            camera: Camera::new(lens, centre, Attitude::default()),
            params: FlightParams {
                drag_k_per_m: rig.drag_k_per_m(),
                g_m_s2: GRAVITY_M_S2,
                wind_m_s: Vector3::zeros(),
                step_s: FLIGHT_STEP_S,
            },
        }
    }

    /// A point of the ccw model frame (metres) in the measurement frame, or
    /// `None` behind the camera.
    fn project(&self, p: &Point3<f64>) -> Option<DiscPoint> {
        let frame: DiscFrame = self.kin.frame;
        let world = frame.sense.mirror_point(*p);
        let q: IdealPixel = self.camera.project_ideal(&world)?;
        Some(frame.from_ideal(q))
    }

    /// (θ_out, θ_vane in the frame) of a line: eqs. 10, 11 and 18.
    fn outlet(&self, line: &PolarLine) -> Option<(f64, f64)> {
        let k = &self.kin;
        let rho = line.rho();
        if !(rho > 0.0 && rho < k.r_vane_px) {
            return None;
        }
        let g = line_geometry(line, k.r_vane_px, k.principal);
        let theta_out = concave_correction(&k.vane, g.theta_out_im, g.y_et_p_px, k.f_over_dp);
        Some((theta_out, g.theta_vane))
    }

    /// The outlet state of (θ_out, θ_vane) flown under gravity and
    /// projected, until its λ along `line` passes `lam_end`.
    fn model_path(
        &self,
        theta_out: f64,
        theta_vane: f64,
        line: &PolarLine,
        lam_end: f64,
    ) -> Option<ModelPath> {
        let k = &self.kin;
        let vel = outlet_from_theta_out(&k.vane, k.omega, theta_out);
        let (s, c) = theta_vane.sin_cos();
        let r = k.vane.vane_radius_m;
        let e = Point3::new(r * c, r * s, 0.0);
        let v = Vector3::new(c, s, 0.0) * vel.v_r
            + Vector3::new(-s, c, 0.0) * vel.v_t
            + Vector3::z() * vel.v_k;
        // The image of a straight 3-D line is straight: two of its points
        // give the tangent at E exactly.
        let e_i = self.project(&e)?;
        let ahead = self.project(&(e + v * 1e-3))?;
        let tangent = line_through(e_i, ahead)?;
        let px_per_s = (ahead.0 - e_i.0).norm() / 1e-3;
        let lam = |p: &Point3<f64>| {
            self.project(p)
                .map_or(f64::INFINITY, |q| line.line.along(q))
        };
        let stop_at = lam_end + 2.0 * NODE_SPACING_PX;
        let path: FlightPath = fly_until(e, v, 0.0, &self.params, 1.0, |p| lam(p) >= stop_at);
        let t_end = path.t_end_s();
        let dt = NODE_SPACING_PX / px_per_s;
        if !(dt > 0.0 && t_end / dt < MAX_NODES as f64) {
            return None;
        }
        let n = (t_end / dt).ceil() as usize + 1;
        let nodes = (0..n)
            .map(|j| self.project(&path.position_at((j as f64 * dt).min(t_end))?))
            .collect::<Option<Vec<_>>>()?;
        Some(ModelPath { tangent, nodes })
    }

    /// The principal axis of the model path sampled at the samples' λ
    /// along `line`, with their weights; `buf` is a buffer.
    fn model_fit(
        path: &ModelPath,
        line: &PolarLine,
        samples: &[FramePoint],
        buf: &mut Vec<FramePoint>,
    ) -> Option<PolarLine> {
        let l = &line.line;
        let lam: Vec<f64> = path.nodes.iter().map(|&q| l.along(q)).collect();
        let off: Vec<f64> = path.nodes.iter().map(|&q| l.distance(q)).collect();
        if !lam.windows(2).all(|w| w[1] > w[0]) {
            return None;
        }
        buf.clear();
        for p in samples {
            let at = l.along(p.pos);
            let delta = interpolate(&lam, &off, at)?;
            let q = l.point_at(at).0 + l.normal.into_inner() * delta;
            buf.push(FramePoint {
                pos: DiscPoint(q),
                w: p.w,
                normal: None,
            });
        }
        let all: Vec<usize> = (0..buf.len()).collect();
        match principal_axis(buf, &all) {
            Refinement::Refined(fit) => Some(fit),
            Refinement::Failed(_) => None,
        }
    }

    /// The corrected line of `measured`, the principal axis of `samples`
    /// (the points it was fitted to, with their weights), or `measured`
    /// itself when the model cannot be built (a ρ outside the vane circle,
    /// a path that turns back in the image).
    pub fn correct(
        &self,
        samples: &[FramePoint],
        measured: &PolarLine,
        buf: &mut Vec<FramePoint>,
    ) -> PolarLine {
        let lam_end = samples
            .iter()
            .map(|p| measured.line.along(p.pos))
            .fold(f64::NEG_INFINITY, f64::max);
        let mut line = *measured;
        for _ in 0..ITERATIONS {
            let Some(next) = self.step(samples, measured, lam_end, &line, buf) else {
                return line;
            };
            line = next;
        }
        line
    }

    /// One fixed-point step from the current estimate `line`.
    fn step(
        &self,
        samples: &[FramePoint],
        measured: &PolarLine,
        lam_end: f64,
        line: &PolarLine,
        buf: &mut Vec<FramePoint>,
    ) -> Option<PolarLine> {
        let (theta_out, theta_vane) = self.outlet(line)?;
        let path = self.model_path(theta_out, theta_vane, measured, lam_end)?;
        let fit = Self::model_fit(&path, measured, samples, buf)?;
        let t = &path.tangent;
        let d_theta = wrap_pi(t.theta_t - fit.theta_t);
        let theta = (measured.theta_t + d_theta).rem_euclid(std::f64::consts::TAU);
        let rho = measured.rho() + (t.rho() - fit.rho());
        (theta.is_finite() && rho.is_finite()).then(|| PolarLine::new(theta, rho))
    }

    /// Every line corrected in place, `samples[k]` being line k's.
    pub fn correct_lines(&self, samples: &[Vec<FramePoint>], lines: &mut [FittedLine]) {
        // Each line's correction is its own (the buffer is scratch), so
        // the lines run in parallel with the same result.
        lines
            .par_iter_mut()
            .zip(samples)
            .for_each_init(Vec::new, |buf, (l, s)| {
                l.line = self.correct(s, &l.line, buf);
            });
    }
}

/// An angle difference in [−π, π).
fn wrap_pi(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * ((a + std::f64::consts::PI) / t).floor()
}

/// The line through `p` and `q`, moving from `p` to `q`, as (θ_T, ρ) with
/// the direction `d = (−sin θ_T, cos θ_T)`; ρ may come out negative for a
/// line that passes A on the other side, which the geometry then rejects.
fn line_through(p: DiscPoint, q: DiscPoint) -> Option<PolarLine> {
    let d = q.0 - p.0;
    let len = d.norm();
    if len.is_nan() || len <= 0.0 {
        return None;
    }
    // d = (−sin θ, cos θ) ⇒ θ = atan2(−d.x, d.y).
    let theta = (-d.x).atan2(d.y).rem_euclid(std::f64::consts::TAU);
    let rho = p.0.x * theta.cos() + p.0.y * theta.sin();
    Some(PolarLine::new(theta, rho))
}

/// The cubic (4-point Lagrange) interpolant of `y(x)` at `at`, `x`
/// increasing; `None` outside `[x₀, x_last]` or with fewer than 4 nodes.
fn interpolate(x: &[f64], y: &[f64], at: f64) -> Option<f64> {
    let n = x.len();
    if n < 4 || !(at >= x[0] && at <= x[n - 1]) {
        return None;
    }
    let i = x.partition_point(|&v| v <= at).clamp(2, n - 2) - 2;
    let (xs, ys) = (&x[i..i + 4], &y[i..i + 4]);
    let mut sum = 0.0;
    for j in 0..4 {
        let mut w = 1.0;
        for m in 0..4 {
            if m != j {
                w *= (at - xs[m]) / (xs[j] - xs[m]);
            }
        }
        sum += w * ys[j];
    }
    Some(sum)
}

#[cfg(test)]
mod tests;
