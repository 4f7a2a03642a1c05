//! The camera's pose from a few marks of known position (PnP): the
//! measurement side of `spreadcam pose`.
//!
//! Given at least [`MIN_MARKS`] [`Mark`]s — points of the disc frame
//! (painted marks on the disc rim and frame, the hub) and where the raw
//! image records them — and the rig's [`Lens`], [`solve_pose`] finds the
//! [`Pose`] (OpenCV's `rvec`/`tvec`) in three steps:
//! 1. the pixels are undistorted to normalized coordinates
//!    ([`Lens::normalized_from_raw`]);
//! 2. linear starts: the DLT for marks spread in 3-D (at least 6), POSIT
//!    for fewer, and the homography of the marks' best-fit plane
//!    (decomposed with the known intrinsics), which is exact for coplanar
//!    marks (marks on the disc plane, the common case) — coplanarity is
//!    read from the singular values of the centred marks;
//! 3. Levenberg–Marquardt on the raw-pixel reprojection error over
//!    `(rvec, tvec)`, through the lens's distortion
//!    ([`model::camera::Distortion::distort_with_jacobian`]), from every
//!    start; the lowest cost wins.
//!
//! The result, [`PoseFit`], carries the covariance `σ² (JᵀJ)⁻¹` of
//! `(rvec, tvec)` (σ² = SSR / (2n − 6), raw pixels²), the residuals, and
//! the derived quantities users reason in ([`Derived`]: the optical axis's
//! tilt from the vertical and its components, roll, the optical centre and
//! the disc centre's pixel), each with a standard error by the delta
//! method.
//!
//! Conventions: disc frame of docs/model.md §1; `x_cam = R(rvec) X + tvec`
//! ([`model::pose::Pose`]); residuals are projected − recorded, raw pixels.

mod linear;
mod lm;
#[cfg(test)]
mod tests;

use model::camera::{Lens, Normalized, RawPixel};
use model::pose::Pose;
use nalgebra::{Matrix6, Point2, Point3, SVector, Vector3, Vector6};

use crate::error::Error;

/// The fewest marks a pose is solved from (6 unknowns; 4 points fix a
/// plane's homography, which the planar start needs).
pub const MIN_MARKS: usize = 4;
/// The most marks accepted (the normal equations are accumulated point by
/// point, but the marks themselves are held in memory).
pub const MAX_MARKS: usize = 100_000;

/// A point of the disc frame and where the raw image records it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mark {
    /// Disc-frame position, metres.
    pub disc_m: Point3<f64>,
    /// Recorded (distorted) pixel position.
    pub raw: RawPixel,
}

impl Mark {
    /// A mark at disc `(x, y, z)` metres recorded at raw pixel `(u, v)`.
    pub fn new(x_m: f64, y_m: f64, z_m: f64, u_px: f64, v_px: f64) -> Mark {
        Mark {
            disc_m: Point3::new(x_m, y_m, z_m),
            raw: RawPixel(Point2::new(u_px, v_px)),
        }
    }
}

/// A value and its standard error.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Estimate {
    pub value: f64,
    pub sd: f64,
}

/// The quantities a pose implies, in the units users reason in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derived {
    /// Angle between the optical axis and the downward vertical, degrees.
    pub tilt_deg: Estimate,
    /// Tilt about disc `x`, degrees: `atan2(−a_y, −a_z)` for the optical
    /// axis `a` in the disc frame (a scenario's `camera.tilt_x_deg` at zero roll).
    pub tilt_x_deg: Estimate,
    /// Tilt about disc `y`, degrees: `atan2(−a_x, −a_z)` (a scenario's
    /// `camera.tilt_y_deg` at zero roll).
    pub tilt_y_deg: Estimate,
    /// Roll: the polar angle of the camera's `x` axis (image `u`) projected
    /// on the disc plane, degrees, counter-clockwise seen from above (0 for
    /// the nominal camera).
    pub roll_deg: Estimate,
    /// The optical centre `C = −Rᵀ t` in the disc frame, metres; `C.z` is the
    /// height above the ejection plane.
    pub centre_m: [Estimate; 3],
    /// The raw pixel of the disc centre `(0, 0, 0)` (through the distortion);
    /// NaN when it lies behind the camera.
    pub center_px: [Estimate; 2],
}

/// Which linear start the winning solution grew from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Start {
    /// Direct linear transform of 3-D points.
    Dlt,
    /// Homography of the marks' (best-fit) plane.
    Homography,
    /// POSIT, for 4 or 5 marks off a plane.
    Posit,
    /// A camera looking down at one of eight rolls (4 or 5 marks off a plane).
    Downward,
}

/// A solved pose and its quality.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseFit {
    pub pose: Pose,
    /// Covariance of `(rvec, tvec)` (radians, metres), `σ² (JᵀJ)⁻¹`.
    pub covariance: Matrix6<f64>,
    /// `σ = √(SSR / (2n − 6))`, raw pixels (0 for exactly 3 marks' worth of
    /// equations, which [`MIN_MARKS`] rules out).
    pub sigma_px: f64,
    /// Projected − recorded position of each mark, raw pixels.
    pub residuals_px: Vec<[f64; 2]>,
    /// Root mean square of the residual lengths, raw pixels.
    pub rms_px: f64,
    /// Largest residual length, raw pixels.
    pub max_px: f64,
    /// Levenberg–Marquardt iterations of the winning start.
    pub iterations: usize,
    pub start: Start,
    pub derived: Derived,
}

impl PoseFit {
    /// Standard errors of `rvec` (radians) and `tvec` (metres).
    pub fn sd(&self) -> ([f64; 3], [f64; 3]) {
        let s = |i: usize| self.covariance[(i, i)].max(0.0).sqrt();
        ([s(0), s(1), s(2)], [s(3), s(4), s(5)])
    }
}

/// An error about the marks, in the pipeline's error type.
fn pose_error(marks: usize, message: impl Into<String>) -> Error {
    Error::Pose {
        marks,
        message: message.into(),
    }
}

/// Solves the camera pose from marks (module docs). Errors name the mark
/// or the configuration: too few marks, a non-finite value, marks on one
/// line, no start that puts the marks in front of the camera, or no
/// convergence.
pub fn solve_pose(lens: &Lens, marks: &[Mark]) -> Result<PoseFit, Error> {
    let n = marks.len();
    check_marks(lens, marks)?;
    let normalized: Vec<Normalized> = marks
        .iter()
        .map(|m| lens.normalized_from_raw(m.raw))
        .collect();
    if let Some(i) = normalized
        .iter()
        .position(|p| !(p.0.x.is_finite() && p.0.y.is_finite()))
    {
        return Err(pose_error(
            n,
            format!(
                "mark {} (raw pixel {:?}) cannot be undistorted through the rig's lens",
                i + 1,
                [marks[i].raw.0.x, marks[i].raw.0.y]
            ),
        ));
    }
    let layout = linear::Layout::of(marks).map_err(|why| pose_error(n, why))?;
    let starts = linear::starts(&layout, marks, &normalized);
    if starts.is_empty() {
        return Err(pose_error(
            n,
            "no linear start places every mark in front of the camera (are the pixels \
             paired with the right points?)",
        ));
    }
    let mut best: Option<(lm::Solution, Start)> = None;
    let mut last_failure = String::new();
    for (start_pose, kind) in starts {
        match lm::refine(lens, marks, start_pose) {
            Ok(sol) => {
                if best.as_ref().is_none_or(|(b, _)| sol.cost < b.cost) {
                    best = Some((sol, kind));
                }
            }
            Err(why) => last_failure = why,
        }
    }
    let (sol, start) = best.ok_or_else(|| pose_error(n, last_failure))?;
    Ok(fit_from_solution(lens, marks, sol, start))
}

/// Bounds and finiteness of the input, naming the mark (1-based, as the
/// rows of a points file are counted).
fn check_marks(lens: &Lens, marks: &[Mark]) -> Result<(), Error> {
    let n = marks.len();
    if n < MIN_MARKS {
        return Err(pose_error(
            n,
            format!("at least {MIN_MARKS} marks are needed (6 unknowns: rvec, tvec)"),
        ));
    }
    if n > MAX_MARKS {
        return Err(pose_error(
            n,
            format!("at most {MAX_MARKS} marks are accepted"),
        ));
    }
    let reach = 4.0 * lens.width_px.max(lens.height_px) as f64;
    for (i, m) in marks.iter().enumerate() {
        let p = m.disc_m;
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) || p.coords.amax() > 1e3 {
            return Err(pose_error(
                n,
                format!(
                    "mark {}: position {:?} m must be finite and within 1000 m",
                    i + 1,
                    [p.x, p.y, p.z]
                ),
            ));
        }
        let q = m.raw.0;
        if !(q.x.is_finite() && q.y.is_finite()) || q.x.abs() > reach || q.y.abs() > reach {
            return Err(pose_error(
                n,
                format!(
                    "mark {}: pixel {:?} must be finite and within ±{reach} px \
                     (4 × the image's larger side)",
                    i + 1,
                    [q.x, q.y]
                ),
            ));
        }
    }
    Ok(())
}

/// Residuals, σ², covariance and the derived quantities of a converged
/// solution.
fn fit_from_solution(lens: &Lens, marks: &[Mark], sol: lm::Solution, start: Start) -> PoseFit {
    let n = marks.len();
    let p = sol.params;
    let pose = lm::pose_of(&p);
    let residuals_px = lm::residuals(lens, marks, &pose);
    let lengths: Vec<f64> = residuals_px
        .iter()
        .map(|r| (r[0] * r[0] + r[1] * r[1]).sqrt())
        .collect();
    let ssr: f64 = lengths.iter().map(|l| l * l).sum();
    let dof = (2 * n - 6) as f64;
    let sigma2 = ssr / dof;
    let jtj = lm::normal_matrix(lens, marks, &p);
    let covariance = jtj
        .try_inverse()
        .map(|inv| inv * sigma2)
        .unwrap_or_else(|| Matrix6::from_element(f64::NAN));
    let derived = derived_with_sd(lens, &p, &covariance);
    PoseFit {
        pose,
        covariance,
        sigma_px: sigma2.sqrt(),
        rms_px: (ssr / n as f64).sqrt(),
        max_px: lengths.iter().copied().fold(0.0, f64::max),
        residuals_px,
        iterations: sol.iterations,
        start,
        derived,
    }
}

/// The raw pixel of the disc centre (the axle in the ejection plane,
/// `(0, 0, 0)`) through a camera with this lens in this pose (with its
/// distortion), or `None` when it lies behind the camera: what a rig's
/// `disc.center_px` is for a camera in that pose. (Its
/// `camera.height_above_ejection_plane_m` is [`Pose::centre_disc`]`.z`.)
pub fn disc_centre_px(lens: &Lens, pose: &Pose) -> Option<[f64; 2]> {
    pose.disc_centre_raw(lens).map(|q| [q.0.x, q.0.y])
}

/// Number of derived quantities (tilt, tilt x, tilt y, roll, C, centre pixel).
const N_DERIVED: usize = 9;

/// The derived quantities of a parameter vector `(rvec, tvec)`, in the
/// order of [`N_DERIVED`].
fn derived_values(lens: &Lens, p: &Vector6<f64>) -> SVector<f64, N_DERIVED> {
    let pose = lm::pose_of(p);
    let r = pose.rotation();
    let a = pose.optical_axis_disc();
    let x_axis = r.transpose() * Vector3::x();
    let c = pose.centre_disc();
    let centre = disc_centre_px(lens, &pose).unwrap_or([f64::NAN; 2]);
    SVector::<f64, N_DERIVED>::from_column_slice(&[
        (a.x.hypot(a.y)).atan2(-a.z).to_degrees(),
        (-a.y).atan2(-a.z).to_degrees(),
        (-a.x).atan2(-a.z).to_degrees(),
        x_axis.y.atan2(x_axis.x).to_degrees(),
        c.x,
        c.y,
        c.z,
        centre[0],
        centre[1],
    ])
}

/// The derived quantities and their standard errors by the delta method
/// (`G Σ Gᵀ`, with `G` by central differences: the quantities are smooth
/// compositions of model's functions, and the step's error, O(h²), is far
/// below any standard error). Near zero tilt the tilt's own error is not
/// Gaussian (it is a length); its sd is then only indicative.
fn derived_with_sd(lens: &Lens, p: &Vector6<f64>, cov: &Matrix6<f64>) -> Derived {
    let value = derived_values(lens, p);
    let mut g = nalgebra::SMatrix::<f64, N_DERIVED, 6>::zeros();
    for k in 0..6 {
        let h = 1e-6;
        let (mut hi, mut lo) = (*p, *p);
        hi[k] += h;
        lo[k] -= h;
        let d = (derived_values(lens, &hi) - derived_values(lens, &lo)) / (2.0 * h);
        g.set_column(k, &d);
    }
    let var = g * cov * g.transpose();
    let e = |i: usize| Estimate {
        value: value[i],
        sd: var[(i, i)].max(0.0).sqrt(),
    };
    Derived {
        tilt_deg: e(0),
        tilt_x_deg: e(1),
        tilt_y_deg: e(2),
        roll_deg: wrap_roll(e(3)),
        centre_m: [e(4), e(5), e(6)],
        center_px: [e(7), e(8)],
    }
}

/// Roll in (−180°, 180°].
fn wrap_roll(mut e: Estimate) -> Estimate {
    if e.value <= -180.0 {
        e.value += 360.0;
    }
    e
}
