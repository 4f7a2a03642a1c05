//! Levenberg–Marquardt on the raw-pixel reprojection error over
//! `p = (rvec, tvec)`, with the exact Jacobian: the lens's distortion
//! Jacobian ([`model::camera::Distortion::distort_with_jacobian`]) times the
//! pinhole's, times the derivative of `R(v) X` in the rotation vector
//! (Gallego & Yezzi, "A compact formula for the derivative of a 3-D
//! rotation in exponential coordinates", 2015):
//! `∂(R X)/∂v = −R [X]× (v vᵀ + (Rᵀ − I) [v]×) / ‖v‖²`.

use model::camera::Lens;
use model::pose::Pose;
use nalgebra::{Matrix2x6, Matrix3, Matrix6, Rotation3, Vector3, Vector6};

use super::Mark;

/// Most iterations before the solve is declared not converged.
const MAX_ITERATIONS: usize = 200;

/// A converged parameter vector.
pub(super) struct Solution {
    pub params: Vector6<f64>,
    /// Sum of squared residuals, px².
    pub cost: f64,
    pub iterations: usize,
}

/// `(rvec, tvec)` as a [`Pose`].
pub(super) fn pose_of(p: &Vector6<f64>) -> Pose {
    Pose {
        rvec: [p[0], p[1], p[2]],
        tvec: [p[3], p[4], p[5]],
    }
}

fn params_of(pose: &Pose) -> Vector6<f64> {
    let (r, t) = (pose.rvec, pose.tvec);
    Vector6::new(r[0], r[1], r[2], t[0], t[1], t[2])
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `∂(R(v) X)/∂v` (module docs); at `v → 0` its limit `−[X]×`.
pub(super) fn rotation_jacobian(v: &Vector3<f64>, x: &Vector3<f64>) -> Matrix3<f64> {
    let r = Rotation3::new(*v);
    let n2 = v.norm_squared();
    if n2 < 1e-24 {
        return -skew(x);
    }
    let rm = r.matrix();
    -rm * skew(x) * (v * v.transpose() + (rm.transpose() - Matrix3::identity()) * skew(v)) / n2
}

/// The raw pixel of disc point `x` and its Jacobian in `p`, or `None` when
/// the point is at or behind the camera plane.
pub(super) fn project(
    lens: &Lens,
    p: &Vector6<f64>,
    rot: &Rotation3<f64>,
    x: &Vector3<f64>,
    with_jacobian: bool,
) -> Option<([f64; 2], Matrix2x6<f64>)> {
    let v = Vector3::new(p[0], p[1], p[2]);
    let xc = rot * x + Vector3::new(p[3], p[4], p[5]);
    if xc.z <= 1e-9 {
        return None;
    }
    let (nx, ny) = (xc.x / xc.z, xc.y / xc.z);
    let (d, jd) = lens.distortion.distort_with_jacobian(nx, ny);
    let k = &lens.intrinsics;
    let raw = [k.fx_px * d[0] + k.cx_px, k.fy_px * d[1] + k.cy_px];
    let mut jac = Matrix2x6::zeros();
    if with_jacobian {
        // Raw pixel in normalized coordinates: diag(fx, fy) · J_dist.
        let jr = nalgebra::Matrix2::new(
            k.fx_px * jd[0][0],
            k.fx_px * jd[0][1],
            k.fy_px * jd[1][0],
            k.fy_px * jd[1][1],
        );
        // Normalized coordinates in camera coordinates.
        let iz = 1.0 / xc.z;
        let jn = nalgebra::Matrix2x3::new(iz, 0.0, -nx * iz, 0.0, iz, -ny * iz);
        let jc = jr * jn;
        jac.fixed_view_mut::<2, 3>(0, 0)
            .copy_from(&(jc * rotation_jacobian(&v, x)));
        jac.fixed_view_mut::<2, 3>(0, 3).copy_from(&jc);
    }
    Some((raw, jac))
}

/// Sum of squared residuals, or `None` when a mark is behind the camera.
fn cost(lens: &Lens, marks: &[Mark], p: &Vector6<f64>) -> Option<f64> {
    let rot = Rotation3::new(Vector3::new(p[0], p[1], p[2]));
    let mut s = 0.0;
    for m in marks {
        let (q, _) = project(lens, p, &rot, &m.disc_m.coords, false)?;
        s += (q[0] - m.raw.0.x).powi(2) + (q[1] - m.raw.0.y).powi(2);
    }
    Some(s)
}

/// `JᵀJ`, `Jᵀr` and the cost at `p` (`None` when a mark is behind).
fn normal_equations(
    lens: &Lens,
    marks: &[Mark],
    p: &Vector6<f64>,
) -> Option<(Matrix6<f64>, Vector6<f64>, f64)> {
    let rot = Rotation3::new(Vector3::new(p[0], p[1], p[2]));
    let (mut jtj, mut jtr, mut c) = (Matrix6::zeros(), Vector6::zeros(), 0.0);
    for m in marks {
        let (q, j) = project(lens, p, &rot, &m.disc_m.coords, true)?;
        let r = nalgebra::Vector2::new(q[0] - m.raw.0.x, q[1] - m.raw.0.y);
        jtj += j.transpose() * j;
        jtr += j.transpose() * r;
        c += r.norm_squared();
    }
    Some((jtj, jtr, c))
}

/// `JᵀJ` at `p` (for the covariance; zeros if a mark is behind, which a
/// converged solution rules out).
pub(super) fn normal_matrix(lens: &Lens, marks: &[Mark], p: &Vector6<f64>) -> Matrix6<f64> {
    normal_equations(lens, marks, p)
        .map(|(m, _, _)| m)
        .unwrap_or_else(Matrix6::zeros)
}

/// Projected − recorded positions, raw pixels (NaN for a mark behind).
pub(super) fn residuals(lens: &Lens, marks: &[Mark], pose: &Pose) -> Vec<[f64; 2]> {
    let p = params_of(pose);
    let rot = pose.rotation();
    marks
        .iter()
        .map(|m| match project(lens, &p, &rot, &m.disc_m.coords, false) {
            Some((q, _)) => [q[0] - m.raw.0.x, q[1] - m.raw.0.y],
            None => [f64::NAN; 2],
        })
        .collect()
}

/// The rotation vector of the same rotation with angle in [0, π].
fn canonical_rvec(p: &mut Vector6<f64>) {
    let v = Vector3::new(p[0], p[1], p[2]);
    let a = v.norm();
    if a > std::f64::consts::PI {
        let w = v * (1.0 - std::f64::consts::TAU / a);
        p[0] = w.x;
        p[1] = w.y;
        p[2] = w.z;
    }
}

/// Refines a start. Converged when a step no longer changes the parameters
/// (relative 1e-14) or no damping finds a lower cost (the cost is at its
/// floor); an error after [`MAX_ITERATIONS`].
pub(super) fn refine(lens: &Lens, marks: &[Mark], start: Pose) -> Result<Solution, String> {
    let mut p = params_of(&start);
    let (mut jtj, mut jtr, mut c) = normal_equations(lens, marks, &p)
        .ok_or("the linear start puts a mark behind the camera")?;
    let mut lambda = 1e-3;
    for it in 1..=MAX_ITERATIONS {
        let mut accepted = None;
        while lambda <= 1e16 {
            let mut a = jtj;
            for i in 0..6 {
                a[(i, i)] += lambda * (jtj[(i, i)] + 1e-30);
            }
            let step = a.cholesky().map(|ch| ch.solve(&(-jtr)));
            if let Some(step) = step {
                let trial = p + step;
                if let Some(tc) = cost(lens, marks, &trial)
                    && tc < c
                {
                    accepted = Some((trial, step));
                    break;
                }
            }
            lambda *= 10.0;
        }
        let Some((trial, step)) = accepted else {
            // No damping lowers the cost: p is the minimum to rounding.
            return Ok(finish(p, c, it));
        };
        lambda = (lambda / 10.0).max(1e-12);
        p = trial;
        (jtj, jtr, c) =
            normal_equations(lens, marks, &p).ok_or("a step put a mark behind the camera")?;
        if step.norm() <= 1e-14 * (1.0 + p.norm()) || c == 0.0 {
            return Ok(finish(p, c, it));
        }
    }
    Err(format!(
        "Levenberg–Marquardt did not converge in {MAX_ITERATIONS} iterations \
         (reprojection RMS {:.3} px)",
        (c / marks.len() as f64).sqrt()
    ))
}

fn finish(mut p: Vector6<f64>, cost: f64, iterations: usize) -> Solution {
    canonical_rvec(&mut p);
    Solution {
        params: p,
        cost,
        iterations,
    }
}
