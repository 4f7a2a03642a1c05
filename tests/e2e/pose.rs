//! End-to-end tests of `spreadcam pose` (on the marks `render` writes for
//! a tilted camera) and `spreadcam rig --opencv`.

use std::path::Path;
use std::process::{Command, Output};

use model::camera::{Attitude, Camera};
use model::pose::Pose;
use nalgebra::Point3;

use crate::small_scenario;

fn spreadcam(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_spreadcam"));
    for a in args {
        cmd.arg(a);
    }
    cmd.output().unwrap()
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn pose_from_rendered_markers_is_the_true_camera() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = small_scenario(dir.path(), "tilted-flat.toml", 160, &[]);
    let render = dir.path().join("render");
    ok(&spreadcam(&[&"render", &scenario, &"--out", &render]));
    let markers = render.join("markers.csv");
    let text = std::fs::read_to_string(&markers).unwrap();
    assert!(text.starts_with("x_m,y_m,z_m,u_px,v_px\n"), "{text}");
    assert_eq!(text.lines().count(), 7);

    let rig2 = dir.path().join("rig-posed.toml");
    let report = dir.path().join("pose.json");
    let out = spreadcam(&[
        &"pose",
        &markers,
        &"--rig",
        &render.join("rig.toml"),
        &"--out",
        &rig2,
        &"--report",
        &report,
    ]);
    ok(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("reprojection RMS"), "{stdout}");

    // The scenario's camera: the default one (1 m above (−0.2, −0.4)) tilted
    // 2° about x and rolled 0.5°, built with model's own camera.
    let posed = model::rig::Rig::load(&rig2).unwrap();
    let truth = Camera::new(
        posed.lens(),
        Point3::new(-0.2, -0.4, 1.0),
        Attitude {
            tilt_x_deg: 2.0,
            tilt_y_deg: 0.0,
            roll_deg: 0.5,
        },
    );
    let want = Pose::from_camera_from_disc(&truth.camera_from_world);
    let got = Pose {
        rvec: posed.camera.rvec.unwrap(),
        tvec: posed.camera.tvec.unwrap(),
    };
    assert!((got.rotation().matrix() - want.rotation().matrix()).norm() < 1e-8);
    assert!((got.centre_disc() - Point3::new(-0.2, -0.4, 1.0)).norm() < 1e-8);
    assert!((posed.camera.height_above_ejection_plane_m - 1.0).abs() < 1e-8);
    let c = truth.project(&Point3::origin()).unwrap().0;
    assert!((posed.disc.center_px[0] - c.x).abs() < 1e-6);
    assert!((posed.disc.center_px[1] - c.y).abs() < 1e-6);
    let text = std::fs::read_to_string(&rig2).unwrap();
    assert!(text.starts_with("# spreadcam pose"), "{text}");
    assert!(
        text.contains("# camera pose from 6 marks: reprojection RMS"),
        "{text}"
    );

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert!(json["reprojection_rms_px"].as_f64().unwrap() < 1e-6);
    assert_eq!(json["residuals"].as_array().unwrap().len(), 6);
    // Tilted about x only, so the optical axis leans 2° from the vertical.
    assert!((json["tilt_deg"]["value"].as_f64().unwrap() - 2.0).abs() < 1e-6);
    assert!(json["tilt_deg"]["sd"].is_f64());
}

#[test]
fn bad_points_files_name_the_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let rig = dir.path().join("rig.toml");
    std::fs::write(&rig, model::rig::EXAMPLE_RIG).unwrap();
    let cases = [
        ("x_m,y_m,z_m,u_px\n", "lacks column v_px"),
        ("x_m,y_m,z_m,u_px,v_px\n1,2,3,4,x\n", "line 2, column v_px"),
        (
            "x_m,y_m,z_m,u_px,v_px\n0,0,0,500,500\n0.1,0,0,600,500\n0,0.1,0,500,400\n",
            "at least 4",
        ),
    ];
    for (text, want) in cases {
        let points = dir.path().join("points.csv");
        std::fs::write(&points, text).unwrap();
        let out = spreadcam(&[
            &"pose",
            &points,
            &"--rig",
            &rig,
            &"--out",
            &dir.path().join("o.toml"),
        ]);
        assert_eq!(out.status.code(), Some(1));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(want) && err.contains("points.csv"),
            "{want}: {err}"
        );
        assert!(!dir.path().join("o.toml").exists());
    }
}

const CALIB_YML: &str = include_str!("../data/example-calib.yml");

const DISC_TOML: &str = include_str!("../data/example-disc.toml");

#[test]
fn rig_from_an_opencv_calibration_is_the_example_rig() {
    let dir = tempfile::tempdir().unwrap();
    let (calib, disc) = (dir.path().join("calib.yml"), dir.path().join("disc.toml"));
    std::fs::write(&calib, CALIB_YML).unwrap();
    std::fs::write(&disc, DISC_TOML).unwrap();
    let rig = dir.path().join("rig.toml");
    ok(&spreadcam(&[
        &"rig",
        &"--opencv",
        &calib,
        &"--disc",
        &disc,
        &"--out",
        &rig,
    ]));
    let got = model::rig::Rig::load(&rig).unwrap();
    let mut want = model::rig::Rig::from_toml_str(model::rig::EXAMPLE_RIG).unwrap();
    want.camera.fx_px = "9.4444444444444446e+02".parse::<f64>().unwrap();
    want.camera.fy_px = "9.4444444444444446e+02".parse::<f64>().unwrap();
    assert_eq!(got, want);

    std::fs::write(&calib, CALIB_YML.replace("   cols: 5", "   cols: 4")).unwrap();
    let out = spreadcam(&[
        &"rig",
        &"--opencv",
        &calib,
        &"--disc",
        &disc,
        &"--out",
        &dir.path().join("bad.toml"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("calib.yml") && err.contains("line 16"),
        "{err}"
    );
    assert!(!Path::new(&dir.path().join("bad.toml")).exists());
}
