//! The strip around a bundle: the cross-profile windows of [`super::fit`]
//! cut from the raw image along the bundle's seed lines, and the way back
//! from a window's fitted centre to a point of the frame.
//!
//! All the bundle's slices run along one raw axis (columns for a bundle
//! flatter than 45° in the image, rows otherwise), so the ridges' centres
//! share one sample axis. In each slice the active ridges (those whose
//! seed range covers it) are sorted by their seed's crossing and cut into
//! clusters wherever two are more than a window apart; each cluster is
//! one window of `2 HALF_WIDTH_PX + 1` pixels beyond its outer seeds.

use nalgebra::Point2;

use model::camera::{IdealPixel, RawPixel};
use model::frame::{DiscFrame, DiscPoint};

use super::super::PolarLine;
use super::super::crowding::Neighbours;
use super::super::profile::{HALF_WIDTH_PX, PlanePixels, pixel};
use super::fit::{Active, Window};
use crate::gray::GrayImage;

/// A ridge's seed: a line of the frame and the λ range it is fitted over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seed {
    pub line: PolarLine,
    pub lam: (f64, f64),
}

/// Where the strip is cut: the image, its mapping to the frame, the
/// slicing axis, and the lines outside the bundle whose slices are left
/// out (their ridge is not in the model).
pub struct Cut<'a> {
    pub image: &'a GrayImage,
    pub px: &'a PlanePixels,
    pub frame: &'a DiscFrame,
    pub by_column: bool,
    pub outside: &'a Neighbours,
}

/// A ridge's seed track: `(slice index, centre across)` for every slice
/// its λ range crosses, in slice order.
pub type Track = Vec<(i64, f64)>;

impl Cut<'_> {
    /// The raw pixel of a frame point.
    fn raw(&self, p: DiscPoint) -> Point2<f64> {
        self.px.raw(self.frame.to_ideal(p)).0
    }

    /// (along, across) of a raw point on this cut's axes.
    fn axes(&self, r: Point2<f64>) -> (f64, f64) {
        if self.by_column {
            (r.x, r.y)
        } else {
            (r.y, r.x)
        }
    }

    /// The frame point at slice `k`, offset `c` across.
    pub fn frame_point(&self, k: i64, c: f64) -> DiscPoint {
        let r = if self.by_column {
            Point2::new(k as f64, c)
        } else {
            Point2::new(c, k as f64)
        };
        self.frame
            .from_ideal(IdealPixel(self.px.plane(RawPixel(r)).0))
    }

    /// The seed's track: the raw image of the line sampled every pixel of
    /// λ, interpolated at each integer slice (the image of a line is
    /// monotone along the slicing axis for a bundle flatter than its
    /// slices' normal).
    pub fn track(&self, s: &Seed) -> Track {
        let n = ((s.lam.1 - s.lam.0).ceil() as usize).max(1);
        let poly: Vec<(f64, f64)> = (0..=n)
            .map(|k| {
                let l = s.lam.0 + (s.lam.1 - s.lam.0) * k as f64 / n as f64;
                self.axes(self.raw(s.line.line.point_at(l)))
            })
            .collect();
        let mut poly = poly;
        if poly[n].0 < poly[0].0 {
            poly.reverse();
        }
        let (lo, hi) = (poly[0].0.ceil() as i64, poly[n].0.floor() as i64);
        let mut out = Vec::new();
        let mut seg = 0;
        for k in lo..=hi {
            let kf = k as f64;
            while seg + 1 < n && poly[seg + 1].0 < kf {
                seg += 1;
            }
            let (p, q) = (poly[seg], poly[seg + 1]);
            let span = q.0 - p.0;
            if span <= 0.0 {
                continue;
            }
            let t = ((kf - p.0) / span).clamp(0.0, 1.0);
            out.push((k, p.1 + t * (q.1 - p.1)));
        }
        out
    }

    /// The windows of the ridges with these tracks, and for each window its
    /// slice index.
    pub fn windows(&self, tracks: &[Track]) -> (Vec<Window>, Vec<i64>) {
        let (mut windows, mut at) = (Vec::new(), Vec::new());
        let Some(lo) = tracks.iter().filter_map(|t| t.first()).map(|p| p.0).min() else {
            return (windows, at);
        };
        let hi = tracks
            .iter()
            .filter_map(|t| t.last())
            .map(|p| p.0)
            .max()
            .unwrap_or(lo);
        let span = |t: &Track| {
            let (a, b) = (t[0].0 as f64, t[t.len() - 1].0 as f64);
            (0.5 * (a + b), (0.5 * (b - a)).max(1.0))
        };
        let spans: Vec<(f64, f64)> = tracks
            .iter()
            .map(|t| if t.is_empty() { (0.0, 1.0) } else { span(t) })
            .collect();
        let hw = HALF_WIDTH_PX as f64;
        for k in lo..=hi {
            let mut act: Vec<Active> = tracks
                .iter()
                .enumerate()
                .filter_map(|(j, t)| {
                    let i = t.binary_search_by_key(&k, |p| p.0).ok()?;
                    let c = t[i].1;
                    Some(Active {
                        ridge: j,
                        seed: c,
                        t: (k as f64 - spans[j].0) / spans[j].1,
                    })
                })
                .collect();
            if act.is_empty() {
                continue;
            }
            if !self.outside.segments.is_empty()
                && act.iter().any(|a| {
                    let p = self.frame_point(k, a.seed).0;
                    !self.outside.clear([p.x, p.y])
                })
            {
                continue;
            }
            act.sort_by(|a, b| a.seed.total_cmp(&b.seed));
            let mut start = 0;
            for i in 1..=act.len() {
                if i == act.len() || act[i].seed - act[i - 1].seed > 2.0 * hw {
                    if let Some(w) = self.window(k, act[start..i].to_vec()) {
                        windows.push(w);
                        at.push(k);
                    }
                    start = i;
                }
            }
        }
        (windows, at)
    }

    /// One window at slice `k` about the sorted `active` ridges; `None`
    /// where it leaves the image.
    fn window(&self, k: i64, active: Vec<Active>) -> Option<Window> {
        let a = active.first()?.seed.round() as i64 - HALF_WIDTH_PX;
        let b = active.last()?.seed.round() as i64 + HALF_WIDTH_PX;
        let y = (a..=b)
            .map(|o| {
                if self.by_column {
                    pixel(self.image, k, o)
                } else {
                    pixel(self.image, o, k)
                }
            })
            .collect::<Option<Vec<f64>>>()?;
        Some(Window {
            x0: a as f64,
            y,
            active,
        })
    }
}

/// The fixed data `windows` (cut at slice indices `at`) with the ridges of
/// `tracks` active instead: a ridge is active in a window when its track
/// crosses the window's slice within the window's samples. Every candidate
/// ridge set of a bundle is fitted on the same samples, so their residuals
/// (and BICs) compare.
pub fn assign(windows: &[Window], at: &[i64], tracks: &[Track]) -> Vec<Window> {
    let spans: Vec<(f64, f64)> = tracks
        .iter()
        .map(|t| match (t.first(), t.last()) {
            (Some(a), Some(b)) => {
                let (a, b) = (a.0 as f64, b.0 as f64);
                (0.5 * (a + b), (0.5 * (b - a)).max(1.0))
            }
            _ => (0.0, 1.0),
        })
        .collect();
    windows
        .iter()
        .zip(at)
        .map(|(w, &k)| {
            let hi = w.x0 + (w.y.len() - 1) as f64;
            let mut active: Vec<Active> = tracks
                .iter()
                .enumerate()
                .filter_map(|(j, t)| {
                    let i = t.binary_search_by_key(&k, |p| p.0).ok()?;
                    let c = t[i].1;
                    (c >= w.x0 && c <= hi).then_some(Active {
                        ridge: j,
                        seed: c,
                        t: (k as f64 - spans[j].0) / spans[j].1,
                    })
                })
                .collect();
            active.sort_by(|a, b| a.seed.total_cmp(&b.seed));
            Window {
                x0: w.x0,
                y: w.y.clone(),
                active,
            }
        })
        .collect()
}
