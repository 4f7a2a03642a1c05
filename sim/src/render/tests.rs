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
fn tmp_count_samples() {
    let s =
        Scenario::from_toml_str(include_str!("../../../scenarios/paper-concave-kcl.toml")).unwrap();
    let sim = crate::physics::simulate_count(&s, TimeWindow::exposure(&s), 2000).unwrap();
    let cam = camera_for(&s);
    let lights = Lights::from_config(&s.lighting);
    let mut n = 0;
    let mut keys = std::collections::BTreeSet::new();
    let t = std::time::Instant::now();
    for g in &sim.granules {
        let sp = splat_granule(&cam, &lights, g, 0.0, 0.035, 0.6, 944.4);
        n += sp.samples.len();
        keys.insert(sp.footprint.layer);
    }
    eprintln!(
        "granules {} samples {n} keys {:?} time {:?}",
        sim.granules.len(),
        keys,
        t.elapsed()
    );
}
