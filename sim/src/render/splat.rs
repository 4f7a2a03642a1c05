//! The streak-splatting engine: time integration of moving point sources
//! into a floating-point exposure.
//!
//! A granule's contribution to a pixel is its flux (electrons per second
//! over its whole image) times the time its image covers the pixel. The
//! engine samples a path `t ↦ X(t)` at sub-interval midpoints spaced at most
//! [`MAX_STEP_PX`] apart in the raw image (every sample goes through
//! `Camera::project`, so through the distortion, with no interpolation in
//! the image), and the caller deposits `flux · dt` at each into the
//! [`Accumulator`] (see `accumulate` for the footprint's two stages).

use model::camera::Camera;
use nalgebra::{Point2, Point3};

/// Re-exported: the accumulator keeps its `splat::` paths.
pub use crate::render::accumulate::{
    Accumulator, Footprint, LAYER_VARIANCE_STEP, Layer, MIN_DEPOSIT_VARIANCE,
};

/// Largest image displacement between two consecutive samples of a path.
pub const MAX_STEP_PX: f64 = 0.25;
/// Target chord of a coarse step of the path sampler, pixels.
pub const COARSE_CHORD_PX: f64 = 6.0;

/// One sample of a path: the midpoint of a sub-interval of length `dt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    pub t: f64,
    pub dt: f64,
    /// Its raw image position.
    pub raw: Point2<f64>,
    /// The world points at the start, middle and end of its coarse step,
    /// and its fraction `s` of that step: the world position is computed
    /// only when asked for ([`PathSample::world`]), as most callers need it
    /// for a few samples only.
    coarse: [Point3<f64>; 3],
    s: f64,
}

impl PathSample {
    /// The world position of the sample (on the coarse step's quadratic).
    pub fn world(&self) -> Point3<f64> {
        let s = self.s;
        let l0 = 2.0 * (s - 0.5) * (s - 1.0);
        let l1 = -4.0 * s * (s - 1.0);
        let l2 = 2.0 * s * (s - 0.5);
        let [a, m, b] = &self.coarse;
        Point3::from(a.coords * l0 + m.coords * l1 + b.coords * l2)
    }
}

/// Largest error (pixels) accepted at the check points of a coarse step's
/// quadratic interpolant (see [`sample_path`]).
pub const INTERPOLATION_TOLERANCE_PX: f64 = 0.004;

/// Samples `path` over `[ta, tb]` at sub-interval midpoints whose images are
/// at most [`MAX_STEP_PX`] apart, calling `emit` for each sample whose image
/// lies within `margin_px` of the frame. Times where the path is undefined
/// or behind the camera are skipped.
///
/// The interval is cut into coarse steps whose image arc is about
/// [`COARSE_CHORD_PX`]. Each coarse step is projected exactly (through
/// `Camera::project`) at its ends and middle; the sub-samples, at
/// `n = ⌈arc / (0.95 · MAX_STEP_PX)⌉` equal time intervals, are placed on
/// the quadratic through those three image points (and the world position
/// on the quadratic through the three world points). Why that is within
/// 0.01 px of the exact projection: the interpolant is also checked
/// against exact projections at ¼ and ¾ of the step, and the step is
/// halved until both errors are below [`INTERPOLATION_TOLERANCE_PX`]. For a
/// path whose third derivative is nearly constant over a step (any smooth
/// path over 6 px) the error is `c · s (s − ½)(s − 1)`, whose largest
/// magnitude (0.048 c) exceeds its value at the check points (0.0469 c) by
/// 3 %: the error anywhere is below 1.03 × 0.004 < 0.005 px. Paths with a
/// kink (the outlet, where the acceleration jumps) should be sampled as
/// two intervals.
///
/// A coarse step whose two ends are both beyond the same edge of the frame
/// by more than the margin is skipped whole: a 6 px arc of a smooth path
/// cannot reach back into the frame.
pub fn sample_path<F, E>(cam: &Camera, path: F, ta: f64, tb: f64, margin_px: f64, mut emit: E)
where
    F: Fn(f64) -> Option<Point3<f64>>,
    E: FnMut(&PathSample),
{
    // Also rejects NaN bounds.
    if tb.partial_cmp(&ta) != Some(std::cmp::Ordering::Greater) {
        return;
    }
    let (w, h) = (cam.lens.width_px as f64, cam.lens.height_px as f64);
    let outside = |q: &Point2<f64>| -> u8 {
        let mut code = 0;
        if q.x < -margin_px {
            code |= 1;
        }
        if q.x > w + margin_px {
            code |= 2;
        }
        if q.y < -margin_px {
            code |= 4;
        }
        if q.y > h + margin_px {
            code |= 8;
        }
        code
    };
    let project = |t: f64| -> Option<(Point3<f64>, Point2<f64>)> {
        let p = path(t)?;
        let q = cam.project(&p)?;
        Some((p, q.0))
    };
    // Quadratic (Lagrange) interpolation through s = 0, ½, 1.
    let quad2 = |a: &Point2<f64>, m: &Point2<f64>, b: &Point2<f64>, s: f64| {
        let l0 = 2.0 * (s - 0.5) * (s - 1.0);
        let l1 = -4.0 * s * (s - 1.0);
        let l2 = 2.0 * s * (s - 0.5);
        Point2::from(a.coords * l0 + m.coords * l1 + b.coords * l2)
    };
    let mut t = ta;
    let mut qa = project(ta);
    let mut step = (tb - ta) / 32.0;
    let min_step = (tb - ta) * 1e-7;
    while t < tb {
        let t1 = (t + step).min(tb);
        let hstep = t1 - t;
        let qm = project(t + 0.5 * hstep);
        let q1 = project(t1);
        match (qa, qm, q1) {
            (Some((pa, a)), Some((pm, m)), Some((pb, b))) => {
                let arc = (m - a).norm() + (b - m).norm();
                if arc > 2.0 * COARSE_CHORD_PX && hstep > min_step {
                    step = hstep * 0.5 * COARSE_CHORD_PX / arc;
                    continue;
                }
                let oa = outside(&a);
                let skip = oa != 0 && (oa & outside(&b)) != 0 && (oa & outside(&m)) != 0;
                if !skip {
                    let err = [0.25, 0.75]
                        .iter()
                        .map(|s| match project(t + s * hstep) {
                            Some((_, q)) => (quad2(&a, &m, &b, *s) - q).norm(),
                            None => f64::INFINITY,
                        })
                        .fold(0.0, f64::max);
                    if err > INTERPOLATION_TOLERANCE_PX && hstep > min_step {
                        step = 0.5 * hstep;
                        continue;
                    }
                    let n = (arc / (0.95 * MAX_STEP_PX)).ceil().max(1.0) as usize;
                    let dt = hstep / n as f64;
                    for k in 0..n {
                        let sk = (k as f64 + 0.5) / n as f64;
                        let q = quad2(&a, &m, &b, sk);
                        if outside(&q) == 0 {
                            emit(&PathSample {
                                t: t + sk * hstep,
                                dt,
                                raw: q,
                                coarse: [pa, pm, pb],
                                s: sk,
                            });
                        }
                    }
                }
                step = if arc > 1e-9 {
                    (hstep * COARSE_CHORD_PX / arc).min(4.0 * hstep)
                } else {
                    4.0 * hstep
                };
            }
            _ => {
                // Undefined or behind the camera somewhere in the step:
                // project every sub-sample exactly and let the per-sample
                // checks drop what cannot be imaged.
                let n = 64;
                let dt = hstep / n as f64;
                for k in 0..n {
                    let tm = t + (k as f64 + 0.5) * dt;
                    if let Some((p, q)) = project(tm)
                        && outside(&q) == 0
                    {
                        emit(&PathSample {
                            t: tm,
                            dt,
                            raw: q,
                            coarse: [p, p, p],
                            s: 0.5,
                        });
                    }
                }
            }
        }
        t = t1;
        qa = q1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::camera::{Attitude, Distortion, Intrinsics, Lens};
    use nalgebra::Vector3;
    use proptest::prelude::*;

    fn small_camera(dist: Distortion) -> Camera {
        let lens = Lens {
            width_px: 160,
            height_px: 120,
            intrinsics: Intrinsics {
                fx_px: 200.0,
                fy_px: 200.0,
                cx_px: 79.5,
                cy_px: 59.5,
            },
            distortion: dist,
        };
        Camera::new(lens, Point3::new(0.0, 0.0, 1.0), Attitude::default())
    }

    /// Renders a uniform-flux straight path with footprint `sigma` and
    /// returns (image, in-frame time of its centre).
    fn render_line(
        cam: &Camera,
        p0: Point3<f64>,
        vel: Vector3<f64>,
        t_end: f64,
        flux: f64,
        sigma: f64,
    ) -> (Vec<f64>, f64) {
        let (w, h) = (cam.lens.width_px as usize, cam.lens.height_px as usize);
        let mut acc = Accumulator::new(w, h);
        let fp = Footprint::new(sigma);
        let mut in_frame = 0.0;
        {
            let mut layer = acc.layer(fp.layer);
            sample_path(
                cam,
                |t| Some(p0 + vel * t),
                0.0,
                t_end,
                20.0,
                |s| {
                    layer.deposit(s.raw.x, s.raw.y, flux * s.dt, fp.deposit_variance);
                    if cam.lens.contains(model::camera::RawPixel(s.raw)) {
                        in_frame += s.dt;
                    }
                },
            );
        }
        (acc.finish(), in_frame)
    }

    #[test]
    fn samples_are_spaced_below_a_quarter_pixel() {
        let cam = small_camera(Distortion {
            k1: -0.1,
            k2: 0.02,
            ..Distortion::NONE
        });
        // A curved, accelerating path across the frame.
        let path = |t: f64| {
            Some(Point3::new(
                -0.5 + 3.0 * t + 2.0 * t * t,
                -0.2 + 0.1 * (8.0 * t).sin(),
                0.1 * t,
            ))
        };
        let mut prev: Option<Point2<f64>> = None;
        let mut worst: f64 = 0.0;
        let mut count = 0;
        sample_path(&cam, path, 0.0, 0.4, 1e6, |s| {
            if let Some(p) = prev {
                worst = worst.max((s.raw - p).norm());
            }
            prev = Some(s.raw);
            count += 1;
        });
        assert!(count > 100);
        assert!(worst <= MAX_STEP_PX, "worst spacing {worst}");
    }

    #[test]
    fn interpolated_samples_match_exact_projection() {
        // A tight spiral (like a granule sliding on a vane, 60 px radius of
        // curvature in the image) and a fast distorted straight flight.
        let cam = small_camera(Distortion {
            k1: -0.15,
            k2: 0.03,
            p1: 5e-4,
            ..Distortion::NONE
        });
        let spiral = |t: f64| {
            let r = 0.2 + 0.5 * t;
            Some(Point3::new(
                r * (80.0 * t).cos(),
                r * (80.0 * t).sin(),
                -0.05 * t,
            ))
        };
        let flight = |t: f64| {
            Some(Point3::new(
                -0.5 + 35.0 * t,
                -0.25 + 20.0 * t,
                0.05 - 4.9 * t * t,
            ))
        };
        for (path, tb) in [
            (&spiral as &dyn Fn(f64) -> Option<Point3<f64>>, 0.04),
            (&flight, 0.03),
        ] {
            let mut worst: f64 = 0.0;
            let mut count = 0;
            sample_path(&cam, path, 0.0, tb, 1e6, |s| {
                let exact = cam.project(&path(s.t).unwrap()).unwrap().0;
                worst = worst.max((s.raw - exact).norm());
                count += 1;
            });
            assert!(count > 500);
            assert!(worst < 0.01, "worst interpolation error {worst} px");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]

        /// A streak's total energy is its flux times its in-frame time.
        #[test]
        fn streak_energy_is_flux_times_in_frame_time(
            x0 in -0.6f64..-0.1, y0 in -0.05f64..0.05, angle in -0.15f64..0.15,
            length in 0.3f64..1.2, speed in 2.0f64..40.0, sigma in 0.6f64..2.0, k1 in -0.1f64..0.0,
        ) {
            // Paths enter or leave through the left and right edges only, well
            // away from the corners: at a corner the light a streak spills out
            // of the frame is not balanced by the light it spills in.
            let cam = small_camera(Distortion { k1, ..Distortion::NONE });
            let vel = Vector3::new(angle.cos(), angle.sin(), 0.0) * speed;
            let t_end = length / speed;
            // An end of the path close to an edge would spill part of its
            // light out of the frame with nothing outside to balance it.
            for p in [Point3::new(x0, y0, 0.0), Point3::new(x0, y0, 0.0) + vel * t_end] {
                let u = cam.project(&p).unwrap().0.x;
                prop_assume!((u + 0.5).abs() > 4.0 * sigma + 1.0 && (u - 159.5).abs() > 4.0 * sigma + 1.0);
            }
            let flux = 1e6;
            let (img, _) = render_line(&cam, Point3::new(x0, y0, 0.0), vel, t_end, flux, sigma);
            let total: f64 = img.iter().sum();
            // Independent in-frame time: bisect where the projected centre
            // enters and leaves the sensor along the straight line.
            let inside = |t: f64| cam.project(&(Point3::new(x0, y0, 0.0) + vel * t))
                .is_some_and(|q| cam.lens.contains(q));
            let mut times = Vec::new();
            let n = 4000;
            let mut prev = inside(0.0);
            for i in 1..=n {
                let t = t_end * i as f64 / n as f64;
                let now = inside(t);
                if now != prev {
                    let (mut lo, mut hi) = (t - t_end / n as f64, t);
                    for _ in 0..60 {
                        let mid = 0.5 * (lo + hi);
                        if inside(mid) == prev { lo = mid } else { hi = mid }
                    }
                    times.push(0.5 * (lo + hi));
                    prev = now;
                }
            }
            let mut in_frame = 0.0;
            let mut state = inside(0.0);
            let mut last = 0.0;
            for t in times.iter().chain(std::iter::once(&t_end)) {
                if state { in_frame += t - last; }
                last = *t;
                state = !state;
            }
            prop_assume!(in_frame > 0.1 * t_end);
            let expected = flux * in_frame;
            prop_assert!((total - expected).abs() < 0.005 * expected,
                "total {total} expected {expected}");
        }

        /// Doubling the speed halves the per-pixel brightness of a streak.
        #[test]
        fn doubling_speed_halves_brightness(
            y0 in -0.15f64..0.15, angle in -0.5f64..0.5, speed in 5.0f64..30.0, sigma in 0.7f64..1.6,
        ) {
            let cam = small_camera(Distortion { k1: -0.05, ..Distortion::NONE });
            let dir = Vector3::new(angle.cos(), angle.sin(), 0.0);
            let p0 = Point3::new(-0.6, y0, 0.0);
            // Same geometric path (1.2 m long) at two speeds.
            let (slow, _) = render_line(&cam, p0, dir * speed, 1.2 / speed, 1e6, sigma);
            let (fast, _) = render_line(&cam, p0, dir * (2.0 * speed), 0.6 / speed, 1e6, sigma);
            let peak_slow = slow.iter().cloned().fold(0.0, f64::max);
            // Compare on the pixels the streak clearly covers.
            let mut worst: f64 = 0.0;
            for (s, f) in slow.iter().zip(&fast) {
                if *s > 0.3 * peak_slow {
                    worst = worst.max((f / s - 0.5).abs() / 0.5);
                }
            }
            prop_assert!(worst < 0.02, "worst relative deviation {worst}");
        }
    }
}
