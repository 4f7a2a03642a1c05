//! End-to-end tests of `spreadcam simulate`.

use std::path::Path;
use std::process::Command;

fn scenario(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name)
}

#[test]
fn simulate_writes_a_physical_truth_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_spreadcam"))
        .arg("simulate")
        .arg(scenario("paper-concave-kcl.toml"))
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(dir.path().join("truth.json")).unwrap();
    let truth: serde_json::Value = serde_json::from_str(&text).unwrap();
    let granules = truth["granules"].as_array().unwrap();
    assert!(granules.len() > 100, "{} granules", granules.len());
    assert_eq!(
        truth["summary"]["count"].as_u64().unwrap() as usize,
        granules.len()
    );
    // The tip moves at ω r = 32.8 m/s; with the slide along the vane the
    // outlet speed must exceed it, and stay well below the frictionless
    // bound ω r √2 = 46.3 m/s.
    for g in granules {
        let speed = g["speed"].as_f64().unwrap();
        assert!((32.8..46.3).contains(&speed), "speed {speed}");
        let (v_r, v_t, v_k) = (
            g["v_r"].as_f64().unwrap(),
            g["v_t"].as_f64().unwrap(),
            g["v_k"].as_f64().unwrap(),
        );
        assert!((speed - (v_r * v_r + v_t * v_t + v_k * v_k).sqrt()).abs() < 1e-9);
        let e = g["ejection_point_m"].as_array().unwrap();
        let r = e[0].as_f64().unwrap().hypot(e[1].as_f64().unwrap());
        assert!((r - 0.391).abs() < 1e-9, "E at radius {r}");
        let theta_vane = g["theta_vane_deg"].as_f64().unwrap();
        assert!((0.0..360.0).contains(&theta_vane));
        assert!(g["vane"].as_u64().unwrap() < 4);
        assert!(
            g["omega_out_deg"].as_f64().unwrap() > 0.0,
            "a concave disc throws upward"
        );
        let d = g["diameter_m"].as_f64().unwrap();
        assert!(d > 0.0 && d < 0.01);
        assert!(g["t_out_s"].as_f64().is_some() && g["theta_out_deg"].as_f64().is_some());
    }
    let mean = truth["summary"]["mean_speed"].as_f64().unwrap();
    let direct = granules
        .iter()
        .map(|g| g["speed"].as_f64().unwrap())
        .sum::<f64>()
        / granules.len() as f64;
    assert!((mean - direct).abs() < 1e-9);
    // The sample standard deviation, n − 1 in the denominator.
    let n = granules.len() as f64;
    let var = granules
        .iter()
        .map(|g| (g["speed"].as_f64().unwrap() - direct).powi(2))
        .sum::<f64>()
        / (n - 1.0);
    let sd = truth["summary"]["sd_speed"].as_f64().unwrap();
    assert!(
        (sd - var.sqrt()).abs() < 1e-9,
        "sd_speed {sd} vs {}",
        var.sqrt()
    );
}

#[test]
fn simulate_is_deterministic() {
    // Same bytes whatever the thread count.
    let run = |threads: &str| {
        let dir = tempfile::tempdir().unwrap();
        let status = Command::new(env!("CARGO_BIN_EXE_spreadcam"))
            .env("RAYON_NUM_THREADS", threads)
            .arg("simulate")
            .arg(scenario("flat-plastic-spheres.toml"))
            .arg("--out")
            .arg(dir.path())
            .status()
            .unwrap();
        assert!(status.success());
        std::fs::read_to_string(dir.path().join("truth.json")).unwrap()
    };
    assert_eq!(run("1"), run("2"));
}

#[test]
fn bad_scenario_fails_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(scenario("paper-concave-kcl.toml"))
        .unwrap()
        .replace("speed_rpm = 800.0", "speed_rpm = -800.0");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_spreadcam"))
        .arg("simulate")
        .arg(&bad)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("disc.speed_rpm"), "stderr: {stderr}");
    assert!(!dir.path().join("out").join("truth.json").exists());

    let unknown = dir.path().join("unknown.toml");
    std::fs::write(
        &unknown,
        std::fs::read_to_string(scenario("paper-concave-kcl.toml"))
            .unwrap()
            .replace("[feed]", "[feed]\nrate_kg_per_h = 3.0"),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_spreadcam"))
        .args(["simulate"])
        .arg(&unknown)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("rate_kg_per_h"));
}
