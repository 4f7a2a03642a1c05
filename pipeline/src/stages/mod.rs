//! The measurement's stages, in the order [`crate::measure`] calls them,
//! and the two types that cross their boundaries:
//!
//! 1. [`ring`]: the examined ring about A_i (a coarse mask), the filtered
//!    window and the hole inside the ring that need not be filtered;
//! 2. [`filter`]: Ziou's recursive line filter on that window;
//! 3. [`ridges`]: line strength, non-maximum suppression, hysteresis and
//!    sub-pixel ridge positions ([`ridges::LinePixel`], raw pixels);
//! 4. [`undistort`]: distortion correction of the ridge positions (and, for
//!    a rig with a pose, the [`rectify`] homography to a straight-down
//!    virtual camera) and the exact ring test, giving [`FramePoint`]s in the
//!    frame seen from above;
//! 5. [`hough`] and [`extract`]: the polar Hough transform about A_i,
//!    iterative peak extraction and the inertia-axis refinement, giving
//!    [`extract::FittedLine`]s on a [`PolarLine`];
//! 6. [`geometry`]: eq. 10, 11 and 18 and the outlet kinematics of each
//!    line, giving the [`crate::Trajectory`] rows.

pub mod ballistic;
pub mod crowding;
pub mod extract;
pub mod filter;
pub mod geometry;
pub mod hough;
pub mod joint;
pub mod profile;
pub mod rectify;
pub mod ridges;
pub mod ring;
pub mod split;
pub mod twin;
pub mod uncertainty;
pub mod undistort;

use model::frame::{DiscPoint, Line};
use nalgebra::UnitVector2;

/// A line pixel in the ccw frame seen from above, in ideal pixels: what
/// [`undistort`] gives the Hough transform and the refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePoint {
    pub pos: DiscPoint,
    /// Line strength: the weight of the pixel in the refinement.
    pub w: f64,
    /// Local line normal in the frame (up to sign), if known.
    pub normal: Option<UnitVector2<f64>>,
}

/// A trajectory line of the frame with its normal angle: the [`Line`]
/// (unit normal `(cos θ_T, sin θ_T)` and ρ) and θ_T itself, kept because
/// the reported angles are θ_T's own value, which `atan2` of the normal
/// would only approximate to the last bit. (The model's `Line` holds no
/// angle; this pairing is the pipeline's.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolarLine {
    /// θ_T, radians.
    pub theta_t: f64,
    pub line: Line,
}

impl PolarLine {
    /// The line of normal angle `theta_t` at distance `rho`.
    pub fn new(theta_t: f64, rho: f64) -> Self {
        PolarLine {
            theta_t,
            line: Line::from_polar(theta_t, rho),
        }
    }

    /// ρ, pixels.
    pub fn rho(&self) -> f64 {
        self.line.rho
    }
}
