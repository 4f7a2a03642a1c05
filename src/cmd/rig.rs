//! `spreadcam rig --opencv calib.yml --disc DISC.toml --out RIG.toml`: a rig
//! file from a real calibration, used unchanged: the image size, camera
//! matrix and distortion from an OpenCV `cv::FileStorage` file (YAML or
//! JSON, [`opencv`]), everything else from a small TOML the user writes:
//!
//! ```toml
//! [camera]
//! pixel_pitch_m = 9e-6
//! focal_length_m = 8.5e-3
//! height_above_ejection_plane_m = 1.0   # or a pose: rvec = [...], tvec = [...]
//!
//! [disc]
//! center_px = [503.5, 130.2]            # not with a pose: it follows from it
//! speed_rpm = 800.0
//! sense = "ccw"
//! vane_radius_m = 0.391
//! vane_pitch_deg = -3.518
//! cone_angle_deg = 10.7
//!
//! [measurement]                          # optional, as in a rig
//! ```
//!
//! With a pose (`rvec` and `tvec`, as `spreadcam pose` or OpenCV's
//! `solvePnP` give them), `disc.center_px` and the height are derived from
//! it (`cmd::pose::set_pose`) and must not be given. The rig is validated.

pub mod opencv;

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use model::frame::Sense;
use model::pose::Pose;
use model::rig::{CameraSection, DiscSection, ImageSection, MeasurementSection, Rig};
use serde::Deserialize;

/// The user's TOML beside the calibration.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DiscFile {
    camera: CameraInput,
    disc: DiscInput,
    #[serde(default)]
    measurement: MeasurementSection,
}

/// `[camera]`: what a calibration file does not hold.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraInput {
    pixel_pitch_m: f64,
    focal_length_m: f64,
    height_above_ejection_plane_m: Option<f64>,
    rvec: Option<[f64; 3]>,
    tvec: Option<[f64; 3]>,
}

/// `[disc]`: a rig's, with the centre optional (it follows from a pose).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DiscInput {
    center_px: Option<[f64; 2]>,
    speed_rpm: f64,
    sense: Sense,
    vane_radius_m: f64,
    vane_pitch_deg: f64,
    cone_angle_deg: f64,
}

pub fn run(calib: &Path, disc: &Path, out: &Path) -> Result<ExitCode> {
    let text =
        std::fs::read_to_string(calib).with_context(|| format!("reading {}", calib.display()))?;
    let cal = opencv::parse(&text).with_context(|| calib.display().to_string())?;
    let text =
        std::fs::read_to_string(disc).with_context(|| format!("reading {}", disc.display()))?;
    let input: DiscFile = toml::from_str(&text).with_context(|| disc.display().to_string())?;
    let rig = rig_from(&cal, &input).with_context(|| disc.display().to_string())?;
    let file = format!(
        "# spreadcam rig --opencv {} --disc {}\n\n{}",
        calib.display(),
        disc.display(),
        rig.to_toml_string()
    );
    Rig::from_toml_str(&file).context("the rig written")?;
    model::io::write_atomic(out, file.as_bytes())?;
    println!(
        "{} × {} px, fx {:.3} px, fy {:.3} px, dist {:?} → {}",
        cal.width_px,
        cal.height_px,
        cal.fx_px,
        cal.fy_px,
        cal.dist,
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The rig of a calibration and the user's TOML, validated.
fn rig_from(cal: &opencv::Calibration, input: &DiscFile) -> Result<Rig> {
    let c = &input.camera;
    let d = &input.disc;
    let pose = match (c.rvec, c.tvec) {
        (Some(rvec), Some(tvec)) => Some(Pose { rvec, tvec }),
        (None, None) => None,
        _ => bail!("camera.rvec and camera.tvec: give both (a pose) or neither"),
    };
    let (center_px, height) = match (pose, d.center_px, c.height_above_ejection_plane_m) {
        // Placeholders, replaced by what the pose implies below.
        (Some(_), None, None) => ([cal.cx_px, cal.cy_px], 1.0),
        (Some(_), _, _) => bail!(
            "disc.center_px and camera.height_above_ejection_plane_m follow from \
             camera.rvec/tvec: leave them out when a pose is given"
        ),
        (None, Some(centre), Some(h)) => (centre, h),
        (None, None, _) => bail!("disc.center_px is missing (or give camera.rvec/tvec)"),
        (None, _, None) => {
            bail!("camera.height_above_ejection_plane_m is missing (or give camera.rvec/tvec)")
        }
    };
    let mut rig = Rig {
        image: ImageSection {
            width_px: cal.width_px,
            height_px: cal.height_px,
        },
        camera: CameraSection {
            fx_px: cal.fx_px,
            fy_px: cal.fy_px,
            cx_px: cal.cx_px,
            cy_px: cal.cy_px,
            dist: cal.dist,
            pixel_pitch_m: c.pixel_pitch_m,
            focal_length_m: c.focal_length_m,
            height_above_ejection_plane_m: height,
            rvec: None,
            tvec: None,
        },
        disc: DiscSection {
            center_px,
            speed_rpm: d.speed_rpm,
            sense: d.sense,
            vane_radius_m: d.vane_radius_m,
            vane_pitch_deg: d.vane_pitch_deg,
            cone_angle_deg: d.cone_angle_deg,
        },
        measurement: input.measurement,
    };
    match pose {
        Some(p) => super::pose::set_pose(&mut rig, &p)?,
        None => rig.validate()?,
    }
    Ok(rig)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DISC: &str = r#"
[camera]
pixel_pitch_m = 9e-6
focal_length_m = 8.5e-3
height_above_ejection_plane_m = 1.0

[disc]
center_px = [503.5, 130.0]
speed_rpm = 800.0
sense = "ccw"
vane_radius_m = 0.391
vane_pitch_deg = -3.518
cone_angle_deg = 10.7
"#;

    fn rig(calib: &str, disc: &str) -> Result<Rig> {
        let cal = opencv::parse(calib)?;
        rig_from(&cal, &toml::from_str(disc)?)
    }

    #[test]
    fn a_calibration_and_a_disc_make_the_rig() {
        let r = rig(opencv::tests::SAMPLE_YAML, DISC).unwrap();
        assert_eq!((r.image.width_px, r.image.height_px), (1008, 1018));
        assert_eq!(
            r.camera.fx_px,
            "9.4444444444444446e+02".parse::<f64>().unwrap()
        );
        assert_eq!(r.camera.fy_px, 944.5);
        assert_eq!(r.camera.dist, [-0.08, 0.01, 1.2e-4, -3e-5, 2e-3]);
        assert_eq!(r.disc.center_px, [503.5, 130.0]);
        assert_eq!(r.camera.height_above_ejection_plane_m, 1.0);
        assert_eq!(r, rig(opencv::tests::SAMPLE_JSON, DISC).unwrap());
    }

    #[test]
    fn a_pose_sets_the_centre_and_height() {
        // The nominal camera 1.2 m over the axle: rvec (π, 0, 0), tvec (0, 0, 1.2);
        // the axle images at the principal point, whatever the distortion.
        let posed = DISC
            .replace(
                "height_above_ejection_plane_m = 1.0",
                "rvec = [3.141592653589793, 0.0, 0.0]\ntvec = [0.0, 0.0, 1.2]",
            )
            .replace("center_px = [503.5, 130.0]\n", "");
        let r = rig(opencv::tests::SAMPLE_YAML, &posed).unwrap();
        assert!((r.camera.height_above_ejection_plane_m - 1.2).abs() < 1e-12);
        assert!((r.disc.center_px[0] - 503.5).abs() < 1e-9);
        assert!((r.disc.center_px[1] - 508.5).abs() < 1e-9);
        assert_eq!(r.camera.tvec, Some([0.0, 0.0, 1.2]));
        let both = posed.replace("[disc]\n", "[disc]\ncenter_px = [1.0, 2.0]\n");
        let err = format!("{:#}", rig(opencv::tests::SAMPLE_YAML, &both).unwrap_err());
        assert!(err.contains("leave them out"), "{err}");
    }

    #[test]
    fn bad_disc_files_name_the_field() {
        let cases = [
            (
                DISC.replace("center_px = [503.5, 130.0]\n", ""),
                "disc.center_px is missing",
            ),
            (
                DISC.replace("height_above_ejection_plane_m = 1.0\n", ""),
                "height_above_ejection_plane_m is missing",
            ),
            (
                DISC.replace("[camera]\n", "[camera]\nrvec = [0.0, 0.0, 0.0]\n"),
                "give both",
            ),
            (
                DISC.replace("speed_rpm = 800.0", "speed_rpm = -1.0"),
                "disc.speed_rpm",
            ),
            (
                DISC.replace("focal_length_m = 8.5e-3", "focal_length_m = 4e-3"),
                "camera.fx_px",
            ),
            (
                DISC.replace("[camera]\n", "[camera]\nfx_px = 900.0\n"),
                "fx_px",
            ),
        ];
        for (disc, want) in cases {
            let err = format!("{:#}", rig(opencv::tests::SAMPLE_YAML, &disc).unwrap_err());
            assert!(err.contains(want), "want {want:?}: {err}");
        }
    }
}
