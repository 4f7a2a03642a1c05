//! # pipeline: measuring outlet velocities from one motion-blurred image
//!
//! The measurement of the paper's §3.3 (MODEL.md §8), from an image file and
//! a [`rig::Rig`] (calibration) file only: it never sees the simulator or
//! any ground truth, so it runs unchanged on a real camera image.
//!
//! Main types and how they relate:
//! - [`rig::Rig`]: the calibration file (camera in OpenCV form, disc geometry).
//! - [`camera`]: the workspace's one camera model ([`camera::Lens`],
//!   [`camera::Camera`]); the simulator renders through it too.
//! - [`kinematics`]: the workspace's one set of outlet kinematics (MODEL.md §4).
//! - [`GrayImage`] / [`load_image`]: the input image ([`gray`]).
//! - [`measure()`] with [`MeasureOptions`] → [`Measurement`]: the whole
//!   measurement ([`measure`] module), made of the stages
//!   [`ziou`] (Ziou's recursive line filter), [`lines`] (strength,
//!   non-maximum suppression, hysteresis, sub-pixel ridge positions),
//!   [`undistort`] (distortion correction of those positions),
//!   [`hough`] (the polar Hough transform about the disc centre) and
//!   [`extract`] (iterative peak extraction and inertia-axis refinement),
//!   then eq. 10, 11, 18 and the kinematics.
//! - [`report`]: the output files (CSV, JSON, overlay and binary PNGs,
//!   velocity SVG) as bytes, or written into a directory.
//! - [`pool`]: large buffers reused from one measurement to the next.
//! - [`synth`]: analytic test images (lines with a Gaussian profile, noise,
//!   clutter, spreader-like exposures) for tests and benchmarks.
//!
//! # Conventions
//! - World: origin at the axle in the ejection plane Π, z up. Disc rotation
//!   counter-clockwise seen from above is positive; clockwise is mirrored.
//! - Camera frame x right, y down, z along the optical axis; nominal camera
//!   looks straight down with image u along world +x, image v along world −y.
//! - Pixels: OpenCV conventions, u right, v down, pixel centres at integers.
//!   "Raw" pixels are as recorded (distorted), "ideal" pixels are after
//!   distortion correction. The measurement's geometry is done in ideal
//!   pixels.
//! - Measurement frame "seen from above": origin at A_i (the ideal image of
//!   the disc centre), `x = u − A_i.u`, `y = −(v − A_i.v)` for a ccw disc and
//!   `y = +(v − A_i.v)` for a cw disc (its mirror image), so one ccw
//!   computation serves both. A trajectory line has normal angle θ_T and
//!   distance ρ: points `ρ n + λ d`, `n = (cos θ_T, sin θ_T)`,
//!   `d = (−sin θ_T, cos θ_T)`, granules moving along `+d`.
//! - Reported vane angles θ_vane are world polar angles of the ejection
//!   point, degrees in [0, 360); `theta_t_deg` is in the (mirrored) frame.
//! - Angles in radians inside the code, degrees only in files (`_deg`);
//!   velocities in m/s.
//! - Determinism: every stage gives the same result whatever rayon's thread
//!   count (per-strip and per-row work, integer vote sums, fixed orders).

pub mod error;
pub mod extract;
pub mod gray;
pub mod hough;
pub mod lines;
pub mod measure;
pub mod pool;
pub mod report;
pub mod synth;
pub mod undistort;
pub mod ziou;

pub use error::Error;
pub use gray::{BinaryImage, GrayImage, encode_png16, load_image};
pub use measure::{MeasureOptions, Measurement, StageTimings, Summary, Trajectory, measure};
