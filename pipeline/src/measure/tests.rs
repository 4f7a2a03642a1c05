//! Tests of the whole measurement on synthetic images, and the test rig and
//! images the other modules' tests share.

use super::*;
use crate::output::Trajectory;
use crate::synth;
use model::camera::IdealPixel;
use model::frame::Sense;
use model::rig::{CameraSection, DiscSection, ImageSection, MeasurementSection};
use nalgebra::Point2;

/// A small rig: `w × h` image, no distortion, vane radius `r_px` in
/// pixels (H = 1 m), disc centre at `center` (raw px).
pub(crate) fn small_rig(
    w: u32,
    h: u32,
    center: [f64; 2],
    r_px: f64,
    cone_deg: f64,
    sense: Sense,
) -> Rig {
    let f = 944.44;
    let rig = Rig {
        image: ImageSection {
            width_px: w,
            height_px: h,
        },
        camera: CameraSection {
            fx_px: f,
            fy_px: f,
            cx_px: w as f64 / 2.0,
            cy_px: h as f64 / 2.0,
            dist: [0.0; 5],
            pixel_pitch_m: 9e-6,
            focal_length_m: f * 9e-6,
            height_above_ejection_plane_m: 1.0,
            rvec: None,
            tvec: None,
        },
        disc: DiscSection {
            center_px: center,
            speed_rpm: 800.0,
            sense,
            vane_radius_m: r_px / f,
            vane_pitch_deg: -3.5,
            cone_angle_deg: cone_deg,
        },
        // The test lines are drawn at outlet angles up to 62°, beyond
        // what this disc could throw without friction (the default upper
        // bound): widen the plausible range explicitly.
        measurement: MeasurementSection {
            theta_out_min_deg: Some(15.0),
            theta_out_max_deg: Some(75.0),
            ..MeasurementSection::default()
        },
    };
    rig.validate().unwrap();
    rig
}

/// Image point of frame point `(x, y)` for a ccw disc.
fn img_of(center: [f64; 2], p: [f64; 2]) -> [f64; 2] {
    [center[0] + p[0], center[1] - p[1]]
}

/// Draws the line `(θ_T, ρ)` from λ = `lam0` to `lam1`.
fn draw(
    img: &mut GrayImage,
    center: [f64; 2],
    theta_t: f64,
    rho: f64,
    lam0: f64,
    lam1: f64,
    amp: f64,
) {
    let (s, c) = theta_t.sin_cos();
    let at = |l: f64| img_of(center, [rho * c - l * s, rho * s + l * c]);
    synth::draw_line(img, at(lam0), at(lam1), 1.0, amp);
}

fn angle_diff_deg(a: f64, b: f64) -> f64 {
    ((a - b + 540.0).rem_euclid(360.0) - 180.0).abs()
}

/// The trajectory whose angle `key` (degrees) is nearest to `want`.
fn nearest(m: &Measurement, key: fn(&Trajectory) -> f64, want: f64) -> &Trajectory {
    m.trajectories
        .iter()
        .min_by(|a, b| angle_diff_deg(key(a), want).total_cmp(&angle_diff_deg(key(b), want)))
        .expect("the measurement has trajectories")
}

/// Lines of a test image: (θ_vane, θ_o) in degrees.
const LINES: [(f64, f64); 4] = [(-20.0, 35.0), (5.0, 50.0), (25.0, 28.0), (-45.0, 62.0)];

pub(crate) fn test_image(center: [f64; 2], r: f64, seed: u64) -> GrayImage {
    let mut img = GrayImage::filled(360, 360, 20.0);
    for (k, &(vane, th_o)) in LINES.iter().enumerate() {
        let (vane, th_o) = (vane.to_radians(), th_o.to_radians());
        let lam0 = r * th_o.sin() + 10.0;
        draw(
            &mut img,
            center,
            vane - th_o,
            r * th_o.cos(),
            lam0,
            lam0 + 400.0,
            30.0 + 5.0 * k as f64,
        );
    }
    synth::add_noise(&mut img, 1.5, seed);
    img
}

#[test]
fn hough_and_refinement_recover_theta_and_rho() {
    let center = [-60.0, 180.0];
    let r = 150.0;
    let rig = small_rig(360, 360, center, r, 0.0, Sense::Ccw);
    // The lines are drawn straight, not bent by gravity: no ballistic
    // correction (its own tests are in stages::ballistic).
    let straight = MeasureOptions {
        ballistic: false,
        ..MeasureOptions::default()
    };
    for seed in 0..3 {
        let img = test_image(center, r, seed);
        let m = measure(&img, &rig, &straight).unwrap();
        assert_eq!(
            m.trajectories.len(),
            LINES.len(),
            "seed {seed}: {:?}",
            m.trajectories
        );
        for &(vane, th_o) in &LINES {
            let theta_t = (vane - th_o).rem_euclid(360.0);
            let rho = r * th_o.to_radians().cos();
            let t = nearest(&m, |t| t.theta_t_deg, theta_t);
            let dt = angle_diff_deg(t.theta_t_deg, theta_t);
            let dr = (t.rho_px - rho).abs();
            eprintln!(
                "seed {seed} line ({vane}, {th_o}): dθ_T = {dt:.5}°, dρ = {dr:.4} px, {} px",
                t.pixels
            );
            assert!(
                dt <= 0.02,
                "seed {seed}: θ_T {} vs {theta_t}: {dt:.4}°",
                t.theta_t_deg
            );
            assert!(
                dr <= 0.05,
                "seed {seed}: ρ {} vs {rho}: {dr:.4} px",
                t.rho_px
            );
            assert!(
                angle_diff_deg(t.theta_vane_deg, vane) < 0.05,
                "θ_vane {} vs {vane}",
                t.theta_vane_deg
            );
            assert!((t.theta_out_im_deg - th_o).abs() < 0.05);
            // Flat disc: no correction, no vertical component.
            assert!((t.theta_out_deg - t.theta_out_im_deg).abs() < 1e-12);
            assert!(t.v_k.abs() < 1e-12);
        }
    }
}

#[test]
fn hough_only_is_within_its_cell() {
    let center = [-60.0, 180.0];
    let r = 150.0;
    let rig = small_rig(360, 360, center, r, 0.0, Sense::Ccw);
    let opts = MeasureOptions {
        refine: false,
        ..MeasureOptions::default()
    };
    let img = test_image(center, r, 7);
    let m = measure(&img, &rig, &opts).unwrap();
    assert_eq!(m.trajectories.len(), LINES.len());
    for &(vane, th_o) in &LINES {
        let theta_t = (vane - th_o).rem_euclid(360.0);
        let rho = r * th_o.to_radians().cos();
        let t = nearest(&m, |t| t.theta_t_deg, theta_t);
        assert!(
            angle_diff_deg(t.theta_t_deg, theta_t) <= opts.theta_cell_deg,
            "{} vs {theta_t}",
            t.theta_t_deg
        );
        assert!(
            (t.rho_px - rho).abs() <= opts.rho_cell_px,
            "{} vs {rho}",
            t.rho_px
        );
    }
}

#[test]
fn clockwise_disc_is_the_mirror_image() {
    let center = [-60.0, 180.0];
    let r = 150.0;
    let ccw = small_rig(360, 360, center, r, 8.0, Sense::Ccw);
    let mut cw = small_rig(360, 360, [center[0], 359.0 - center[1]], r, 8.0, Sense::Cw);
    // The principal point is mirrored with the image (row v → 359 − v).
    cw.camera.cy_px = 359.0 - ccw.camera.cy_px;
    let img = test_image(center, r, 3);
    // Flip rows: the mirror image about a horizontal axis.
    let mut flipped = img.clone();
    for v in 0..360 {
        flipped.data[v * 360..(v + 1) * 360]
            .copy_from_slice(&img.data[(359 - v) * 360..(360 - v) * 360]);
    }
    let a = measure(&img, &ccw, &MeasureOptions::default()).unwrap();
    let b = measure(&flipped, &cw, &MeasureOptions::default()).unwrap();
    assert_eq!(a.trajectories.len(), LINES.len());
    assert_eq!(b.trajectories.len(), LINES.len());
    for ta in &a.trajectories {
        let want = (360.0 - ta.theta_vane_deg).rem_euclid(360.0);
        let tb = nearest(&b, |t| t.theta_vane_deg, want);
        assert!(
            angle_diff_deg(tb.theta_vane_deg, want) < 1e-6,
            "{} vs {want}",
            tb.theta_vane_deg
        );
        assert!((tb.theta_out_im_deg - ta.theta_out_im_deg).abs() < 1e-6);
        assert!((tb.speed - ta.speed).abs() < 1e-6 * ta.speed);
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let center = [-60.0, 180.0];
    let rig = small_rig(360, 360, center, 150.0, 10.0, Sense::Ccw);
    let img = test_image(center, 150.0, 5);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| measure(&img, &rig, &MeasureOptions::default()).unwrap())
    };
    let (a, b, c) = (run(1), run(2), run(3));
    assert_eq!(a.trajectories.len(), LINES.len());
    assert_eq!(a.trajectories, b.trajectories);
    assert_eq!(a.trajectories, c.trajectories);
    assert_eq!(a.binary, b.binary);
    assert_eq!(a.summary, c.summary);
}

#[test]
fn blank_image_gives_no_trajectory_and_a_diagnostic() {
    let rig = small_rig(200, 200, [-60.0, 100.0], 150.0, 0.0, Sense::Ccw);
    let mut img = GrayImage::filled(200, 200, 50.0);
    synth::add_noise(&mut img, 2.0, 1);
    let m = measure(&img, &rig, &MeasureOptions::default()).unwrap();
    assert!(m.trajectories.is_empty());
    assert!(
        m.diagnostics.iter().any(|d| d.contains("no trajectory")),
        "{:?}",
        m.diagnostics
    );
    assert_eq!(m.summary.count, 0);
    assert!(m.summary.speed.mean.is_none());
}

#[test]
fn bad_input_is_a_clear_error() {
    let rig = small_rig(200, 200, [-60.0, 100.0], 150.0, 0.0, Sense::Ccw);
    let img = GrayImage::filled(201, 200, 0.0);
    let e = measure(&img, &rig, &MeasureOptions::default()).unwrap_err();
    assert!(matches!(e, Error::ImageSizeMismatch { .. }), "{e}");
    let mut far = rig;
    far.disc.center_px = [-350.0, 100.0];
    far.measurement.ring_width_px = Some(50.0);
    let e = measure(
        &GrayImage::filled(200, 200, 0.0),
        &far,
        &MeasureOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, Error::RingOutsideImage { .. }), "{e}");
    let opts = MeasureOptions {
        alpha: -1.0,
        ..MeasureOptions::default()
    };
    let e = measure(&GrayImage::filled(200, 200, 0.0), &rig, &opts).unwrap_err();
    assert!(e.to_string().contains("alpha"), "{e}");
}

#[test]
fn clutter_gives_few_false_lines() {
    let rig = small_rig(512, 512, [-100.0, 256.0], 200.0, 0.0, Sense::Ccw);
    for seed in 0..4 {
        let mut img = GrayImage::filled(512, 512, 60.0);
        synth::add_clutter(&mut img, 40.0, 8, 120, seed);
        synth::add_noise(&mut img, 2.0, seed);
        let m = measure(&img, &rig, &MeasureOptions::default()).unwrap();
        eprintln!("clutter seed {seed}: {} false lines", m.trajectories.len());
        assert!(
            m.trajectories.len() <= 2,
            "seed {seed}: {} false lines",
            m.trajectories.len()
        );
    }
}

#[test]
fn distorted_lines_are_measured_after_correction() {
    // Straight ideal lines drawn through the lens distortion (curved in
    // the raw image) are recovered as straight lines in ideal pixels.
    let center = [-60.0, 180.0];
    let r = 150.0;
    let mut rig = small_rig(360, 360, center, r, 0.0, Sense::Ccw);
    rig.camera.dist = [-0.3, 0.08, 0.001, -0.001, 0.0];
    let lens = rig.lens();
    let a = lens.ideal_from_raw(rig.center_raw()).0;
    let mut img = GrayImage::filled(360, 360, 20.0);
    for &(vane, th_o) in &LINES {
        let (vane, th_o) = (vane.to_radians(), th_o.to_radians());
        let (theta_t, rho) = (vane - th_o, r * th_o.cos());
        let (s, c) = theta_t.sin_cos();
        let lam0 = r * th_o.sin() + 10.0;
        let pts: Vec<[f64; 2]> = (0..=400)
            .map(|k| {
                let l = lam0 + k as f64;
                let q = [a.x + rho * c - l * s, a.y - (rho * s + l * c)];
                let raw = lens.raw_from_ideal(IdealPixel(Point2::new(q[0], q[1]))).0;
                [raw.x, raw.y]
            })
            .collect();
        synth::draw_polyline(&mut img, &pts, 1.0, 35.0);
    }
    synth::add_noise(&mut img, 1.5, 11);
    let m = measure(&img, &rig, &MeasureOptions::default()).unwrap();
    assert_eq!(m.trajectories.len(), LINES.len(), "{:?}", m.diagnostics);
    for &(vane, th_o) in &LINES {
        let theta_t = (vane - th_o).rem_euclid(360.0);
        let rho = r * th_o.to_radians().cos();
        let t = nearest(&m, |t| t.theta_t_deg, theta_t);
        assert!(
            angle_diff_deg(t.theta_t_deg, theta_t) <= 0.03,
            "θ_T {} vs {theta_t}",
            t.theta_t_deg
        );
        assert!((t.rho_px - rho).abs() <= 0.08, "ρ {} vs {rho}", t.rho_px);
    }
}

#[test]
fn a_reused_scratch_gives_the_same_measurement() {
    // Image B measured with a scratch that measured image A (another
    // image, another rig, a larger window) equals B measured fresh.
    let center = [-60.0, 180.0];
    let rig_b = small_rig(360, 360, center, 150.0, 10.0, Sense::Ccw);
    let img_b = test_image(center, 150.0, 5);
    let rig_a = small_rig(512, 512, [-100.0, 256.0], 200.0, 0.0, Sense::Ccw);
    let mut img_a = GrayImage::filled(512, 512, 60.0);
    synth::add_clutter(&mut img_a, 40.0, 8, 120, 9);
    synth::add_noise(&mut img_a, 2.0, 9);
    let fresh = measure(&img_b, &rig_b, &MeasureOptions::default()).unwrap();
    assert_eq!(fresh.trajectories.len(), LINES.len());
    let mut scratch = Scratch::default();
    for _ in 0..2 {
        measure_with(&mut scratch, &img_a, &rig_a, &MeasureOptions::default()).unwrap();
        let again = measure_with(&mut scratch, &img_b, &rig_b, &MeasureOptions::default());
        let again = again.unwrap();
        assert_eq!(again.trajectories, fresh.trajectories);
        assert_eq!(again.summary, fresh.summary);
        assert_eq!(again.diagnostics, fresh.diagnostics);
        assert_eq!(again.binary, fresh.binary);
    }
}

#[test]
fn non_finite_pixels_are_an_error_naming_how_many_and_where() {
    let rig = small_rig(200, 200, [-60.0, 100.0], 150.0, 0.0, Sense::Ccw);
    let mut img = GrayImage::filled(200, 200, 50.0);
    synth::add_noise(&mut img, 2.0, 1);
    // (u, v) = (3, 0), (7, 2), (199, 199): index v · 200 + u.
    img.data[3] = f32::NAN;
    img.data[2 * 200 + 7] = f32::INFINITY;
    img.data[199 * 200 + 199] = f32::NEG_INFINITY;
    let e = measure(&img, &rig, &MeasureOptions::default()).unwrap_err();
    let text = e.to_string();
    assert!(
        matches!(e, Error::NonFinitePixels { count: 3, .. }),
        "{text}"
    );
    assert!(
        text.contains("3 non-finite") && text.contains("(3, 0), (7, 2), (199, 199)"),
        "{text}"
    );
    // More than five: the first five and an ellipsis.
    for k in 0..40 {
        img.data[1000 + k] = f32::NAN;
    }
    let text = measure(&img, &rig, &MeasureOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        text.contains("43 non-finite")
            && text.contains("(3, 0), (7, 2), (0, 5), (1, 5), (2, 5), …"),
        "{text}"
    );
}

#[test]
fn extreme_finite_pixels_are_refused_and_the_limit_is_measured() {
    let rig = small_rig(200, 200, [-60.0, 100.0], 150.0, 0.0, Sense::Ccw);
    for (value, at) in [(f32::MAX, 5usize), (-1e30, 200 * 10 + 4), (1.01e12, 0)] {
        let mut img = GrayImage::filled(200, 200, 50.0);
        img.data[at] = value;
        let e = measure(&img, &rig, &MeasureOptions::default()).unwrap_err();
        let (u, v) = ((at % 200) as u32, (at / 200) as u32);
        assert!(
            matches!(e, Error::PixelOutOfRange { u: uu, v: vv, .. } if (uu, vv) == (u, v)),
            "{value}: {e}"
        );
    }
    // At the limit, with the widest filter constants allowed, the
    // measurement runs and its numbers stay finite: spikes of ±1e12 and
    // lines of 1e12 on a background of −1e12.
    for (alpha, omega) in [
        (0.05, 1e-4),
        (0.05, 1.0),
        (10.0, 1e-4),
        (10.0, 1.0),
        (0.75, 0.01),
    ] {
        let opts = MeasureOptions {
            alpha,
            omega,
            ..MeasureOptions::default()
        };
        let mut img = GrayImage::filled(200, 200, -1e12);
        synth::draw_line(&mut img, [0.0, 20.0], [199.0, 180.0], 1.0, 2e12);
        for (k, v) in img.data.iter_mut().enumerate() {
            *v = if k % 7 == 0 {
                1e12
            } else {
                v.clamp(-1e12, 1e12)
            };
        }
        let m = measure(&img, &rig, &opts).unwrap();
        let d = &m.summary.detection;
        for x in [d.strength_median, d.strength_sigma, d.hysteresis_high] {
            assert!(x.is_finite(), "α {alpha}, ω {omega}: {d:?}");
        }
        for t in &m.trajectories {
            assert!(t.speed.is_finite() && t.rho_px.is_finite(), "{t:?}");
        }
    }
}

#[test]
fn options_that_would_allocate_absurdly_are_refused() {
    let rig = small_rig(200, 200, [-60.0, 100.0], 150.0, 0.0, Sense::Ccw);
    let img = GrayImage::filled(200, 200, 0.0);
    let cases: [(&str, MeasureOptions); 6] = [
        // 360 / 1e-9 = 3.6e11 profile bins (the 31.7 TB).
        (
            "profile_bin_deg",
            MeasureOptions {
                profile_bin_deg: 1e-9,
                ..MeasureOptions::default()
            },
        ),
        (
            "theta_cell_deg",
            MeasureOptions {
                theta_cell_deg: 1e-6,
                ..MeasureOptions::default()
            },
        ),
        (
            "rho_cell_px",
            MeasureOptions {
                rho_cell_px: 1e-6,
                ..MeasureOptions::default()
            },
        ),
        (
            "max_trajectories",
            MeasureOptions {
                max_trajectories: usize::MAX,
                ..MeasureOptions::default()
            },
        ),
        (
            "min_segment_px",
            MeasureOptions {
                min_segment_px: usize::MAX,
                ..MeasureOptions::default()
            },
        ),
        (
            "alpha",
            MeasureOptions {
                alpha: 1e-300,
                ..MeasureOptions::default()
            },
        ),
    ];
    for (field, opts) in cases {
        let e = opts.validate().unwrap_err();
        assert!(
            matches!(&e, Error::InvalidOption { field: f, .. } if f == field),
            "{field}: {e}"
        );
        assert!(measure(&img, &rig, &opts).is_err());
    }
    // The finest cells each allowed alone, together over this rig's ρ
    // range: r = 150 px, θ_out in [15°, 75°], so ρ spans
    // 150 (cos 15° − cos 75°) = 106.1 px, 2122 cells of 0.05 px, times
    // 36000 θ columns of 0.01°: 7.6e7 cells, over the 2^26 limit.
    let fine = MeasureOptions {
        theta_cell_deg: 0.01,
        rho_cell_px: 0.05,
        ..MeasureOptions::default()
    };
    fine.validate().unwrap();
    let e = measure(&img, &rig, &fine).unwrap_err();
    let text = e.to_string();
    for part in [
        "theta_cell_deg, rho_cell_px",
        "36000 × 2122",
        "disc.vane_radius_m",
        "67108864",
    ] {
        assert!(text.contains(part), "{part:?} missing from {text:?}");
    }
    // Half as fine in ρ fits: 36000 × 1061 = 3.8e7 cells.
    let half = MeasureOptions {
        rho_cell_px: 0.1,
        ..fine
    };
    assert!(measure(&img, &rig, &half).is_ok());
}
