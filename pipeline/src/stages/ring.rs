//! The examined region of the image (docs/model.md §8): a coarse mask of
//! the ring about A_i, the window the filter runs on (the bounding box of
//! ring ∩ image plus the filter's margin) and the hole inside the ring's
//! inner circle that need not be filtered.
//!
//! The mask is made of 4 × 4 px blocks whose centres (mapped through the
//! lens) lie within the ring widened by a block's half-diagonal: cheap
//! membership tests for the strength statistics and the candidates. The
//! exact test is made on the line pixels' ideal positions later
//! ([`super::undistort::frame_points`]).

use nalgebra::Point2;

use model::camera::{IdealPixel, Lens, RawPixel};

use super::filter::Hole;
use super::rectify::Plane;
use super::undistort::UndistortMap;
use crate::error::Error;

/// Side of the mask's blocks, pixels.
const BLOCK: usize = 4;

/// Slack added to the ring on both sides for the blocks' extent, pixels.
const SLACK: f64 = 3.0;

/// Margin about the ring's bounding box: the filter's transient from the
/// window's replicated border has decayed by e^{−α·margin} there.
const MARGIN: usize = 24;

/// Pixels within this distance of the image border are not examined: the
/// replicated border makes a ridge of any intensity step there.
const BORDER: usize = 3;

/// The examined region of one measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct Ring {
    /// Image size, pixels.
    w: usize,
    h: usize,
    /// The block mask, `mw` blocks wide.
    mask: Vec<bool>,
    mw: usize,
    /// The filtered window (raw pixels): `[u0, v0, width, height]`.
    pub window: [usize; 4],
    /// The disc inside the ring, less the margin, in window pixels.
    pub hole: Option<Hole>,
}

impl Ring {
    /// The region of the ring `[inner, outer]` (pixels of the measurement
    /// `plane` about `a`, the disc centre there, whose recorded image is
    /// `c_raw`) in a `w × h` image. Errors when no pixel of the image lies
    /// in the ring. Through a rectifying plane the ring's raw image is
    /// whatever curve the camera's pose makes of it (an ellipse for a
    /// tilted pinhole), and each block is tested where it lands.
    pub fn new(
        lens: &Lens,
        map: &UndistortMap,
        plane: &Plane,
        (a, c_raw): (IdealPixel, RawPixel),
        (inner, outer): (f64, f64),
        (w, h): (usize, usize),
    ) -> Result<Ring, Error> {
        let a = a.0;
        let (mw, mh) = (w.div_ceil(BLOCK), h.div_ceil(BLOCK));
        let mut mask = vec![false; mw * mh];
        let (mut bx0, mut by0, mut bx1, mut by1) = (usize::MAX, usize::MAX, 0usize, 0usize);
        let mut hits = 0usize;
        // A rectifying plane magnifies blocks by the homography's scale,
        // within a few tens of per cent for a camera within 45° of straight
        // down, so its blocks get twice the slack.
        let slack = if plane.is_rectified() {
            2.0 * SLACK
        } else {
            SLACK
        };
        let (lo2, hi2) = ((inner - slack).max(0.0).powi(2), (outer + slack).powi(2));
        let mut centres = vec![[0.0; 2]; mw];
        for bj in 0..mh {
            let v = (bj * BLOCK) as f64 + 1.5;
            map.approx_row(v, 1.5, BLOCK as f64, &mut centres);
            for (bi, q) in centres.iter().enumerate() {
                let q = plane.plane_point(IdealPixel(Point2::new(q[0], q[1]))).0;
                let r2 = (q.x - a.x).powi(2) + (q.y - a.y).powi(2);
                if r2 >= lo2 && r2 <= hi2 {
                    mask[bj * mw + bi] = true;
                    hits += 1;
                    bx0 = bx0.min(bi * BLOCK);
                    by0 = by0.min(bj * BLOCK);
                    bx1 = bx1.max(bi * BLOCK + BLOCK - 1);
                    by1 = by1.max(bj * BLOCK + BLOCK - 1);
                }
            }
        }
        if hits == 0 {
            return Err(Error::RingOutsideImage {
                inner_px: inner,
                outer_px: outer,
                center: format!("A_i = ({:.1}, {:.1}) ideal px", a.x, a.y),
                why: format!(
                    "no pixel of the {w} × {h} image lies at that distance from the disc centre"
                ),
            });
        }
        let (x0, y0) = (bx0.saturating_sub(MARGIN), by0.saturating_sub(MARGIN));
        let (x1, y1) = ((bx1 + MARGIN).min(w - 1), (by1 + MARGIN).min(h - 1));
        let (ww, wh) = (x1 - x0 + 1, y1 - y0 + 1);
        Ok(Ring {
            w,
            h,
            mask,
            mw,
            window: [x0, y0, ww, wh],
            hole: hole(lens, plane, a, c_raw, inner, (x0, y0)),
        })
    }

    /// The window's pixels of `image` (`w` wide): the image itself when the
    /// window is the whole image, otherwise copied into `buf`.
    pub fn window_pixels<'a>(&self, image: &'a [f32], buf: &'a mut Vec<f32>) -> &'a [f32] {
        let [x0, y0, ww, wh] = self.window;
        if (x0, y0, ww, wh) == (0, 0, self.w, self.h) {
            return image;
        }
        buf.clear();
        buf.reserve(ww * wh);
        for row in y0..y0 + wh {
            buf.extend_from_slice(&image[row * self.w + x0..row * self.w + x0 + ww]);
        }
        buf
    }

    /// True when the window pixel `(x, y)` is examined: away from the image
    /// border and in a block of the mask.
    #[inline]
    pub fn examined(&self, x: usize, y: usize) -> bool {
        let (u, v) = (x + self.window[0], y + self.window[1]);
        u >= BORDER
            && v >= BORDER
            && u + BORDER < self.w
            && v + BORDER < self.h
            && self.mask[(v / BLOCK) * self.mw + u / BLOCK]
    }
}

/// The largest raw-pixel disc about the recorded centre inside the ring's
/// inner circle (mapped from the plane through the lens), less the margin,
/// in the coordinates of the window at `origin`; `None` when nothing is
/// left.
fn hole(
    lens: &Lens,
    plane: &Plane,
    a: Point2<f64>,
    c_raw: RawPixel,
    inner: f64,
    (x0, y0): (usize, usize),
) -> Option<Hole> {
    let c_raw = c_raw.0;
    let hole_r = (0..360)
        .map(|k| {
            let t = (k as f64).to_radians();
            let q = IdealPixel(Point2::new(a.x + inner * t.cos(), a.y + inner * t.sin()));
            let r = lens.raw_from_ideal(plane.ideal_point(q)).0;
            (r.x - c_raw.x).hypot(r.y - c_raw.y)
        })
        // (A point behind the camera, NaN, leaves no hole.)
        .fold(f64::INFINITY, |m, d| {
            if d.is_nan() {
                f64::NEG_INFINITY
            } else {
                m.min(d)
            }
        })
        - MARGIN as f64;
    (hole_r > 0.0).then(|| Hole {
        cx: c_raw.x - x0 as f64,
        cy: c_raw.y - y0 as f64,
        radius: hole_r,
    })
}
