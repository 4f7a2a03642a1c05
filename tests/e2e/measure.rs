//! End-to-end tests of `spreadcam measure`.

use std::path::Path;
use std::process::{Command, Output};

/// A 400 × 400 rig with the disc centre left of the image, vane radius
/// 150 px, no distortion.
const RIG: &str = r#"
[image]
width_px = 400
height_px = 400

[camera]
fx_px = 944.44
fy_px = 944.44
cx_px = 200.0
cy_px = 200.0
dist = [0.0, 0.0, 0.0, 0.0, 0.0]
pixel_pitch_m = 9e-6
focal_length_m = 8.5e-3
height_above_ejection_plane_m = 1.0

[disc]
center_px = [-60.0, 200.0]
speed_rpm = 800.0
sense = "ccw"
vane_radius_m = 0.158824
vane_pitch_deg = -3.5
cone_angle_deg = 10.7
"#;

fn run(image: &Path, rig: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spreadcam"))
        .arg("measure")
        .arg(image)
        .arg("--rig")
        .arg(rig)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// Writes the rig and a streak image (3 streaks) into `dir`.
fn setup(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let rig = dir.join("rig.toml");
    std::fs::write(&rig, RIG).unwrap();
    let mut img = pipeline::GrayImage::filled(400, 400, 200.0);
    let center = [-60.0, 200.0];
    let r = 0.158824 * 944.44;
    for (vane, th_o) in [(-25.0f64, 35.0f64), (0.0, 50.0), (20.0, 30.0)] {
        let (vane, th_o) = (vane.to_radians(), th_o.to_radians());
        let (theta_t, rho) = (vane - th_o, r * th_o.cos());
        let (s, c) = theta_t.sin_cos();
        let at = |l: f64| [center[0] + rho * c - l * s, center[1] - (rho * s + l * c)];
        let l0 = r * th_o.sin() + 5.0;
        pipeline::synth::draw_line(&mut img, at(l0), at(l0 + 450.0), 1.0, 400.0);
    }
    pipeline::synth::add_noise(&mut img, 10.0, 4);
    let image = dir.join("exposure.png");
    std::fs::write(&image, pipeline::encode_png16(&img).unwrap()).unwrap();
    (image, rig)
}

#[test]
fn measure_writes_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let (image, rig) = setup(dir.path());
    let out = dir.path().join("out");
    for extra in [&[][..], &["--no-refine"][..]] {
        let o = run(&image, &rig, &out, extra);
        assert!(
            o.status.success(),
            "stderr: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        for f in [
            "trajectories.csv",
            "summary.json",
            "overlay.png",
            "binary.png",
            "velocity.svg",
            "flow.csv",
        ] {
            assert!(out.join(f).is_file(), "{f} missing");
        }
        let csv = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
        let header = csv.lines().next().unwrap();
        for col in [
            "theta_vane_deg",
            "theta_out_im_deg",
            "theta_out_deg",
            "omega_out_deg",
            "v_r",
            "v_t",
            "v_k",
            "speed",
            "rho_px",
            "theta_t_deg",
            "pixels",
            "start_u_px",
            "end_v_px",
        ] {
            assert!(
                header.split(',').any(|c| c == col),
                "column {col} missing from {header}"
            );
        }
        assert_eq!(csv.lines().count(), 4, "{csv}");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["count"], 3);
        assert!(summary["speed"]["mean"].as_f64().unwrap() > 0.0);
        assert!(summary["timings_ms"]["total_ms"].as_f64().is_some());
    }
}

#[test]
fn bad_inputs_fail_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let (image, rig) = setup(dir.path());
    let out = dir.path().join("out");
    // Corrupt image.
    let bad = dir.path().join("bad.png");
    std::fs::write(&bad, b"\x89PNG\r\n\x1a\ngarbage").unwrap();
    let o = run(&bad, &rig, &out, &[]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.png"), "{err}");
    // Missing image.
    let o = run(&dir.path().join("nope.png"), &rig, &out, &[]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope.png"));
    // Size mismatch.
    let small = dir.path().join("small.png");
    std::fs::write(
        &small,
        pipeline::encode_png16(&pipeline::GrayImage::filled(300, 400, 9.0)).unwrap(),
    )
    .unwrap();
    let o = run(&small, &rig, &out, &[]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("300 × 400") && err.contains("400 × 400"),
        "{err}"
    );
    // Bad rig field.
    let bad_rig = dir.path().join("bad.toml");
    std::fs::write(
        &bad_rig,
        RIG.replace("speed_rpm = 800.0", "speed_rpm = -3.0"),
    )
    .unwrap();
    let o = run(&image, &bad_rig, &out, &[]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("disc.speed_rpm") && err.contains("-3"),
        "{err}"
    );
    assert!(
        !out.join("trajectories.csv").exists(),
        "no output on failure"
    );
}

#[test]
fn blank_image_is_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let (_, rig) = setup(dir.path());
    let blank = dir.path().join("blank.png");
    std::fs::write(
        &blank,
        pipeline::encode_png16(&pipeline::GrayImage::filled(400, 400, 1000.0)).unwrap(),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = run(&blank, &rig, &out, &[]);
    assert!(
        o.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let csv = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1, "header only: {csv}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["count"], 0);
    let diags = summary["diagnostics"].as_array().unwrap();
    assert!(
        diags
            .iter()
            .any(|d| d.as_str().unwrap().contains("no trajectory")),
        "{diags:?}"
    );
}

/// The quality columns: three isolated streaks are `ok`, share no strip
/// (`overlap` 0) and have a small, positive θ_out sd; `--all` keeps the
/// same rows (nothing is ambiguous) and the summary counts no ambiguous
/// line.
#[test]
fn quality_columns_and_all() {
    let dir = tempfile::tempdir().unwrap();
    let (image, rig) = setup(dir.path());
    for (extra, name) in [(&[][..], "out"), (&["--all"][..], "out-all")] {
        let out = dir.path().join(name);
        let o = run(&image, &rig, &out, extra);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let csv = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |c: &str| header.iter().position(|h| *h == c).unwrap();
        let (sd, overlap, quality) = (col("theta_out_sd_deg"), col("overlap"), col("quality"));
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len(), 3, "{csv}");
        for r in &rows {
            let s: f64 = r[sd].parse().unwrap();
            assert!(s > 0.0 && s < 0.05, "sd {s}");
            assert_eq!((r[overlap], r[quality]), ("0", "ok"), "{csv}");
        }
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(
            (summary["count"].as_u64(), summary["ambiguous"].as_u64()),
            (Some(3), Some(0))
        );
    }
}
