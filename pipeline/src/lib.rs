//! # pipeline: measuring outlet velocities from one motion-blurred image
//!
//! The measurement of the paper's §3.3 (docs/model.md §8–§11), from an
//! image file and a [`model::rig::Rig`] (calibration) file only: it never
//! sees the simulator or any ground truth, so it runs unchanged on a real
//! camera image. The camera model, the frames and the kinematics are the
//! `model` crate's.
//!
//! Main types and how they relate:
//! - [`GrayImage`] / [`load_image_for`] / [`load_image`]: the input image,
//!   its declared size checked from the file's header (against the rig's,
//!   or against [`MAX_IMAGE_SIDE_PX`] and [`MAX_IMAGE_PIXELS`]) before it
//!   is decoded, within a decoder memory limit.
//! - [`MeasureOptions`]: every tunable, the paper's values by default.
//! - [`measure()`] → [`Measurement`]: the whole measurement, with fresh
//!   buffers; [`measure_with`] reuses a caller's [`Scratch`] (no page
//!   faults from one image to the next).
//! - [`Measurement`]: the [`Trajectory`] rows (each with its θ_out sd,
//!   overlap and [`Quality`]), a [`Summary`] ([`Stats`],
//!   [`ProfileBin`]s, [`Detection`]), [`StageTimings`], diagnostics and the
//!   binary line image ([`BinaryImage`]).
//! - [`report`]: the output files (CSV, JSON, overlay and binary PNGs,
//!   velocity SVG) as bytes, or written into a directory.
//! - [`pose`]: the camera's pose from marks of known position (PnP:
//!   [`pose::solve_pose`] → [`pose::PoseFit`], with standard errors).
//! - [`synth`]: analytic test images (lines with a Gaussian profile, noise,
//!   clutter, spreader-like exposures) for tests and benchmarks.
//!
//! Layout: `measure.rs` is the orchestrator, calling the stages of
//! `stages/` in order — `ring` (examined ring, window, hole), `filter`
//! (Ziou's recursive filter: `kernel`, `rows`, `columns`), `ridges`
//! (strength, non-maximum suppression, hysteresis, sub-pixel ridges),
//! `undistort` (line pixels → points of the frame), `hough` and `extract`
//! (polar Hough transform, peak extraction, refinement), `profile` and
//! `ballistic` (the sub-pixel profile fit, gravity's bend), `geometry`
//! (eq. 10, 11, 18 and the kinematics), `uncertainty` (each line's θ_out
//! sd, overlap and [`Quality`]); `options.rs`, `output.rs` and
//! `scratch.rs` hold what goes in, what comes out and the reused buffers.
//! The stages are internal; the `bench` feature exposes them to the
//! benchmark ([`bench`]).
//!
//! # Conventions
//! - World: origin at the axle in the ejection plane Π, z up. Disc rotation
//!   counter-clockwise seen from above is positive; clockwise is mirrored
//!   ([`model::frame::Sense`]).
//! - Pixels: OpenCV conventions, u right, v down, pixel centres at integers.
//!   [`model::camera::RawPixel`]s are as recorded (distorted),
//!   [`model::camera::IdealPixel`]s are after distortion correction. The
//!   filter and the ridges work in raw pixels; from the undistortion on,
//!   everything is in ideal pixels — of the virtual straight-down camera
//!   when the rig gives the camera's pose (docs/model.md §15,
//!   `stages/rectify.rs`), while reported positions (`segment_*_px`,
//!   `ejection_point_ideal_px`) stay the real camera's.
//! - Measurement frame "seen from above" ([`model::frame::DiscFrame`],
//!   docs/model.md §1): origin at A_i (the ideal image of the disc centre),
//!   `x = u − A_i.u`, `y = −s (v − A_i.v)` with `s = +1` for a ccw disc and
//!   `−1` for a cw disc (its mirror image), so one ccw computation serves
//!   both. A trajectory line ([`model::frame::Line`], with its angle θ_T
//!   kept beside it) has normal `n = (cos θ_T, sin θ_T)` and distance ρ:
//!   points `ρ n + λ d`, `d = (−sin θ_T, cos θ_T)`, granules moving along
//!   `+d`.
//! - Reported vane angles θ_vane are world polar angles of the ejection
//!   point, degrees in [0, 360); `theta_t_deg` is in the (mirrored) frame.
//! - Angles in radians inside the code, degrees only in files (`_deg`);
//!   velocities in m/s. Hot loops keep plain `f32`/`f64` tables inside a
//!   stage; the types above are used at the stages' boundaries.
//! - Determinism: every stage gives the same result whatever rayon's thread
//!   count (per-strip and per-row work, integer vote sums, fixed orders),
//!   and whatever a reused [`Scratch`] held.
//! - `unsafe` is denied in the crate and allowed on one module only: the
//!   SSE2 block of the Hough vote, beside its scalar twin and a proptest
//!   holding them equal.

#![deny(unsafe_code)]

mod error;
pub mod flow;
mod gray;
mod load;
mod measure;
mod options;
mod output;
pub mod pose;
pub mod report;
mod scratch;
mod stages;
pub mod synth;

pub use error::Error;
pub use gray::{BinaryImage, GrayImage, encode_png16};
pub use load::{
    MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE_PX, decode_limit_bytes, load_image, load_image_for,
};
pub use measure::MAX_PIXEL_ABS;
pub use measure::{measure, measure_with};
pub use options::{
    MAX_HOUGH_CELLS, MAX_HOUGH_VOTES, MAX_MIN_SEGMENT_PX, MAX_TRAJECTORIES, MeasureOptions,
};
pub use output::{
    Detection, Measurement, ProfileBin, Quality, StageTimings, Stats, Summary, Trajectory,
};
pub use scratch::Scratch;

/// The stages, for the benchmark only (`--features bench`): not a stable
/// interface.
#[cfg(feature = "bench")]
pub mod bench {
    pub use crate::stages::FramePoint;
    pub use crate::stages::extract::{ExtractOptions, ExtractScratch, extract};
    pub use crate::stages::filter::{FilterScratch, Hole, ZiouFilter};
    pub use crate::stages::ridges::{LineOptions, LinePixel, detect_lines, strength};
    pub use crate::stages::undistort::UndistortMap;
}
