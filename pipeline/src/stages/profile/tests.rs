//! Known answers on tiny literal images: Gaussian ridges drawn by the
//! test's own formula (point samples of `b + a exp(−d² / 2σ²)` at pixel
//! centres, d the distance to the ridge), a straight one at a sub-pixel
//! line, a gravity-curved one, and one crossed by another.

use super::*;
use model::camera::{Distortion, Intrinsics};
use model::frame::Sense;

pub(crate) const W: u32 = 96;
pub(crate) const H: u32 = 64;

/// The test lens, with no rectification.
pub(crate) fn pixels() -> PlanePixels {
    PlanePixels {
        lens: lens(),
        plane: Plane::none(),
    }
}

fn lens() -> Lens {
    Lens {
        width_px: W,
        height_px: H,
        intrinsics: Intrinsics {
            fx_px: 500.0,
            fy_px: 500.0,
            cx_px: 48.0,
            cy_px: 32.0,
        },
        distortion: Distortion::NONE,
    }
}

/// The frame about A = (−200, −300) (ideal = raw pixels here): up-left of
/// the image, so that ridges moving to +u are outward paths of a ccw disc.
pub(crate) fn frame() -> DiscFrame {
    DiscFrame::new(IdealPixel(Point2::new(-200.0, -300.0)), Sense::Ccw)
}

/// An image whose pixel (u, v) is `10 + Σ 50 exp(−d_k² / 2)`, d_k the
/// distance from the k-th ridge given as a function of (u, v).
fn image(ridges: &[&dyn Fn(f64, f64) -> f64]) -> GrayImage {
    image_of_width(ridges, 1.0)
}

/// [`image`] with ridges of width σ: `10 + Σ 50 exp(−d_k² / 2σ²)`.
pub(crate) fn image_of_width(ridges: &[&dyn Fn(f64, f64) -> f64], sigma: f64) -> GrayImage {
    let mut img = GrayImage::filled(W, H, 10.0);
    for v in 0..H {
        for u in 0..W {
            let (uf, vf) = (u as f64, v as f64);
            let add: f64 = ridges
                .iter()
                .map(|d| 50.0 * (-0.5 * (d(uf, vf) / sigma).powi(2)).exp())
                .sum();
            img.data[(v * W + u) as usize] += add as f32;
        }
    }
    img
}

/// The image line through (u0, v0) with slope `m` (v = v0 + m (u − u0)),
/// moving to +u, as a line of the frame.
pub(crate) fn frame_line(u0: f64, v0: f64, m: f64) -> PolarLine {
    let f = frame();
    let p = f.from_ideal(IdealPixel(Point2::new(u0, v0)));
    let q = f.from_ideal(IdealPixel(Point2::new(u0 + 10.0, v0 + 10.0 * m)));
    let d = (q.0 - p.0).normalize();
    let theta = (-d.x).atan2(d.y).rem_euclid(std::f64::consts::TAU);
    PolarLine::new(theta, p.0.x * theta.cos() + p.0.y * theta.sin())
}

/// A fitted line seeded at `seed`, covering u in [4, W − 5].
pub(crate) fn seeded(seed: PolarLine) -> FittedLine {
    let f = frame();
    let at = |u: f64| {
        // λ of the seed's point at image column u.
        let p = f.from_ideal(IdealPixel(Point2::new(u, 0.0)));
        let n = seed.line.normal;
        // Solve (p + t (0, −1)) on the line: x n.x + y n.y = ρ.
        let t = (p.0.x * n.x + p.0.y * n.y - seed.rho()) / n.y;
        seed.line.along(DiscPoint(Point2::new(p.0.x, p.0.y - t)))
    };
    let (a, b) = (at(4.0), at(W as f64 - 5.0));
    FittedLine {
        line: seed,
        members: Vec::new(),
        lam_min: a.min(b),
        lam_max: a.max(b),
        rms_px: 0.0,
    }
}

/// [`profile_line`] of `seed` on `img` with the test lens and frame, no
/// crowding neighbours, and `partner`; the test fails when it fits none.
fn profiled(
    img: &GrayImage,
    seed: &FittedLine,
    partner: Option<&Segment>,
) -> (PolarLine, Vec<FramePoint>, RidgeShape) {
    profile_line(
        img,
        &pixels(),
        &frame(),
        seed,
        &Neighbours::default(),
        partner,
    )
    .unwrap()
}

#[test]
fn ridge_fit_recovers_exact_gaussian() {
    let x: Vec<f64> = (0..9).map(|k| 20.0 + k as f64).collect();
    let g = |t: f64| 7.0 + 42.0 * (-(t - 24.37).powi(2) / (2.0 * 1.3f64.powi(2))).exp();
    let y: Vec<f64> = x.iter().map(|&t| g(t)).collect();
    let f = fit_ridge(&x, &y, 24.0, 1.2).unwrap();
    assert!((f.centre - 24.37).abs() < 1e-9, "{f:?}");
    assert!(
        (f.width - 1.3).abs() < 1e-9
            && (f.amplitude - 42.0).abs() < 1e-8
            && (f.offset - 7.0).abs() < 1e-8
    );
    // No ridge (flat), or a dip: no fit.
    assert!(
        fit_ridge(&x, &[5.0; 9], 24.0, 1.2).is_none_or(|f| f.amplitude <= 0.0 || f.width > 3.9)
    );
    let dip: Vec<f64> = y.iter().map(|v| 60.0 - v).collect();
    assert!(fit_ridge(&x, &dip, 24.0, 1.2).is_none());
}

/// A straight ridge at v = 30.37 + 0.21 (u − 48), seeded 0.4 px and 0.3°
/// off: every column's profile is an exact Gaussian in v (width σ / cos),
/// so the line is recovered to the f32 rounding of the image, ~1e-4 px.
#[test]
fn straight_ridge_at_a_sub_pixel_line() {
    let (u0, v0, m): (f64, f64, f64) = (48.0, 30.37, 0.21);
    let c = 1.0 / (1.0 + m * m).sqrt();
    let img = image(&[&|u, v| (v - v0 - m * (u - u0)) * c]);
    let truth = frame_line(u0, v0, m);
    let seed = frame_line(u0, v0 + 0.4, (0.21f64.atan() + 0.3f64.to_radians()).tan());
    let (line, pts, _) = profiled(&img, &seeded(seed), None);
    assert!(pts.len() > 60, "{} slices", pts.len());
    let dt = (line.theta_t - truth.theta_t).to_degrees();
    let dr = line.rho() - truth.rho();
    assert!(
        dt.abs() < 2e-4 && dr.abs() < 1e-3,
        "dθ {dt:e}°, dρ {dr:e} px"
    );
    for p in &pts {
        assert!(truth.line.distance(p.pos).abs() < 1e-3);
    }
}

/// A gravity-like curved ridge v = 20 + 0.3 (u − 4) + 0.0003 (u − 4)²
/// (0.57 px of bend over 87 px, about gravity's largest): the slice centres lie on the curve (to the
/// profile's asymmetry from the curvature, ~1e-3 px), and the line is the
/// principal axis of the curve's points at those columns.
#[test]
fn gravity_curved_ridge() {
    let curve = |u: f64| 20.0 + 0.3 * (u - 4.0) + 0.0003 * (u - 4.0).powi(2);
    let slope = |u: f64| 0.3 + 0.0006 * (u - 4.0);
    let img = image(&[&|u, v| (v - curve(u)) / (1.0 + slope(u).powi(2)).sqrt()]);
    let seed = frame_line(4.0, 20.0, (curve(91.0) - 20.0) / 87.0);
    let (line, pts, _) = profiled(&img, &seeded(seed), None);
    let f = frame();
    let mut on_curve = Vec::new();
    for p in &pts {
        let q = f.to_ideal(p.pos).0;
        let e = q.y - curve(q.x);
        assert!(
            e.abs() < 5e-3,
            "centre ({}, {}) off the curve by {e}",
            q.x,
            q.y
        );
        let on = f.from_ideal(IdealPixel(Point2::new(q.x, curve(q.x))));
        on_curve.push(FramePoint { pos: on, ..*p });
    }
    let idx: Vec<usize> = (0..on_curve.len()).collect();
    let Refinement::Refined(want) = principal_axis(&on_curve, &idx) else {
        panic!()
    };
    let dt = (line.theta_t - want.theta_t).to_degrees();
    assert!(
        dt.abs() < 5e-3 && (line.rho() - want.rho()).abs() < 5e-3,
        "dθ {dt}°, dρ {}",
        line.rho() - want.rho()
    );
}

/// The straight ridge of the first test crossed at 40° by another: the
/// slices the other one disturbs are skipped and the line is recovered to
/// ~1e-3 px, where keeping them would move it by far more.
#[test]
fn ridge_with_a_crossing_one() {
    let (u0, v0, m): (f64, f64, f64) = (48.0, 30.37, 0.21);
    let c = 1.0 / (1.0 + m * m).sqrt();
    let m2 = (0.21f64.atan() + 40f64.to_radians()).tan();
    let c2 = 1.0 / (1.0 + m2 * m2).sqrt();
    let img = image(&[&|u, v| (v - v0 - m * (u - u0)) * c, &|u, v| {
        (v - 31.0 - m2 * (u - 60.0)) * c2
    }]);
    let truth = frame_line(u0, v0, m);
    let (line, pts, _) = profiled(&img, &seeded(truth), None);
    let dt = (line.theta_t - truth.theta_t).to_degrees();
    let dr = line.rho() - truth.rho();
    assert!(
        dt.abs() < 2e-3 && dr.abs() < 5e-3,
        "dθ {dt:e}°, dρ {dr:e} px, {} slices",
        pts.len()
    );
    // Slices within 8 px of the crossing (u ≈ 60) are gone.
    let f = frame();
    let near = pts
        .iter()
        .filter(|p| (f.to_ideal(p.pos).0.x - 60.4).abs() < 3.0)
        .count();
    assert_eq!(near, 0, "{} slices kept at the crossing", near);
}

/// The slices that [`slices`] leaves unfitted near another line are the
/// ones [`profile_line`] drops afterwards anyway: with and without the
/// pre-test, the slices kept are the same, to the bit, on a strongly
/// distorted lens (whose raw-to-frame scale the pre-test's margin must
/// cover) and a neighbour crossing at 8°, which runs within the crowding
/// radius over tens of slices.
#[test]
fn crowded_slices_left_unfitted_are_the_dropped_ones() {
    let mut px = pixels();
    px.lens.distortion = Distortion {
        k1: -0.4,
        k2: 0.2,
        p1: 0.01,
        p2: -0.01,
        k3: 0.0,
    };
    let (u0, v0, m): (f64, f64, f64) = (48.0, 30.37, 0.21);
    let c = 1.0 / (1.0 + m * m).sqrt();
    let m2 = (0.21f64.atan() + 8f64.to_radians()).tan();
    let c2 = 1.0 / (1.0 + m2 * m2).sqrt();
    let img = image(&[&|u, v| (v - v0 - m * (u - u0)) * c, &|u, v| {
        (v - 31.0 - m2 * (u - 50.0)) * c2
    }]);
    let f = frame();
    let line = seeded(frame_line(u0, v0, m));
    let other = seeded(frame_line(50.0, 31.0, m2));
    let near = &crate::stages::crowding::neighbours_among(
        &crate::stages::crowding::segments(&[line.clone(), other]),
        CROWD_RADIUS_PX,
    )[0];
    assert!(!near.segments.is_empty());
    let lam = (line.lam_min + END_TRIM_PX, line.lam_max - END_TRIM_PX);
    let kept = |s: &Vec<Slice>| -> Vec<(f64, f64, RidgeFit)> {
        s.iter()
            .filter(|s| near.clear([s.pos.0.x, s.pos.0.y]))
            .map(|s| (s.pos.0.x, s.pos.0.y, s.fit))
            .collect()
    };
    let plain = slices(&img, &px, &f, &line.line, lam, None, None);
    let fast = slices(&img, &px, &f, &line.line, lam, Some(near), None);
    assert_eq!(kept(&fast), kept(&plain));
    assert!(
        fast.len() + 10 < plain.len(),
        "{} of {} slices fitted",
        fast.len(),
        plain.len()
    );
}

/// Two parallel ridges 6 px apart, σ = 1.6 px, as the flat disc's 6 mm
/// spheres throw them side by side: seeded on its true line, the first
/// is pulled 0.05 px and more toward the other by its flank in the ± 4 px
/// slices, and recovered to ~1e-3 px when the other is its partner. A
/// partner whose ridge is not in the image changes nothing.
#[test]
fn a_partner_ridge_beside_no_longer_pulls_the_line() {
    let (u0, v0, m): (f64, f64, f64) = (48.0, 28.37, 0.21);
    let c = 1.0 / (1.0 + m * m).sqrt();
    let gap = 6.0 / c;
    let img = image_of_width(
        &[&|u, v| (v - v0 - m * (u - u0)) * c, &|u, v| {
            (v - v0 - gap - m * (u - u0)) * c
        }],
        1.6,
    );
    let truth = frame_line(u0, v0, m);
    let other = seeded(frame_line(u0, v0 + gap, m));
    let partner = crate::stages::crowding::segment(&other);
    let fit = |img: &GrayImage, p: Option<&Segment>| {
        let (line, _, _) = profiled(img, &seeded(truth), p);
        (
            (line.theta_t - truth.theta_t).to_degrees(),
            line.rho() - truth.rho(),
        )
    };
    let (_, dr_lone) = fit(&img, None);
    assert!(dr_lone.abs() > 0.05, "lone: dρ {dr_lone:e} px");
    let (dt, dr) = fit(&img, Some(&partner));
    assert!(
        dt.abs() < 2e-3 && dr.abs() < 2e-3,
        "with the partner: dθ {dt:e}°, dρ {dr:e} px"
    );
    let alone = image_of_width(&[&|u, v| (v - v0 - m * (u - u0)) * c], 1.6);
    let (dt, dr) = fit(&alone, Some(&partner));
    assert!(
        dt.abs() < 2e-3 && dr.abs() < 2e-3,
        "no ridge at the partner: dθ {dt:e}°, dρ {dr:e} px"
    );
}

/// `profile_lines` fits a line with its neighbour only when that is its
/// one neighbour within [`PARTNER_RADIUS_PX`]. Two parallel ridges 6 px
/// apart (σ = 1.6 px): both recovered to ~1e-3 px. Three: the middle one
/// has two neighbours and is profiled alone, to the bit as
/// [`profile_line`] without a partner profiles it; the outer two have one
/// each and come within 0.01 px, where alone they are 0.05 px and more
/// off.
#[test]
fn only_a_lone_neighbour_is_a_partner() {
    let (u0, v0, m): (f64, f64, f64) = (48.0, 22.37, 0.21);
    let c = 1.0 / (1.0 + m * m).sqrt();
    let gap = 6.0 / c;
    let d = move |k: f64| move |u: f64, v: f64| (v - v0 - k * gap - m * (u - u0)) * c;
    let (d0, d1, d2) = (d(0.0), d(1.0), d(2.0));
    let truth = |k: usize| frame_line(u0, v0 + k as f64 * gap, m);
    let run = |img: &GrayImage, n: usize| -> Vec<PolarLine> {
        let mut lines: Vec<FittedLine> = (0..n).map(|k| seeded(truth(k))).collect();
        let (_, shapes) = profile_lines(img, &pixels(), &frame(), &[], &mut lines);
        assert!(shapes.iter().all(Option::is_some));
        lines.iter().map(|l| l.line).collect()
    };
    let dr = |l: &PolarLine, k: usize| l.rho() - truth(k).rho();
    let two = run(&image_of_width(&[&d0, &d1], 1.6), 2);
    assert!(dr(&two[0], 0).abs() < 2e-3 && dr(&two[1], 1).abs() < 2e-3);
    let img = image_of_width(&[&d0, &d1, &d2], 1.6);
    let three = run(&img, 3);
    let alone = |k: usize| {
        let seed = seeded(truth(k));
        profiled(&img, &seed, None).0
    };
    assert_eq!(three[1], alone(1));
    // The outer ones: the third ridge, 12 px off, still lifts the far end
    // of the pair's window a little.
    for k in [0, 2] {
        let (with, without) = (dr(&three[k], k), dr(&alone(k), k));
        assert!(
            with.abs() < 0.01 && without.abs() > 0.05,
            "{k}: {with} against {without} alone"
        );
    }
}

/// The width trend by hand: constant widths give 0; widths rising from
/// 1.6 to 1.76 px evenly over the slices give 0.16 / 1.68 (the median);
/// the same falling, the negative; shuffled, the same; too few slices, 0.
#[test]
fn width_trend_of_literal_widths() {
    let lam: Vec<f64> = (0..101).map(|k| 40.0 + 2.0 * k as f64).collect();
    let flat: Vec<(f64, f64)> = lam.iter().map(|&l| (l, 1.6)).collect();
    assert!(width_trend(&flat).abs() < 1e-12);
    let rising: Vec<(f64, f64)> = lam
        .iter()
        .map(|&l| (l, 1.6 + 0.16 * (l - 40.0) / 200.0))
        .collect();
    let want = 0.16 / 1.68;
    assert!(
        (width_trend(&rising) - want).abs() < 1e-12,
        "{}",
        width_trend(&rising)
    );
    let falling: Vec<(f64, f64)> = rising.iter().map(|&(l, w)| (480.0 - l, w)).collect();
    assert!((width_trend(&falling) + want).abs() < 1e-12);
    let mut shuffled = rising.clone();
    shuffled.reverse();
    shuffled.swap(3, 70);
    assert!((width_trend(&shuffled) - want).abs() < 1e-12);
    assert_eq!(width_trend(&rising[..2]), 0.0);
}

/// On literal images (σ = 1.6 px): one straight ridge keeps its width
/// along it; two leaving one point 1.5° apart (2 px apart at the far
/// end of the slices, as the rendered pair is across the ring), their sum fitted as one
/// ridge, widen along it past [`crate::stages::uncertainty::MAX_WIDTH_TREND`]
/// though their brightness does not step.
#[test]
fn two_ridges_leaving_one_point_widen_their_line() {
    let (u0, v0, m): (f64, f64, f64) = (4.0, 30.37, 0.05);
    let c = 1.0 / (1.0 + m * m).sqrt();
    let m2 = (m.atan() + 1.5f64.to_radians()).tan();
    let c2 = 1.0 / (1.0 + m2 * m2).sqrt();
    let one = |u: f64, v: f64| (v - v0 - m * (u - u0)) * c;
    let other = |u: f64, v: f64| (v - v0 - m2 * (u - u0)) * c2;
    let mid = frame_line(u0, v0, 0.5 * (m + m2));
    let shape = |img: &GrayImage| profiled(img, &seeded(mid), None).2;
    let single = shape(&image_of_width(&[&one], 1.6));
    assert!(single.width_trend.abs() < 0.01, "{single:?}");
    let pair = shape(&image_of_width(&[&one, &other], 1.6));
    assert!(
        pair.width_trend > crate::stages::uncertainty::MAX_WIDTH_TREND
            && pair.amplitude_step < crate::stages::uncertainty::MAX_AMPLITUDE_STEP,
        "{pair:?}"
    );
}

/// On literal images (σ = 1.1 px, the concave disc's KCl): two ridges
/// crossing at 2° in the middle of the slices (1.5 px apart at either
/// end), their sum fitted as one ridge, are narrowest in the middle: the
/// width does not trend, it bends past
/// [`crate::stages::uncertainty::MAX_WIDTH_BEND`], and the line is a
/// blend; the single ridge along their bisector does not bend.
#[test]
fn two_ridges_crossing_mid_line_bend_its_width() {
    use crate::stages::uncertainty::{MAX_WIDTH_BEND, MAX_WIDTH_TREND, is_blend};
    let (u0, v0, m): (f64, f64, f64) = (48.0, 30.37, 0.05);
    let tilt = |deg: f64| (m.atan() + deg.to_radians()).tan();
    let ridge = |slope: f64| {
        let c = 1.0 / (1.0 + slope * slope).sqrt();
        move |u: f64, v: f64| (v - v0 - slope * (u - u0)) * c
    };
    let (one, other, mid) = (ridge(tilt(1.0)), ridge(tilt(-1.0)), ridge(m));
    let shape = |img: &GrayImage| profiled(img, &seeded(frame_line(u0, v0, m)), None).2;
    let single = shape(&image_of_width(&[&mid], 1.1));
    assert!(
        single.width_bend.abs() < 0.01 && !is_blend(&single),
        "{single:?}"
    );
    let pair = shape(&image_of_width(&[&one, &other], 1.1));
    assert!(
        pair.width_trend.abs() < MAX_WIDTH_TREND && pair.width_bend > MAX_WIDTH_BEND,
        "{pair:?}"
    );
    assert!(is_blend(&pair));
}

/// The width bend by hand: constant and linearly rising widths give 0
/// (a trend is not a bend); `1 + 0.5 |u|` over u in [−1, 1], a V, gives
/// its projection on `u² − 1/3`, 0.5 · 45/48, over its median 1.25;
/// `1.6 + 0.2 u²` gives 0.2 over its median 1.65 (2001 slices: the
/// sampling and the noise allowance within 1e-3); reversed, the same;
/// too few slices, 0.
#[test]
fn width_bend_of_literal_widths() {
    let n = 2001;
    let lam: Vec<f64> = (0..n).map(|k| 40.0 + 0.1 * k as f64).collect();
    let u = |l: f64| (l - 140.0) / 100.0;
    let of =
        |f: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> { lam.iter().map(|&l| (l, f(u(l)))).collect() };
    assert!(width_bend(&of(&|_| 1.6)).abs() < 1e-12);
    assert!(width_bend(&of(&|x| 1.6 + 0.16 * x)).abs() < 1e-9);
    let v = width_bend(&of(&|x| 1.0 + 0.5 * x.abs()));
    assert!((v - 0.5 * 45.0 / 48.0 / 1.25).abs() < 1e-3, "{v}");
    let q = of(&|x| 1.6 + 0.2 * x * x);
    assert!(
        (width_bend(&q) - 0.2 / 1.65).abs() < 1e-3,
        "{}",
        width_bend(&q)
    );
    let mut r = q.clone();
    r.reverse();
    assert!((width_bend(&r) - width_bend(&q)).abs() < 1e-12);
    let hump = of(&|x| 1.6 - 0.2 * x * x);
    assert!(
        (width_bend(&hump) + 0.2 / 1.55).abs() < 1e-3,
        "{}",
        width_bend(&hump)
    );
    assert_eq!(width_bend(&q[..3]), 0.0);
}

/// Noisy widths do not bend: 101 slices with 10 % Gaussian noise on a
/// constant width stay inside the ambiguity limit on every seed; widths
/// 40 % wider at the ends than in the middle (a V) under the same noise
/// are past it.
#[test]
fn noisy_widths_do_not_bend_but_crossing_streaks_do() {
    use crate::stages::uncertainty::MAX_WIDTH_BEND;
    let lam: Vec<f64> = (0..101).map(|k| 40.0 + 2.0 * k as f64).collect();
    for seed in 0..20 {
        let noise = gaussian_noise(lam.len(), 0.1, 200 + seed);
        let with = |f: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
            lam.iter()
                .zip(&noise)
                .map(|(&l, e)| (l, f((l - 140.0) / 100.0) * (1.0 + e)))
                .collect()
        };
        let b = width_bend(&with(&|_| 1.6));
        assert!(b.abs() <= MAX_WIDTH_BEND, "seed {seed}: {b}");
        let b = width_bend(&with(&|x| 1.6 * (1.0 + 0.4 * x.abs())));
        assert!(b > MAX_WIDTH_BEND, "seed {seed}: {b}");
    }
}

/// The amplitude step: zero for a brightness that is a quadratic in λ,
/// small for a smooth one with 1 % pseudo-noise, large for a step, growing
/// with the step, and blind to the scale of the amplitudes.
#[test]
fn amplitude_step_of_smooth_and_stepped_brightness() {
    let lam: Vec<f64> = (0..200).map(|k| 40.0 + k as f64).collect();
    let quad: Vec<(f64, f64)> = lam
        .iter()
        .map(|&l| (l, 150.0 - 0.2 * l + 2e-4 * l * l))
        .collect();
    assert!(amplitude_step(quad.clone()) < 1e-9);
    let noisy: Vec<(f64, f64)> = quad
        .iter()
        .enumerate()
        .map(|(k, &(l, a))| {
            (
                l,
                a * (1.0 + 0.01 * ((k * 7919 % 200) as f64 / 100.0 - 1.0)),
            )
        })
        .collect();
    assert!(amplitude_step(noisy) < 0.01);
    // A second streak of a given brightness joining for the last quarter.
    let joined = |extra: f64| -> Vec<(f64, f64)> {
        quad.iter()
            .map(|&(l, a)| (l, if l >= 190.0 { a + extra } else { a }))
            .collect()
    };
    let (half, full) = (amplitude_step(joined(50.0)), amplitude_step(joined(100.0)));
    assert!(half > 0.1 && full > 1.8 * half, "{half} {full}");
    // Shuffled input, or amplitudes ten times as bright: the same.
    let mut shuffled = joined(100.0);
    shuffled.reverse();
    assert!((amplitude_step(shuffled) - full).abs() < 1e-12);
    let bright: Vec<(f64, f64)> = joined(100.0).iter().map(|&(l, a)| (l, 10.0 * a)).collect();
    assert!((amplitude_step(bright) / full - 1.0).abs() < 1e-9);
    // Too few slices for a window and a quadratic.
    assert_eq!(amplitude_step(quad[..12].to_vec()), 0.0);
}

/// On a literal image: a straight ridge of constant brightness has no
/// step; the same ridge with a second, coincident one joining it over
/// its last third (twice as bright there) has one past the ambiguity
/// limit, though its centres are those of one ridge.
#[test]
fn a_coincident_streak_joining_steps_the_brightness() {
    let (u0, v0, m): (f64, f64, f64) = (48.0, 30.37, 0.21);
    let c = 1.0 / (1.0 + m * m).sqrt();
    let d = move |u: f64, v: f64| (v - v0 - m * (u - u0)) * c;
    let one = image(&[&d]);
    let two = image(&[&d, &move |u, v| if u >= 62.0 { d(u, v) } else { 1e3 }]);
    let seed = seeded(frame_line(u0, v0, m));
    let shape = |img: &GrayImage| profiled(img, &seed, None).2;
    let (a, b) = (shape(&one), shape(&two));
    assert!(a.amplitude_step < 1e-3, "{a:?}");
    assert!(
        b.amplitude_step > crate::stages::uncertainty::MAX_AMPLITUDE_STEP,
        "{b:?}"
    );
    assert!((a.width_px - 1.0 / c).abs() < 0.05, "{a:?}");
}

/// Seeded Gaussian noise, `n` values of standard deviation `sd`.
pub(crate) fn gaussian_noise(n: usize, sd: f64, seed: u64) -> Vec<f64> {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, sd).unwrap();
    (0..n).map(|_| normal.sample(&mut rng)).collect()
}

/// The noise from successive differences: 0 on a straight ramp, with or
/// without one step in it (one difference among many); the standard
/// deviation of Gaussian noise added to a ramp, within 5 %; 0 for two
/// values.
#[test]
fn successive_noise_of_ramps_steps_and_noise() {
    let ramp: Vec<f64> = (0..400).map(|k| 3.0 + 0.25 * k as f64).collect();
    assert!(successive_noise(&ramp).abs() < 1e-12);
    let stepped: Vec<f64> = ramp
        .iter()
        .enumerate()
        .map(|(k, &x)| if k >= 300 { x + 40.0 } else { x })
        .collect();
    assert!(successive_noise(&stepped).abs() < 1e-12);
    let noisy: Vec<f64> = ramp
        .iter()
        .zip(gaussian_noise(ramp.len(), 0.3, 7))
        .map(|(x, e)| x + e)
        .collect();
    let long: Vec<f64> = (0..4000)
        .map(|k| 3.0 + 0.25 * k as f64)
        .zip(gaussian_noise(4000, 0.3, 11))
        .map(|(x, e)| x + e)
        .collect();
    assert!(
        (successive_noise(&long) / 0.3 - 1.0).abs() < 0.05,
        "{}",
        successive_noise(&long)
    );
    assert!(successive_noise(&noisy) > 0.2);
    assert_eq!(successive_noise(&ramp[..2]), 0.0);
}

/// A faint streak's noisy brightness is not a blend: amplitudes along a
/// smooth brightness with 8 % Gaussian noise, 200 slices (windows of 25,
/// whose means scatter by 1.6 %), stay under the ambiguity limit on every
/// seed, where the largest window mean alone passes it on most; a second
/// streak of a third the brightness joining for the last quarter, under
/// the same noise, is still past it on every seed.
#[test]
fn noisy_brightness_is_not_a_step_but_a_joining_streak_is() {
    use crate::stages::uncertainty::MAX_AMPLITUDE_STEP;
    let lam: Vec<f64> = (0..200).map(|k| 40.0 + k as f64).collect();
    let smooth = |l: f64| 150.0 - 0.2 * l + 2e-4 * l * l;
    let mut plain_past = 0;
    for seed in 0..20 {
        let noise = gaussian_noise(lam.len(), 0.08, seed);
        let single: Vec<(f64, f64)> = lam
            .iter()
            .zip(&noise)
            .map(|(&l, e)| (l, smooth(l) * (1.0 + e)))
            .collect();
        let step = amplitude_step(single.clone());
        assert!(step < MAX_AMPLITUDE_STEP, "seed {seed}: {step}");
        // The statistic without the noise allowance, by hand: the largest
        // |mean| of 25 successive residuals from the least-squares quadratic.
        let q = quadratic(&single, &vec![1.0; single.len()]).unwrap();
        let r: Vec<f64> = single
            .iter()
            .map(|(l, a)| a - (q[0] + q[1] * l + q[2] * l * l))
            .collect();
        let worst = r
            .windows(25)
            .map(|w| (w.iter().sum::<f64>() / 25.0).abs())
            .fold(0.0, f64::max);
        let m = median(single.iter().map(|x| x.1).collect());
        if worst / m > MAX_AMPLITUDE_STEP {
            plain_past += 1;
        }
        let joined: Vec<(f64, f64)> = lam
            .iter()
            .zip(&noise)
            .map(|(&l, e)| {
                let a = smooth(l) * if l >= 190.0 { 4.0 / 3.0 } else { 1.0 };
                (l, a * (1.0 + e))
            })
            .collect();
        let step = amplitude_step(joined);
        assert!(step > MAX_AMPLITUDE_STEP, "seed {seed}: {step}");
    }
    assert!(plain_past >= 10, "{plain_past} of 20");
}

/// A faint streak's noisy widths do not trend: 101 slices with 10 %
/// Gaussian noise on a constant width stay inside the ambiguity limit on
/// every seed; widths growing by 30 % along the line under the same noise
/// are still past it.
#[test]
fn noisy_widths_do_not_trend_but_diverging_streaks_do() {
    use crate::stages::uncertainty::MAX_WIDTH_TREND;
    let lam: Vec<f64> = (0..101).map(|k| 40.0 + 2.0 * k as f64).collect();
    for seed in 0..20 {
        let noise = gaussian_noise(lam.len(), 0.1, 100 + seed);
        let flat: Vec<(f64, f64)> = lam
            .iter()
            .zip(&noise)
            .map(|(&l, e)| (l, 1.6 * (1.0 + e)))
            .collect();
        let t = width_trend(&flat);
        assert!(t.abs() <= MAX_WIDTH_TREND, "seed {seed}: {t}");
        let growing: Vec<(f64, f64)> = lam
            .iter()
            .zip(&noise)
            .map(|(&l, e)| (l, 1.6 * (1.0 + 0.3 * (l - 40.0) / 200.0) * (1.0 + e)))
            .collect();
        let t = width_trend(&growing);
        assert!(t > MAX_WIDTH_TREND, "seed {seed}: {t}");
    }
}

/// Two ridges end to end, 3 px apart across (within the crowding radius)
/// where one ends and the other begins: the first's line covers its own
/// ridge (u ≤ 50), the second's line runs on over the whole image, as a
/// line whose members overrun into a streak it meets. Every slice of the
/// first lies beside the second's segment, so its profile fails; profiled
/// again beside the λ range the second's own profile accepted, it is on
/// its ridge to 0.01 px.
#[test]
fn a_line_beside_an_overrunning_neighbour_is_profiled_again() {
    let m: f64 = 0.1;
    let c = 1.0 / (1.0 + m * m).sqrt();
    let first = move |u: f64, v: f64| {
        if u <= 50.0 {
            (v - 30.0 - m * (u - 48.0)) * c
        } else {
            1e3
        }
    };
    let second = move |u: f64, v: f64| {
        if u >= 56.0 {
            (v - 33.0 - m * (u - 48.0)) * c
        } else {
            1e3
        }
    };
    let img = image(&[&first, &second]);
    let (px, f) = (pixels(), frame());
    // The first line's λ range ends at its ridge's end, u = 50.
    let mut a = seeded(frame_line(48.0, 30.0, m));
    let end = f.from_ideal(IdealPixel(Point2::new(50.0, 30.0 + 2.0 * m)));
    let l_end = a.line.line.along(end);
    if l_end < a.lam_max && (a.lam_max - l_end) < (l_end - a.lam_min) {
        a.lam_max = l_end;
    } else {
        a.lam_min = l_end;
    }
    let b = seeded(frame_line(48.0, 33.0, m));
    // Beside the second's whole segment, the first has no slice to fit.
    let near = crate::stages::crowding::neighbours_among(
        &crate::stages::crowding::segments(&[a.clone(), b.clone()]),
        CROWD_RADIUS_PX,
    );
    assert!(profile_line(&img, &px, &f, &a, &near[0], None).is_none());
    let mut lines = [a, b];
    let out = profile_lines_full(&img, &px, &f, &[], &mut lines);
    assert!(out.shapes.iter().all(Option::is_some), "{:?}", out.shapes);
    let truth = frame_line(48.0, 30.0, m);
    for u in [10.0, 45.0] {
        let p = f.from_ideal(IdealPixel(Point2::new(u, 30.0 + m * (u - 48.0))));
        assert!(truth.line.distance(p).abs() < 1e-9);
        let d = lines[0].line.line.distance(p).abs();
        assert!(d < 0.01, "u {u}: {d} px off");
    }
}
