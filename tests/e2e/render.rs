//! End-to-end tests of `spreadcam render`.

use std::path::{Path, PathBuf};

use crate::small_scenario;
use std::process::Command;

fn render(scenario: &Path, out: &Path, images: usize) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_spreadcam"))
        .arg("render")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .arg("--images")
        .arg(images.to_string())
        .output()
        .unwrap()
}

#[test]
fn render_writes_images_rig_and_truth() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = small_scenario(dir.path(), "paper-concave-kcl.toml", 160, &[]);
    let out_dir = dir.path().join("out");
    let out = render(&scenario, &out_dir, 2);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in [
        "exposure-000.png",
        "exposure-001.png",
        "rig.toml",
        "truth.json",
    ] {
        assert!(out_dir.join(name).is_file(), "{name} missing");
    }
    let png = std::fs::read(out_dir.join("exposure-000.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // IHDR: width and height 160, bit depth 8, grayscale.
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 160);
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 160);
    assert_eq!((png[24], png[25]), (8, 0));
    assert_ne!(
        png,
        std::fs::read(out_dir.join("exposure-001.png")).unwrap()
    );

    let rig = model::rig::Rig::load(&out_dir.join("rig.toml")).unwrap();
    assert_eq!((rig.image.width_px, rig.image.height_px), (160, 160));
    assert!((rig.disc.speed_rpm - 800.0).abs() < 1e-12);
    assert!((rig.camera.focal_length_m / rig.camera.pixel_pitch_m - rig.camera.fx_px).abs() < 1e-9);

    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("truth.json")).unwrap())
            .unwrap();
    let exposures = truth["exposures"].as_array().unwrap();
    assert_eq!(exposures.len(), 2);
    for (i, e) in exposures.iter().enumerate() {
        assert_eq!(e["index"].as_u64().unwrap() as usize, i);
        let granules = e["granules"].as_array().unwrap();
        assert!(!granules.is_empty());
        let streaks: Vec<_> = granules.iter().filter_map(|g| g.get("streak")).collect();
        assert!(!streaks.is_empty());
        for s in streaks {
            for key in ["start_px", "end_px"] {
                let p = s[key].as_array().unwrap();
                let (u, v) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
                assert!(
                    (-0.5..=159.5).contains(&u) && (-0.5..=159.5).contains(&v),
                    "{key} {u},{v}"
                );
            }
            assert!(s["reaches_ejection_point"].is_boolean());
        }
        assert!(granules[0]["theta_out_deg"].is_f64());
    }
}

#[test]
fn rope_scenario_writes_ropes() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = small_scenario(dir.path(), "rope-concave.toml", 128, &[]);
    let out_dir = dir.path().join("out");
    let out = render(&scenario, &out_dir, 1);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("truth.json")).unwrap())
            .unwrap();
    let ropes = truth["exposures"][0]["ropes"].as_array().unwrap();
    assert!(ropes.len() >= 2);
    for r in ropes {
        assert!(r["omega_out_deg"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn bad_camera_field_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = small_scenario(
        dir.path(),
        "paper-concave-kcl.toml",
        64,
        &[("height_m", (-1.0).into())],
    );
    let out_dir = dir.path().join("out");
    let out = render(&scenario, &out_dir, 1);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("camera.height_m") && err.contains("-1"),
        "stderr: {err}"
    );
    assert!(!out_dir.join("exposure-000.png").exists());
    let scenario = small_scenario(
        dir.path(),
        "paper-concave-kcl.toml",
        64,
        &[("bogus_px", 3.into())],
    );
    let out = render(&scenario, &out_dir, 1);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bogus_px"));
}

#[test]
fn rendered_and_simulated_granules_match_by_index() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = small_scenario(dir.path(), "flat-plastic-spheres.toml", 96, &[]);
    let render_dir = dir.path().join("render");
    let out = render(&scenario, &render_dir, 1);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let sim_dir = dir.path().join("sim");
    let out = Command::new(env!("CARGO_BIN_EXE_spreadcam"))
        .arg("simulate")
        .arg(&scenario)
        .arg("--out")
        .arg(&sim_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read = |p: PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let rendered = read(render_dir.join("truth.json"));
    let simulated = read(sim_dir.join("truth.json"));
    let rendered = rendered["exposures"][0]["granules"].as_array().unwrap();
    let simulated = simulated["granules"].as_array().unwrap();
    // Exposure 0 shows the scenario seed's granules over the same window.
    assert_eq!(rendered.len(), simulated.len());
    assert!(rendered.iter().any(|g| g.get("streak").is_some()));
    for g in rendered {
        let mut g = g.as_object().unwrap().clone();
        g.remove("streak");
        let twin = simulated
            .iter()
            .find(|t| t["index"] == g["index"])
            .unwrap_or_else(|| panic!("no simulated granule {}", g["index"]));
        let twin = twin.as_object().unwrap();
        assert_eq!(twin.len(), 14, "{twin:?}");
        assert_eq!(&g, twin);
    }
}

#[test]
fn a_camera_that_cannot_see_the_disc_centre_names_camera_fields() {
    // 16 × 16 pixels of 9 µm (a 1.6° field of view) at the default pose: the
    // disc centre would image hundreds of pixels outside the frame.
    let dir = tempfile::tempdir().unwrap();
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join("paper-concave-kcl.toml");
    let mut table: toml::Table = std::fs::read_to_string(path).unwrap().parse().unwrap();
    let cam = table
        .entry("camera")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .unwrap();
    cam.insert("width_px".into(), 16.into());
    cam.insert("height_px".into(), 16.into());
    cam.insert("pixel_pitch_m".into(), 9e-6.into());
    let scenario = dir.path().join("tiny.toml");
    std::fs::write(&scenario, toml::to_string(&table).unwrap()).unwrap();
    let out_dir = dir.path().join("out");
    let out = render(&scenario, &out_dir, 1);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("camera.offset_x_m, camera.offset_y_m:"),
        "stderr: {err}"
    );
    assert!(!out_dir.join("exposure-000.png").exists());
}

#[test]
fn rig_pose_exact_writes_the_camera_pose() {
    let dir = tempfile::tempdir().unwrap();
    let tilt = [
        ("tilt_x_deg", toml::Value::Float(2.0)),
        ("roll_deg", toml::Value::Float(3.0)),
    ];
    let scenario = small_scenario(dir.path(), "paper-concave-kcl.toml", 160, &tilt);
    let rig_of = |pose: &str| {
        let out_dir = dir.path().join(pose);
        let out = Command::new(env!("CARGO_BIN_EXE_spreadcam"))
            .args(["render", "--rig-pose", pose, "--out"])
            .arg(&out_dir)
            .arg(&scenario)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        model::rig::Rig::load(&out_dir.join("rig.toml")).unwrap()
    };
    let (nominal, exact) = (rig_of("nominal"), rig_of("exact"));
    assert!(nominal.pose().is_none());
    let pose = exact.pose().expect("an exact rig states the pose");
    // The optical axis is 2° about camera x off straight down (roll about
    // the axis itself does not move it): cos⁻¹(−axis.z) = 2°.
    let off = (-pose.optical_axis_disc().z).acos().to_degrees();
    assert!((off - 2.0).abs() < 1e-9, "{off}");
    // Same centre and height as the nominal rig, which states them as seen.
    assert!((exact.disc.center_px[0] - nominal.disc.center_px[0]).abs() < 1e-9);
    assert!(
        (exact.camera.height_above_ejection_plane_m - nominal.camera.height_above_ejection_plane_m)
            .abs()
            < 1e-12
    );
    let bad = Command::new(env!("CARGO_BIN_EXE_spreadcam"))
        .args(["render", "--rig-pose", "tilted", "--out"])
        .arg(dir.path().join("bad"))
        .arg(&scenario)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
}
