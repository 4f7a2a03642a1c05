//! A rig with some of its quantities set wrong, as a user might: the
//! perturbed rig a budget case measures with.
//!
//! Most quantities are one field (or, for the focal length, the three that
//! describe it). The camera's attitude is not a field of a nominal rig, so
//! a tilt or roll error gives the rig a pose (`[camera] rvec`, `tvec`,
//! docs/model.md §6): the claimed rotation is the rig's own (the nominal
//! straight-down one without a pose) turned about the camera's own axes,
//! roll first, then tilt about x, then about y (the order of
//! `model::camera::Attitude`), and the optical centre is placed so that the
//! pose agrees with what the user still observes: the disc centre's pixel
//! and the camera height. So a tilt error changes only what the rig claims
//! about the attitude, as a misjudged mount would.

use model::camera::RawPixel;
use model::pose::Pose;
use model::rig::Rig;
use nalgebra::{Point2, Rotation3, Vector3};

use super::spec::Quantity;
use crate::error::Error;

/// The nominal straight-down camera's rotation (`rvec = (π, 0, 0)`).
fn nominal_rotation() -> Rotation3<f64> {
    Rotation3::new(Vector3::new(std::f64::consts::PI, 0.0, 0.0))
}

/// `rig` with each `(quantity, delta)` applied, validated.
pub fn perturbed(rig: &Rig, deltas: &[(Quantity, f64)]) -> Result<Rig, Error> {
    let mut r = *rig;
    let (mut tilt_x, mut tilt_y, mut roll) = (0.0, 0.0, 0.0);
    for &(q, d) in deltas {
        match q {
            Quantity::CenterUPx => r.disc.center_px[0] += d,
            Quantity::CenterVPx => r.disc.center_px[1] += d,
            Quantity::HeightM => r.camera.height_above_ejection_plane_m += d,
            Quantity::FocalPct => {
                let k = 1.0 + d / 100.0;
                r.camera.fx_px *= k;
                r.camera.fy_px *= k;
                r.camera.focal_length_m *= k;
            }
            Quantity::K1 => r.camera.dist[0] += d,
            Quantity::TiltXDeg => tilt_x += d,
            Quantity::TiltYDeg => tilt_y += d,
            Quantity::RollDeg => roll += d,
            Quantity::SpeedPct => r.disc.speed_rpm *= 1.0 + d / 100.0,
            Quantity::VaneRadiusM => r.disc.vane_radius_m += d,
            Quantity::VanePitchDeg => r.disc.vane_pitch_deg += d,
            Quantity::ConeAngleDeg => r.disc.cone_angle_deg += d,
        }
    }
    let has_pose = r.camera.rvec.is_some() && r.camera.tvec.is_some();
    if has_pose || tilt_x != 0.0 || tilt_y != 0.0 || roll != 0.0 {
        let base = match (r.camera.rvec, r.camera.tvec) {
            (Some(rvec), Some(tvec)) => Pose { rvec, tvec }.rotation(),
            _ => nominal_rotation(),
        };
        let extra = Rotation3::from_axis_angle(&Vector3::y_axis(), tilt_y.to_radians())
            * Rotation3::from_axis_angle(&Vector3::x_axis(), tilt_x.to_radians())
            * Rotation3::from_axis_angle(&Vector3::z_axis(), roll.to_radians());
        let pose = pose_through_centre(&r, extra * base)?;
        r.camera.rvec = Some(pose.rvec);
        r.camera.tvec = Some(pose.tvec);
    }
    r.validate()?;
    Ok(r)
}

/// The pose with rotation `rot` whose optical centre stands at the rig's
/// height and sees the axle point at the rig's disc-centre pixel: the ray
/// of that pixel, `w = Rᵀ K⁻¹ (u, v, 1)` undistorted, meets the ejection
/// plane at the axle, so `C = −λ w` with `λ = −H / w_z`.
fn pose_through_centre(rig: &Rig, rot: Rotation3<f64>) -> Result<Pose, Error> {
    let lens = rig.lens();
    let c = rig.disc.center_px;
    let n = lens.normalized_from_raw(RawPixel(Point2::new(c[0], c[1])));
    let w = rot.transpose() * Vector3::new(n.0.x, n.0.y, 1.0);
    if w.z >= -1e-6 {
        return Err(Error::Budget(
            "the perturbed camera no longer looks down at the disc centre".into(),
        ));
    }
    let h = rig.camera.height_above_ejection_plane_m;
    let centre = -(-h / w.z) * w;
    let t = -(rot * centre);
    let rvec = rot.scaled_axis();
    Ok(Pose {
        rvec: [rvec.x, rvec.y, rvec.z],
        tvec: [t.x, t.y, t.z],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use model::camera::Camera;
    use nalgebra::Point3;

    fn rig() -> Rig {
        Rig::from_toml_str(model::rig::EXAMPLE_RIG).unwrap()
    }

    #[test]
    fn single_field_quantities() {
        let r0 = rig();
        let r = perturbed(
            &r0,
            &[(Quantity::CenterUPx, 2.0), (Quantity::FocalPct, 1.0)],
        )
        .unwrap();
        assert_eq!(r.disc.center_px[0], r0.disc.center_px[0] + 2.0);
        assert_relative_eq!(r.camera.fx_px, r0.camera.fx_px * 1.01);
        assert_relative_eq!(r.camera.focal_length_m, r0.camera.focal_length_m * 1.01);
        assert!(r.camera.rvec.is_none(), "no attitude error, no pose");
        let r = perturbed(&r0, &[(Quantity::SpeedPct, -2.0)]).unwrap();
        assert_relative_eq!(r.disc.speed_rpm, r0.disc.speed_rpm * 0.98);
    }

    #[test]
    fn a_tilt_keeps_the_observed_centre_and_height() {
        // The claimed camera, built independently from its centre and
        // attitude, must image the axle at the rig's centre pixel from the
        // rig's height, and be turned by exactly the tilt.
        let r0 = rig();
        let r = perturbed(&r0, &[(Quantity::TiltXDeg, 0.5), (Quantity::RollDeg, -0.3)]).unwrap();
        let pose = Pose {
            rvec: r.camera.rvec.unwrap(),
            tvec: r.camera.tvec.unwrap(),
        };
        let c = pose.centre_disc();
        assert_relative_eq!(
            c.z,
            r0.camera.height_above_ejection_plane_m,
            epsilon = 1e-12
        );
        let cam = Camera {
            lens: r.lens(),
            camera_from_world: pose.camera_from_disc(),
        };
        let px = cam.project(&Point3::origin()).unwrap();
        assert_relative_eq!(px.0.x, r0.disc.center_px[0], epsilon = 1e-8);
        assert_relative_eq!(px.0.y, r0.disc.center_px[1], epsilon = 1e-8);
        let angle = pose.rotation().angle_to(&nominal_rotation()).to_degrees();
        let expected = (0.5f64.powi(2) + 0.3f64.powi(2)).sqrt();
        assert!((angle - expected).abs() < 1e-3, "{angle} vs {expected}");
    }

    #[test]
    fn an_impossible_rig_is_refused() {
        let e = perturbed(&rig(), &[(Quantity::ConeAngleDeg, -11.0)]).unwrap_err();
        assert!(e.to_string().contains("cone_angle_deg"), "{e}");
    }
}
