//! The pipeline's one error type. Failed detections are not errors: an
//! image with no trajectory yields an empty result with diagnostics.

use thiserror::Error;

/// Everything that can stop a measurement before it starts.
#[derive(Debug, Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    /// A rig, a shared range check or a file write failed (the model
    /// crate's error, passed on unchanged).
    #[error(transparent)]
    Model(#[from] model::Error),
    /// The image could not be decoded.
    #[error("image {path}: {message}")]
    ImageDecode { path: String, message: String },
    /// An image file's header declares a size it may not have (another
    /// than the rig's, or beyond the absolute limits): refused before any
    /// pixel is decoded.
    #[error(
        "image {path} declares {width} × {height} px; allowed: {allowed} (refused before decoding)"
    )]
    DeclaredSize {
        path: String,
        width: u32,
        height: u32,
        allowed: String,
    },
    /// Pixels that are NaN or ±inf: no filter response near them means
    /// anything, so the measurement refuses the image instead of finding
    /// nothing.
    #[error(
        "the image has {count} non-finite pixel(s) (NaN or ±inf), first at (u, v) = {first}: \
         the measurement needs finite values"
    )]
    NonFinitePixels { count: usize, first: String },
    /// A pixel beyond the magnitude the filter's single-precision sums and
    /// squares can hold.
    #[error("pixel (u, v) = ({u}, {v}) is {value:e}: allowed |value| ≤ {limit:e}")]
    PixelOutOfRange {
        u: u32,
        v: u32,
        value: f32,
        limit: f32,
    },
    /// The line pixels found would cast more Hough votes than the vote
    /// lists may hold (found while they are built, before they pass it).
    #[error(
        "the Hough transform of {points} line pixels would hold more than {limit} votes \
         (theta_cell_deg = {theta_cell_deg}, orientation_tol_deg = {orientation_tol_deg:?}): \
         coarser θ cells or an orientation tolerance (or a smaller one) cast fewer"
    )]
    TooManyVotes {
        points: usize,
        limit: usize,
        theta_cell_deg: f64,
        orientation_tol_deg: Option<f64>,
    },
    /// The image does not match the rig it is measured with.
    #[error("image is {got_w} × {got_h} px but the rig's [image] says {want_w} × {want_h} px")]
    ImageSizeMismatch {
        got_w: u32,
        got_h: u32,
        want_w: u32,
        want_h: u32,
    },
    /// The examined ring does not overlap the image.
    #[error(
        "the ring about the disc centre ({inner_px:.1}–{outer_px:.1} px about {center}) does not overlap the image: {why}"
    )]
    RingOutsideImage {
        inner_px: f64,
        outer_px: f64,
        center: String,
        why: String,
    },
    /// Options that cannot work together.
    #[error("invalid option {field} = {value}: allowed {allowed}")]
    InvalidOption {
        field: String,
        value: String,
        allowed: String,
    },
    /// A camera pose cannot be solved from the marks given
    /// ([`crate::pose::solve_pose`]).
    #[error("camera pose from {marks} mark(s): {message}")]
    Pose { marks: usize, message: String },
}
