//! Tests of whole exposures, on small images of the paper's concave case.

use super::*;
use crate::scenario::optics::{BackgroundKind, CameraConfig};

/// The paper's concave KCl case seen by a 200 × 200 px camera with the
/// same field of view (pixels five times larger).
fn small_scenario() -> Scenario {
    let mut s =
        Scenario::from_toml_str(include_str!("../../../scenarios/paper-concave-kcl.toml")).unwrap();
    s.camera = CameraConfig {
        width_px: 200,
        height_px: 200,
        pixel_pitch_m: 9e-6 * 1008.0 / 200.0,
        ..s.camera.clone()
    };
    s
}

fn render_with_threads(s: &Scenario, threads: usize) -> Vec<u8> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| render_exposure(s, 1).unwrap().png_bytes().unwrap())
}

#[test]
fn same_bytes_whatever_the_thread_count() {
    for kind in [BackgroundKind::DarkPlastic, BackgroundKind::Land] {
        let mut s = small_scenario();
        s.background.kind = kind;
        let one = render_with_threads(&s, 1);
        let two = render_with_threads(&s, 2);
        assert!(one == two, "{kind:?}: 1 and 2 threads differ");
    }
}

#[test]
fn exposures_differ_and_repeat() {
    let s = small_scenario();
    let a = render_exposure(&s, 0).unwrap();
    let b = render_exposure(&s, 1).unwrap();
    let a2 = render_exposure(&s, 0).unwrap();
    assert_eq!(a.png_bytes().unwrap(), a2.png_bytes().unwrap());
    assert_ne!(a.png_bytes().unwrap(), b.png_bytes().unwrap());
    assert_ne!(a.truth.granules.len(), 0);
    assert_ne!(a.truth.granules[0].truth, b.truth.granules[0].truth);
}

#[test]
fn streak_truth_matches_independent_projection() {
    let s = small_scenario();
    let cam = camera_for(&s);
    let r = render_exposure(&s, 0).unwrap();
    let t0 = s.exposure.start();
    let t1 = s.exposure.end();
    let mut with_e = 0;
    for g in &r.truth.granules {
        let Some(st) = g.streak else { continue };
        let e = Point3::from(nalgebra::Vector3::from(g.truth.ejection_point_m));
        if st.reaches_ejection_point {
            // The streak starts at the image of E, and the granule left
            // during the exposure.
            let q = cam.project(&e).unwrap().0;
            assert!((q.x - st.start_px[0]).abs() < 1e-6 && (q.y - st.start_px[1]).abs() < 1e-6);
            assert!(g.truth.t_out_s >= t0 && g.truth.t_out_s <= t1);
            with_e += 1;
        } else {
            assert!(g.truth.t_out_s < t0 || !cam.project(&e).is_some_and(|q| cam.lens.contains(q)));
        }
        for p in [st.start_px, st.end_px] {
            assert!(cam.lens.contains(RawPixel(Point2::new(p[0], p[1]))));
        }
    }
    assert!(with_e > 5, "only {with_e} streaks start at E");
}

#[test]
fn bit_depths_give_the_right_image_types() {
    let mut s = small_scenario();
    s.sensor.bit_depth = 12;
    let img = render_exposure(&s, 0).unwrap().image;
    let DynamicImage::ImageLuma16(buf) = img else {
        panic!("12-bit must be Luma16")
    };
    // 12-bit values are stored scaled by 16.
    assert!(buf.pixels().all(|p| p.0[0] % 16 == 0));
    s.sensor.bit_depth = 8;
    assert!(matches!(
        render_exposure(&s, 0).unwrap().image,
        DynamicImage::ImageLuma8(_)
    ));
}

#[test]
fn rig_parses_and_states_the_scenario() {
    let s = small_scenario();
    let rig = rig_for(&s).unwrap();
    let again = Rig::from_toml_str(&rig.to_toml_string()).unwrap();
    assert_eq!(rig, again);
    assert_eq!(rig.image.width_px, 200);
    assert!((rig.disc.cone_angle_deg - 10.7).abs() < 1e-12);
    assert!((rig.disc.vane_pitch_deg - (-0.024f64 / 0.391).asin().to_degrees()).abs() < 1e-9);
    let c = camera_for(&s).project(&Point3::origin()).unwrap().0;
    assert_eq!(rig.disc.center_px, [c.x, c.y]);
}

#[test]
fn tilted_camera_rig_states_the_nominal_belief() {
    let s = small_scenario();
    let mut tilted = s.clone();
    tilted.camera.tilt_x_deg = 3.0;
    tilted.camera.roll_deg = 1.0;
    let (a, b) = (rig_for(&s).unwrap(), rig_for(&tilted).unwrap());
    // Same intrinsics, distortion and height: a user measures these, not
    // the tilt; only the disc centre, seen in the image, moves.
    assert_eq!(a.camera, b.camera);
    assert_eq!(a.disc.cone_angle_deg, b.disc.cone_angle_deg);
    let c = camera_for(&tilted).project(&Point3::origin()).unwrap().0;
    assert_eq!(b.disc.center_px, [c.x, c.y]);
    assert!((a.disc.center_px[1] - b.disc.center_px[1]).abs() > 1.0);
}

#[test]
fn drawn_vanes_carry_the_simulated_granules() {
    // The vane surface the renderer sweeps (line p·t = r_p at angle β(t),
    // height (ℓ − ℓ_tip) tan Ω) must hold every granule while it slides.
    // A clockwise disc is drawn in the mirrored (y → −y) model frame.
    for sense in [model::frame::Sense::Ccw, model::frame::Sense::Cw] {
        let mut s = small_scenario();
        s.disc.sense = sense;
        let m = sense.sign();
        let sim = physics::simulate(&s, TimeWindow::exposure(&s)).unwrap();
        let geom = s.vane_geometry();
        let rp = geom.offset_m();
        let ell_tip = (geom.vane_radius_m.powi(2) - rp * rp).sqrt();
        let mut checked = 0;
        for g in sim.granules.iter().take(100) {
            for k in 0..5 {
                let t = g.t_pickup_s + (g.t_out_s - g.t_pickup_s) * (k as f64 + 0.5) / 5.0;
                let p = g.position_at(t).unwrap();
                let (px, py) = (p.x, m * p.y);
                let beta = m * physics::vane_angle_rad(&s, g.vane, t);
                let (sb, cb) = beta.sin_cos();
                let across = -px * sb + py * cb;
                let ell = px * cb + py * sb;
                assert!(
                    (across - rp).abs() < 1e-9,
                    "{sense:?}: off the vane line by {}",
                    across - rp
                );
                assert!((p.z - (ell - ell_tip) * geom.cone_rad.tan()).abs() < 1e-9);
                checked += 1;
            }
        }
        assert!(checked > 100);
    }
}

#[test]
fn rope_axis_records_its_set_brightness() {
    // A noiseless 16-bit sensor (gain 1 e⁻/DN) in a dark room: the brightest
    // pixel of the ropes is `brightness × full well`, to the sampling of the
    // Gaussian cross-section at pixel centres.
    let mut s =
        Scenario::from_toml_str(include_str!("../../../scenarios/rope-concave.toml")).unwrap();
    s.camera = CameraConfig {
        width_px: 252,
        height_px: 254,
        pixel_pitch_m: 36e-6,
        psf_sigma_px: 0.5,
        ..s.camera.clone()
    };
    s.lighting.ambient = crate::scenario::optics::Ambient::None;
    s.lighting.spot_azimuths_deg.clear();
    s.lighting.haze = 0.0;
    s.background.disc_e_per_s = 0.0;
    s.sensor = crate::scenario::optics::SensorConfig {
        bit_depth: 16,
        gain_e_per_dn: Some(1.0),
        read_noise_e: 0.0,
        dark_offset_e: 0.0,
        vignetting: 0.0,
        shot_noise: false,
        ..s.sensor.clone()
    };
    let r = render_exposure(&s, 0).unwrap();
    let DynamicImage::ImageLuma16(img) = r.image else {
        panic!("16-bit is Luma16")
    };
    let peak = img.pixels().map(|p| p.0[0]).max().unwrap() as f64;
    let want = s.rope.as_ref().unwrap().brightness * s.sensor.full_well_e;
    assert!((peak / want - 1.0).abs() < 0.05, "peak {peak} vs {want}");
    assert_eq!(
        r.truth.ropes.len(),
        s.rope.as_ref().unwrap().theta_vane_deg.len()
    );
}

/// The seeds of earlier releases, written out: `model::seed` must give the
/// same streams, or every rendered image would change.
#[test]
fn seeds_are_the_splitmix_derivations_of_earlier_releases() {
    fn finalise(mut z: u64) -> u64 {
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    let derive = |seed: u64, salt: u64| {
        finalise(
            seed ^ salt
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(0x6A09_E667_F3BC_C909),
        )
    };
    let row = |seed: u64, row: u64| finalise(seed ^ row.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    for seed in [0, 1, 7, 0xDEAD_BEEF, u64::MAX] {
        for salt in [0, 1, 2, 0x5E45, 0xBAC6, 0x4A2E, 1017, u64::MAX] {
            assert_eq!(model::seed::derive_seed(seed, salt), derive(seed, salt));
            assert_eq!(model::seed::stream_seed(seed, salt), row(seed, salt));
        }
    }
}

/// The truth of a rendered granule is the simulated granule's record, field
/// for field, plus its streak.
#[test]
fn rendered_granules_carry_the_simulated_records() {
    let s = small_scenario();
    let r = render_exposure(&s, 0).unwrap();
    let sim = physics::simulate(&s, TimeWindow::exposure(&s)).unwrap();
    let simulated = crate::truth::SimulationTruth::new("x".into(), &sim);
    assert_eq!(r.truth.granules.len(), simulated.granules.len());
    assert!(r.truth.granules.iter().any(|g| g.streak.is_some()));
    for g in &r.truth.granules {
        let twin = simulated
            .granules
            .iter()
            .find(|t| t.index == g.index)
            .expect("a simulated granule with the same index");
        assert_eq!(twin.truth, g.truth);
        assert_eq!(twin.t_pickup_s, g.t_pickup_s);
        assert_eq!(twin.reflectance, g.reflectance);
        assert!(twin.streak.is_none());
    }
}

/// A 16 × 16 camera with the paper's field of view (pixels 63 times
/// larger) is a valid scenario and renders.
#[test]
fn sixteen_pixel_camera_with_the_field_of_view_renders() {
    let mut s = small_scenario();
    s.camera.width_px = 16;
    s.camera.height_px = 16;
    s.camera.pixel_pitch_m = 9e-6 * 1008.0 / 16.0;
    s.validate().unwrap();
    let r = render_exposure(&s, 0).unwrap();
    assert_eq!((r.image.width(), r.image.height()), (16, 16));
    assert_eq!(rig_for(&s).unwrap().image.width_px, 16);
}

#[test]
fn a_field_gives_rendered_granules_their_landing() {
    // The render's records are simulate's: with a [field] each carries the
    // landing of the same granule simulated alone, without one none does.
    let mut s = small_scenario();
    s.camera.width_px = 16;
    s.camera.height_px = 16;
    s.camera.pixel_pitch_m = 9e-6 * 1008.0 / 16.0;
    let plain = render_exposure(&s, 0).unwrap();
    assert!(plain.truth.granules.iter().all(|g| g.landing_m.is_none()));
    s.field = Some(model::field::Field::default());
    let r = render_exposure(&s, 0).unwrap();
    let sim = crate::physics::simulate(&s, crate::physics::TimeWindow::exposure(&s)).unwrap();
    assert_eq!(r.truth.granules.len(), sim.granules.len());
    assert!(!sim.granules.is_empty());
    for (rec, g) in r.truth.granules.iter().zip(&sim.granules) {
        let l = g.landing.unwrap();
        assert_eq!(rec.landing_m, Some([l.point.x, l.point.y]));
        assert_eq!(rec.t_land_s, Some(g.t_out_s + l.t_s));
    }
}

#[test]
fn a_start_spread_opens_each_exposure_at_its_own_time() {
    // Without a spread every exposure opens at start_s; with one, each at
    // its own time in [start_s, start_s + spread), the same on every call,
    // spread over the interval (16 exposures: both halves hit), and the
    // rendered truth states the time the physics used.
    let mut s = small_scenario();
    for k in 0..4 {
        assert_eq!(scenario_for_exposure(&s, k).exposure.start_s, 0.0);
    }
    s.exposure.start_spread_ms = 18.75;
    let starts: Vec<f64> = (0..16)
        .map(|k| scenario_for_exposure(&s, k).exposure.start_s)
        .collect();
    assert!(
        starts.iter().all(|t| (0.0..0.01875).contains(t)),
        "{starts:?}"
    );
    assert!(starts.iter().any(|t| *t < 0.009) && starts.iter().any(|t| *t > 0.0097));
    assert_eq!(starts[3], scenario_for_exposure(&s, 3).exposure.start_s);
    // The seed and everything but the opening time are those without it.
    let mut plain = s.clone();
    plain.exposure.start_spread_ms = 0.0;
    let (a, b) = (
        scenario_for_exposure(&s, 2),
        scenario_for_exposure(&plain, 2),
    );
    assert_eq!(a.seed, b.seed);
    let x = render_exposure(&s, 2).unwrap();
    assert_eq!(x.truth.t0_s, starts[2]);
    assert!(
        x.truth
            .granules
            .iter()
            .filter(|g| g.streak.is_some())
            .all(|g| g.truth.t_out_s < starts[2] + 0.035)
    );
    let err = Scenario::from_toml_str(
        &include_str!("../../../scenarios/paper-concave-kcl.toml").replace(
            "duration_ms = 35.0",
            "duration_ms = 35.0\nstart_spread_ms = -1.0",
        ),
    )
    .and_then(|s| s.validate())
    .unwrap_err()
    .to_string();
    assert!(err.contains("exposure.start_spread_ms"), "{err}");
}

#[test]
fn a_reference_frame_is_the_scene_without_flow_or_dust() {
    let mut s = small_scenario();
    s.lighting.haze = 0.5;
    let mean = |e: &RenderedExposure| {
        let v = e.image.to_luma32f();
        v.as_raw().iter().map(|&x| x as f64).sum::<f64>() / v.as_raw().len() as f64
    };
    let r0 = render_reference(&s, 0).unwrap();
    let r1 = render_reference(&s, 1).unwrap();
    assert!(r0.truth.granules.is_empty());
    // Frame k repeats; frames differ by their own noise.
    assert_eq!(
        render_reference(&s, 0).unwrap().png_bytes().unwrap(),
        r0.png_bytes().unwrap()
    );
    assert_ne!(r0.png_bytes().unwrap(), r1.png_bytes().unwrap());
    // The scene rendered without granules and without haze, whatever the
    // noise; the dust would brighten it.
    let mut clear = s.clone();
    clear.lighting.haze = 0.0;
    let (still, dusty) = (
        mean(&render_granules(&clear, 0, &[])),
        mean(&render_granules(&s, 0, &[])),
    );
    for r in [&r0, &r1] {
        assert!(
            (mean(r) - still).abs() < 1e-3 * still,
            "{} {still}",
            mean(r)
        );
    }
    assert!(dusty > still * 1.01, "{dusty} {still}");
}
