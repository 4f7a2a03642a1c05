use super::*;
use crate::gray::BinaryImage;
use crate::stages::extract::{Refinement, principal_axis};
use crate::stages::rectify::Plane;
use model::frame::{DiscFrame, DiscPoint};
use model::rig::Rig;
use nalgebra::Point2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The points of `line` at λ = lam.0, lam.0 + 1, …, lam.1, each moved
/// along the normal by `noise(k)`, with weight `w`.
fn samples(
    line: &PolarLine,
    lam: (f64, f64),
    w: f64,
    mut noise: impl FnMut() -> f64,
) -> Vec<FramePoint> {
    let n = line.line.normal.into_inner();
    let mut out = Vec::new();
    let mut l = lam.0;
    while l <= lam.1 {
        let p = line.line.point_at(l).0 + n * noise();
        out.push(FramePoint {
            pos: DiscPoint(p),
            w,
            normal: None,
        });
        l += 1.0;
    }
    out
}

fn sd(v: &[f64]) -> f64 {
    model::stats::sd(v).unwrap()
}

/// Monte Carlo over noise seeds: slice centres with a known Gaussian
/// noise (σ = 0.3 px, weights 1/σ²) along a 200 px line far from the
/// origin; the spread of the fitted θ_T and ρ matches the covariance's sd
/// within 20 % (and their correlation the covariance's sign and size).
#[test]
fn covariance_matches_the_spread_of_fits() {
    let truth = PolarLine::new(0.7, 120.0);
    let sigma = 0.3;
    let normal = Normal::new(0.0, sigma).unwrap();
    let (mut th, mut rho, mut pred_t, mut pred_r) = (vec![], vec![], vec![], vec![]);
    for seed in 0..400u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let pts = samples(&truth, (150.0, 350.0), 1.0 / (sigma * sigma), || {
            normal.sample(&mut rng)
        });
        let idx: Vec<usize> = (0..pts.len()).collect();
        let Refinement::Refined(fit) = principal_axis(&pts, &idx) else {
            panic!("fit failed");
        };
        let c = line_covariance(&pts, &fit, true).unwrap();
        th.push(fit.theta_t);
        rho.push(fit.rho());
        pred_t.push(c[(0, 0)].sqrt());
        pred_r.push(c[(1, 1)].sqrt());
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    // Closed form: var φ = σ²/Σ(λ − λ̄)² with λ = 150…350 (201 points).
    let n: f64 = 201.0;
    let sll = n * (n * n - 1.0) / 12.0;
    let closed_t = sigma / sll.sqrt();
    let ratio_t = sd(&th) / closed_t;
    let ratio_r = sd(&rho) / mean(&pred_r);
    assert!(
        (0.8..1.2).contains(&ratio_t),
        "θ_T spread / closed form {ratio_t}"
    );
    assert!((sd(&th) / mean(&pred_t) - 1.0).abs() < 0.2);
    assert!(
        (0.8..1.2).contains(&ratio_r),
        "ρ spread / predicted {ratio_r}"
    );
    // ρ's sd is dominated by the lever arm: λ̄ = 250 px times φ's sd.
    assert!((mean(&pred_r) / (250.0 * closed_t) - 1.0).abs() < 0.1);
}

/// With line-strength weights (not precisions) the scale comes from the
/// residuals: doubling every weight leaves the covariance unchanged.
#[test]
fn uncalibrated_weights_are_scaled_by_their_residuals() {
    let line = PolarLine::new(1.1, 80.0);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let normal = Normal::new(0.0, 0.5).unwrap();
    let noise: Vec<f64> = (0..300).map(|_| normal.sample(&mut rng)).collect();
    let mut k = 0;
    let a = samples(&line, (50.0, 250.0), 1.0, || {
        k += 1;
        noise[k - 1]
    });
    let b: Vec<FramePoint> = a.iter().map(|p| FramePoint { w: 2.0, ..*p }).collect();
    let (ca, cb) = (
        line_covariance(&a, &line, false).unwrap(),
        line_covariance(&b, &line, false).unwrap(),
    );
    assert!((ca - cb).norm() < 1e-9 * ca.norm());
    // Calibrated weights of 1 claim σ = 1 px, larger than the 0.5 px
    // scatter: the covariance is then the weights' own (scale 1).
    let cc = line_covariance(&a, &line, true).unwrap();
    assert!(cc[(0, 0)] > 3.0 * ca[(0, 0)]);
    assert!(line_covariance(&a[..3], &line, true).is_none());
}

/// A binary image of the rig's size without line pixels.
fn empty(rig: &Rig) -> BinaryImage {
    BinaryImage::new(rig.image.width_px, rig.image.height_px)
}

/// Line pixels set along a parallel 4 px beside a line occupy one of the
/// strip's ten offsets (2…6 px on either side) at every λ; pixels on the
/// line's own ridge (1 px off) occupy almost none of it.
#[test]
fn strip_occupancy_counts_a_parallel_neighbour() {
    let rig = rig();
    let kin = kinematics(&rig);
    let line = PolarLine::new(0.5, 0.5 * kin.r_vane_px);
    let l = fitted(line, (300.0, 500.0));
    let mark = |offset: f64| marked(&rig, &kin, &line, offset);
    let beside = strip_occupancy(&mark(4.0), &kin, &l, None);
    assert!((0.09..0.16).contains(&beside), "{beside}");
    // Rounding a diagonal's samples to pixels lets a few 2 px samples land
    // on a 1 px pixel.
    assert!(strip_occupancy(&mark(1.0), &kin, &l, None) < 0.02);
    assert_eq!(strip_occupancy(&empty(&rig), &kin, &l, None), 0.0);
}

/// A twin's partner fitted with it ([`RidgeShape::beside`]) is no
/// neighbour in its strip: the parallel 4 px beside the line occupies
/// almost none of it then, and a neighbour 4 px on the other side fills
/// its one offset of those left.
#[test]
fn strip_occupancy_leaves_out_the_ridge_beside() {
    let rig = rig();
    let kin = kinematics(&rig);
    let line = PolarLine::new(0.5, 0.5 * kin.r_vane_px);
    let l = fitted(line, (300.0, 500.0));
    let partner = Line::from_polar(line.theta_t, line.rho() + 4.0);
    let plus = marked(&rig, &kin, &line, 4.0);
    let minus = marked(&rig, &kin, &line, -4.0);
    let with = strip_occupancy(&plus, &kin, &l, Some(&partner));
    assert!(with < 0.02, "{with}");
    // The partner's ridge (offsets 3, 4 and 5 px on its side, within 2 px
    // of it) is left out of the strip's samples, not counted empty: the
    // other side's neighbour fills 1 of the 7 offsets left against 1 of
    // the 10 without a partner.
    let alone = strip_occupancy(&minus, &kin, &l, None);
    let other = strip_occupancy(&minus, &kin, &l, Some(&partner));
    assert!((0.09..0.16).contains(&alone), "{alone}");
    assert!((other / alone - 10.0 / 7.0).abs() < 0.15, "{other} {alone}");
}

/// Line pixels along the parallel `offset` px beside `line`, λ 300–500.
fn marked(rig: &Rig, kin: &Kinematics, line: &PolarLine, offset: f64) -> BinaryImage {
    let mut b = empty(rig);
    let n = line.line.normal.into_inner();
    for k in 0..=200 {
        let p = DiscPoint(line.line.point_at(300.0 + k as f64).0 + n * offset);
        let r = kin
            .lens
            .raw_from_ideal(kin.plane.ideal_point(kin.frame.to_ideal(p)))
            .0;
        let (u, v) = (r.x.round() as usize, r.y.round() as usize);
        b.data[v * b.width as usize + u] = 255;
    }
    b
}

/// The confusion terms of a line with a parallel neighbour 4 px beside it
/// (strip occupancy `occ`; alone, the image's mean occupancy is its own):
/// `sd² = sd₀² + (K_STRIP w occ)² + (K_IMAGE w occ √(occ / IMAGE_OCCUPANCY_REF))²`,
/// `w` its ridge width
/// as given, the other lines' median when it has none, and
/// [`REFERENCE_WIDTH_PX`] when no line has one.
#[test]
fn confusion_scales_with_the_ridge_width() {
    let rig = rig();
    let kin = kinematics(&rig);
    let line = PolarLine::new(0.5, 0.5 * kin.r_vane_px);
    let lam = (300.0, 500.0);
    let l = fitted(line, lam);
    let beside = marked(&rig, &kin, &line, 4.0);
    let occ = strip_occupancy(&beside, &kin, &l, None);
    assert!(occ > 0.05, "{occ}");
    let s = samples(&line, lam, 100.0, || 0.0);
    let shape = |w: f64| Some(ridge(w, 0.0, 0.0, 0.0));
    let sd = |widths: &[Option<RidgeShape>], b: &BinaryImage| {
        assess_one(&kin, &l, &s, widths, b).theta_out_sd_deg
    };
    let sd0 = sd(&[shape(1.0)], &empty(&rig));
    let want = |w: f64| {
        (sd0.powi(2)
            + (K_STRIP_DEG_PER_PX * w * occ).powi(2)
            + (K_IMAGE_DEG_PER_PX * w * occ * (occ / IMAGE_OCCUPANCY_REF).sqrt()).powi(2))
        .sqrt()
    };
    for w in [0.5, 1.0, 1.65, 3.0] {
        let got = sd(&[shape(w)], &beside);
        assert!(
            (got / want(w) - 1.0).abs() < 1e-12,
            "w {w}: {got} against {}",
            want(w)
        );
    }
    assert!((sd(&[None], &beside) / want(REFERENCE_WIDTH_PX) - 1.0).abs() < 1e-12);
    assert!((sd(&[], &beside) / want(REFERENCE_WIDTH_PX) - 1.0).abs() < 1e-12);
    // A line without a width takes the others' median (1.6 of 1.0, 1.6, 2.0).
    let two = Assessment::of(
        &kin,
        &[l.clone(), l.clone(), l.clone(), l.clone()],
        &[s.clone(), s.clone(), s.clone(), s.clone()],
        Some(&[true; 4]),
        None,
        &[None, shape(1.0), shape(1.6), shape(2.0)],
        &beside,
    );
    assert!((two[0].theta_out_sd_deg - two[2].theta_out_sd_deg).abs() < 1e-15);
}

/// A line between two streaks that part: its θ_out sd is that of a
/// rotation by half their angle about its samples' centroid. Checked
/// against θ_out of the line so rotated (the width σ = 1 px trending by
/// 0.08 over λ 300–500: the streaks 2σ√0.16 = 0.8 px apart at the far
/// end, half their angle 0.002 rad); a width that bends by as much has
/// them crossing mid-line at twice the angle; a trend or bend under its
/// flag adds nothing.
#[test]
fn divergence_is_half_the_streaks_angle() {
    let rig = rig();
    let kin = kinematics(&rig);
    let line = PolarLine::new(0.5, 0.5 * kin.r_vane_px);
    let s = samples(&line, (300.0, 500.0), 1.0, || 0.0);
    let shape = |trend: f64, bend: f64| ridge(1.0, 0.0, trend, bend);
    let phi = 0.002;
    let centre = line.line.point_at(400.0).0;
    let th = line.theta_t + phi;
    let turned = PolarLine::new(th, centre.x * th.cos() + centre.y * th.sin());
    let want = (kin.theta_out(&turned).unwrap() - kin.theta_out(&line).unwrap())
        .abs()
        .to_degrees();
    let got = Assessment::divergence_sd_deg(&kin, &line, &shape(0.08, 0.0), &s);
    assert!((got / want - 1.0).abs() < 0.01, "{got} against {want}");
    let bent = Assessment::divergence_sd_deg(&kin, &line, &shape(0.0, -0.08), &s);
    assert!((bent / got - 2.0).abs() < 1e-6, "{bent} {got}");
    assert_eq!(
        Assessment::divergence_sd_deg(&kin, &line, &shape(0.04, 0.04), &s),
        0.0
    );
}

/// The divergence counts for a line alone in its strip, and not for one
/// with a neighbour 4 px beside it, whose sd is then that of the same
/// line without a trend (the confusion terms count the crowd).
#[test]
fn divergence_counts_for_a_line_alone() {
    let rig = rig();
    let kin = kinematics(&rig);
    let line = PolarLine::new(0.5, 0.5 * kin.r_vane_px);
    let lam = (300.0, 500.0);
    let l = fitted(line, lam);
    let s = samples(&line, lam, 100.0, || 0.0);
    let shape = |trend: f64| Some(ridge(1.0, 0.0, trend, 0.0));
    let sd = |sh: Option<RidgeShape>, b: &BinaryImage| {
        assess_one(&kin, &l, &s, &[sh], b).theta_out_sd_deg
    };
    let div = Assessment::divergence_sd_deg(&kin, &line, &shape(0.08).unwrap(), &s);
    assert!(div > 0.01, "{div}");
    let alone = sd(shape(0.08), &empty(&rig));
    let plain = sd(shape(0.0), &empty(&rig));
    assert!((alone / plain.hypot(div) - 1.0).abs() < 1e-12);
    let beside = marked(&rig, &kin, &line, 4.0);
    assert_eq!(sd(shape(0.08), &beside), sd(shape(0.0), &beside));
}

/// [`Assessment::of`] the one profiled line `l` with samples `s` and
/// shapes `shapes` (none, or its own) on `binary`.
fn assess_one(
    kin: &Kinematics,
    l: &FittedLine,
    s: &[FramePoint],
    shapes: &[Option<RidgeShape>],
    binary: &BinaryImage,
) -> Assessment {
    Assessment::of(
        kin,
        std::slice::from_ref(l),
        std::slice::from_ref(&s.to_vec()),
        Some(&[true]),
        None,
        shapes,
        binary,
    )[0]
}

/// The kinematics of `rig` in its own frame.
fn kinematics(rig: &Rig) -> Kinematics {
    let plane = Plane::of(rig);
    let frame = DiscFrame::new(plane.disc_centre(rig), rig.disc.sense);
    Kinematics::new(rig, frame, plane)
}

/// A ridge of width `width_px` with the given blend statistics and no
/// ridge beside it.
fn ridge(width_px: f64, amplitude_step: f64, width_trend: f64, width_bend: f64) -> RidgeShape {
    RidgeShape {
        width_px,
        amplitude_step,
        width_trend,
        width_bend,
        beside: None,
    }
}

fn rig() -> Rig {
    Rig::from_toml_str(model::rig::EXAMPLE_RIG).unwrap()
}

/// A line leaving the vane circle at θ_vane ≈ `theta_t + θ_out_im`, its
/// members from λ_E to λ_E + 250 px.
fn fitted(line: PolarLine, lam: (f64, f64)) -> FittedLine {
    FittedLine {
        line,
        members: vec![],
        lam_min: lam.0,
        lam_max: lam.1,
        rms_px: 0.0,
    }
}

/// A literal crossing pair: two profiled lines crossing in the middle of
/// their segments count each other (overlap 1) and are ok, at 1° as at 20°
/// (the other way, so both meet the vane circle): a crossing is no flag of
/// its own, only a blend's profile is; a line whose profile failed is
/// ambiguous whatever its neighbours; an isolated profiled line is ok, its
/// sd ∝ the slices' σ.
#[test]
fn quality_of_a_crossing_pair() {
    let rig = rig();
    let kin = kinematics(&rig);
    let r = kin.r_vane_px;
    let a = PolarLine::new(0.5, 0.5 * r);
    let lam_e = r * (0.5f64).acos().sin();
    let lam_a = (lam_e, lam_e + 250.0);
    let mid: Point2<f64> = a.line.point_at(lam_e + 125.0).0;
    let crossing = |deg: f64| {
        let t = 0.5 + deg.to_radians();
        let rho = mid.x * t.cos() + mid.y * t.sin();
        let b = PolarLine::new(t, rho);
        let lm = b.line.along(DiscPoint(mid));
        (b, (lm - 125.0, lm + 125.0))
    };
    let run = |deg: f64, profiled: [bool; 2]| {
        let (b, lam_b) = crossing(deg);
        let lines = [fitted(a, lam_a), fitted(b, lam_b)];
        let s = [
            samples(&a, lam_a, 100.0, || 0.0),
            samples(&b, lam_b, 100.0, || 0.0),
        ];
        Assessment::of(&kin, &lines, &s, Some(&profiled), None, &[], &empty(&rig))
    };
    for deg in [1.0, -20.0] {
        let pair = run(deg, [true, true]);
        assert_eq!(pair.len(), 2);
        for x in &pair {
            assert_eq!((x.overlap, x.quality), (1, Quality::Ok), "{deg}°");
        }
        let failed = run(deg, [false, true]);
        assert_eq!(failed[0].quality, Quality::Ambiguous, "{deg}°");
        assert_eq!(failed[1].quality, Quality::Ok, "{deg}°");
    }
    let alone = |w: f64| {
        Assessment::of(
            &kin,
            &[fitted(a, lam_a)],
            &[samples(&a, lam_a, w, || 0.0)],
            Some(&[true]),
            None,
            &[],
            &empty(&rig),
        )[0]
    };
    let (x1, x4) = (alone(100.0), alone(400.0));
    assert_eq!((x1.overlap, x1.quality), (0, Quality::Ok));
    // Slice precisions 4× as high halve the fit's part of the sd.
    let fit = |x: Assessment| (x.theta_out_sd_deg.powi(2) - SD_FLOOR_DEG.powi(2)).sqrt();
    assert!((fit(x1) / fit(x4) - 2.0).abs() < 1e-6);
}

/// The propagation through eqs. 10 and 18: on a flat disc θ_out = θ_out_im
/// = acos(ρ / r), so a covariance in ρ alone gives sd = σ_ρ / (r sin θ_out)
/// (the floor added in quadrature).
#[test]
fn flat_disc_propagation_is_the_closed_form() {
    let mut rig = rig();
    rig.disc.cone_angle_deg = 0.0;
    rig.disc.vane_pitch_deg = 0.0;
    let kin = kinematics(&rig);
    let r = kin.r_vane_px;
    let line = PolarLine::new(1.0, 0.4 * r);
    let sigma_rho = 0.05;
    let cov = Matrix2::new(0.0, 0.0, 0.0, sigma_rho * sigma_rho);
    let th = (0.4f64).acos();
    let want = (sigma_rho / (r * th.sin()))
        .to_degrees()
        .hypot(SD_FLOOR_DEG);
    let got = Assessment::theta_out_sd_deg(&kin, &line, &cov);
    assert!((got / want - 1.0).abs() < 1e-5, "{got} vs {want}");
    // No ejection point: no sd.
    let outside = PolarLine::new(1.0, 1.5 * r);
    assert!(Assessment::theta_out_sd_deg(&kin, &outside, &cov).is_infinite());
}

/// An isolated profiled line is ambiguous once its brightness steps past
/// [`MAX_AMPLITUDE_STEP`], or its width grows or shrinks along it past
/// [`MAX_WIDTH_TREND`], ok below; the step does not move its sd, the
/// trend past its flag adds its divergence
/// ([`Assessment::divergence_sd_deg`]).
#[test]
fn a_stepped_brightness_makes_a_line_ambiguous() {
    let rig = rig();
    let kin = kinematics(&rig);
    let line = PolarLine::new(0.5, 0.5 * kin.r_vane_px);
    let lam = (300.0, 500.0);
    let s = samples(&line, lam, 100.0, || 0.0);
    let shaped = |step: f64, trend: f64| {
        assess_one(
            &kin,
            &fitted(line, lam),
            &s,
            &[Some(ridge(1.0, step, trend, 0.0))],
            &empty(&rig),
        )
    };
    let with = |step: f64| shaped(step, 0.0);
    let (below, above) = (
        with(0.99 * MAX_AMPLITUDE_STEP),
        with(1.01 * MAX_AMPLITUDE_STEP),
    );
    assert_eq!(
        (below.quality, above.quality),
        (Quality::Ok, Quality::Ambiguous)
    );
    assert_eq!(below.theta_out_sd_deg, above.theta_out_sd_deg);
    for sign in [1.0, -1.0] {
        let (below, above) = (
            shaped(0.0, sign * 0.99 * MAX_WIDTH_TREND),
            shaped(0.0, sign * 1.01 * MAX_WIDTH_TREND),
        );
        assert_eq!(
            (below.quality, above.quality),
            (Quality::Ok, Quality::Ambiguous)
        );
        // Past the flag, and alone in its strip, the line takes in the
        // divergence its width implies; under it, nothing.
        assert_eq!(below.theta_out_sd_deg, shaped(0.0, 0.0).theta_out_sd_deg);
        let shape = ridge(1.0, 0.0, sign * 1.01 * MAX_WIDTH_TREND, 0.0);
        let div = Assessment::divergence_sd_deg(&kin, &line, &shape, &s);
        assert!(div > 0.0);
        let want = below.theta_out_sd_deg.hypot(div);
        assert!((above.theta_out_sd_deg / want - 1.0).abs() < 1e-12);
    }
}
