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
//!
//! # Conventions
//! - World: origin at the axle in the ejection plane Π, z up. Disc rotation
//!   counter-clockwise seen from above is positive; clockwise is mirrored.
//! - Camera frame x right, y down, z along the optical axis; nominal camera
//!   looks straight down with image u along world +x, image v along world −y.
//! - Pixels: OpenCV conventions, u right, v down, pixel centres at integers.
//!   "Raw" pixels are as recorded (distorted), "ideal" pixels are after
//!   distortion correction.
//! - Angles in radians inside the code, degrees only in files (`_deg`).

pub mod camera;
pub mod error;
pub mod extract;
pub mod gray;
pub mod hough;
pub mod kinematics;
pub mod lines;
pub mod measure;
pub mod report;
pub mod rig;
pub mod synth;
pub mod undistort;
pub mod ziou;

pub use error::Error;
pub use gray::{BinaryImage, GrayImage, encode_png16, load_image};
pub use measure::{MeasureOptions, Measurement, StageTimings, Summary, Trajectory, measure};
