//! The pose against exact projections of known cameras (model's
//! `Camera::project`), and its standard errors against a Monte Carlo.

use model::camera::{Attitude, Camera, Distortion, Intrinsics, Lens};
use model::pose::Pose;
use model::seed::SplitMix;
use nalgebra::{Point3, Vector3};

use super::*;
use crate::synth::normal;

/// The scenarios' default camera: 1008 × 1018 px, 8.5 mm over 9 µm pixels.
fn scenario_lens(dist: Distortion) -> Lens {
    Lens {
        width_px: 1008,
        height_px: 1018,
        intrinsics: Intrinsics {
            fx_px: 8.5e-3 / 9e-6,
            fy_px: 8.5e-3 / 9e-6,
            cx_px: 503.5,
            cy_px: 508.5,
        },
        distortion: dist,
    }
}

const BARREL: Distortion = Distortion {
    k1: -0.08,
    k2: 0.01,
    p1: 4e-4,
    p2: -3e-4,
    k3: 0.002,
};

fn uniform(rng: &mut SplitMix, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.uniform()
}

/// A random camera 0.8–1.5 m above the disc, tilted up to 10°, any roll.
fn random_camera(rng: &mut SplitMix, lens: Lens) -> Camera {
    let tilt = uniform(rng, 0.0, 10.0);
    let dir = uniform(rng, 0.0, std::f64::consts::TAU);
    Camera::new(
        lens,
        Point3::new(
            uniform(rng, -0.3, 0.3),
            uniform(rng, -0.3, 0.3),
            uniform(rng, 0.8, 1.5),
        ),
        Attitude {
            tilt_x_deg: tilt * dir.cos(),
            tilt_y_deg: tilt * dir.sin(),
            roll_deg: uniform(rng, -180.0, 180.0),
        },
    )
}

/// `count` marks in view: on the disc plane, or at heights up to ±0.3 m.
fn random_marks(rng: &mut SplitMix, cam: &Camera, count: usize, planar: bool) -> Vec<Mark> {
    let mut marks = Vec::new();
    while marks.len() < count {
        let z = if planar { 0.0 } else { uniform(rng, -0.3, 0.3) };
        let p = Point3::new(uniform(rng, -0.6, 0.6), uniform(rng, -0.6, 0.6), z);
        if let Some(q) = cam.project(&p)
            && cam.lens.contains(q)
        {
            marks.push(Mark { disc_m: p, raw: q });
        }
    }
    marks
}

fn true_pose(cam: &Camera) -> Pose {
    Pose::from_camera_from_disc(&cam.camera_from_world)
}

/// Rotation and translation differences (matrix norm, metres).
fn pose_error(a: &Pose, b: &Pose) -> (f64, f64) {
    let dr = (a.rotation().matrix() - b.rotation().matrix()).norm();
    let dt = (Vector3::from(a.tvec) - Vector3::from(b.tvec)).norm();
    (dr, dt)
}

#[test]
fn exact_projections_give_the_pose_for_random_cameras() {
    let mut rng = SplitMix(12);
    for case in 0..160 {
        let dist = if case % 2 == 0 {
            Distortion::NONE
        } else {
            BARREL
        };
        let planar = (case / 2) % 2 == 0;
        let count = [4, 5, 6, 9, 15][case % 5];
        // The DLT needs 6 marks off a plane; fewer start from the best-fit plane.
        let cam = random_camera(&mut rng, scenario_lens(dist));
        let marks = random_marks(&mut rng, &cam, count, planar);
        let fit = solve_pose(&cam.lens, &marks).unwrap_or_else(|e| panic!("case {case}: {e}"));
        let (dr, dt) = pose_error(&fit.pose, &true_pose(&cam));
        assert!(
            dr < 1e-9 && dt < 1e-9,
            "case {case} ({count} marks, planar {planar}): rotation {dr:e}, translation {dt:e} m, rms {} px, start {:?}, {:?}",
            fit.rms_px,
            fit.start,
            marks
        );
        assert!(fit.rms_px < 1e-6, "case {case}: {}", fit.rms_px);
        // The optical centre is the camera's.
        let c = cam.centre_w();
        for (k, e) in fit.derived.centre_m.iter().enumerate() {
            assert!((e.value - c[k]).abs() < 1e-9, "case {case}: centre {k}");
        }
    }
}

#[test]
fn derived_angles_follow_the_attitude() {
    // Optical axis of Camera::new: a = Nᵀ Rz(−roll) Rx(−tx) Ry(−ty) e_z =
    // (−sin ty, −sin tx cos ty, −cos tx cos ty) with the roll turning it
    // about the vertical, so the tilt is acos(cos tx cos ty) whatever the roll.
    let lens = scenario_lens(BARREL);
    let mut rng = SplitMix(3);
    for (tx, ty, roll) in [
        (2.0, 0.0, 0.0),
        (0.0, -3.0, 0.0),
        (0.0, 0.0, 25.0),
        (4.0, 3.0, -170.0),
        (-7.0, 5.0, 95.0),
    ] {
        let cam = Camera::new(
            lens,
            Point3::new(-0.2, -0.4, 1.0),
            Attitude {
                tilt_x_deg: tx,
                tilt_y_deg: ty,
                roll_deg: roll,
            },
        );
        let marks = random_marks(&mut rng, &cam, 8, false);
        let d = solve_pose(&lens, &marks).unwrap().derived;
        let (txr, tyr): (f64, f64) = (f64::to_radians(tx), f64::to_radians(ty));
        let tilt = (txr.cos() * tyr.cos()).acos().to_degrees();
        assert!((d.tilt_deg.value - tilt).abs() < 1e-9, "{tx} {ty} {roll}");
        if roll == 0.0 {
            assert!((d.tilt_x_deg.value - tx).abs() < 1e-9);
            if tx == 0.0 {
                assert!((d.tilt_y_deg.value - ty).abs() < 1e-9);
            }
        }
        if tx == 0.0 && ty == 0.0 {
            assert!((d.roll_deg.value - roll).abs() < 1e-9);
        }
        // The disc centre's pixel is the camera's projection of the origin.
        let c = cam.project(&Point3::origin()).unwrap().0;
        assert!((d.center_px[0].value - c.x).abs() < 1e-6);
        assert!((d.center_px[1].value - c.y).abs() < 1e-6);
    }
}

#[test]
fn rotation_jacobian_matches_central_differences() {
    let x = Vector3::new(0.3, -0.2, 0.1);
    for v in [
        Vector3::new(0.1, -0.3, 0.2),
        Vector3::new(3.0, 0.2, -0.1),
        Vector3::new(1e-14, 0.0, 0.0),
    ] {
        let j = lm::rotation_jacobian(&v, &x);
        for k in 0..3 {
            let h = 1e-6;
            let mut dv = Vector3::zeros();
            dv[k] = h;
            let fd = (nalgebra::Rotation3::new(v + dv) * x - nalgebra::Rotation3::new(v - dv) * x)
                / (2.0 * h);
            assert!((j.column(k) - fd).norm() < 1e-8, "{v:?} column {k}");
        }
    }
}

/// The layout of the brief: the scenarios' camera (1 m above the ejection
/// plane, centre at (−0.2, −0.4), the barrel lens) tilted 2° with a 0.5°
/// roll; four marks on a 0.35 m rim and two frame points 0.3 m above it
/// (on the hopper's frame, say).
fn realistic_layout() -> (Camera, Vec<Point3<f64>>) {
    let cam = Camera::new(
        scenario_lens(Distortion::from_array([-0.08, 0.01, 0.0, 0.0, 0.0])),
        Point3::new(-0.2, -0.4, 1.0),
        Attitude {
            tilt_x_deg: 2.0,
            tilt_y_deg: 0.0,
            roll_deg: 0.5,
        },
    );
    let rim = [185.0_f64, 225.0, 270.0, 315.0].map(|deg: f64| {
        let a = deg.to_radians();
        Point3::new(0.35 * a.cos(), 0.35 * a.sin(), 0.0)
    });
    let points = rim
        .into_iter()
        .chain([Point3::new(-0.5, -0.7, 0.3), Point3::new(0.15, -0.75, 0.3)])
        .collect();
    (cam, points)
}

/// Tilt errors over `seeds` noisy solves: (errors, mean reported sd).
fn tilt_monte_carlo(
    cam: &Camera,
    points: &[Point3<f64>],
    seeds: u64,
    noise_px: f64,
) -> (Vec<f64>, f64) {
    let truth = solve_pose(
        &cam.lens,
        &points
            .iter()
            .map(|p| Mark {
                disc_m: *p,
                raw: cam.project(p).unwrap(),
            })
            .collect::<Vec<_>>(),
    )
    .unwrap()
    .derived
    .tilt_deg
    .value;
    let mut errors = Vec::new();
    let mut sd_sum = 0.0;
    for seed in 0..seeds {
        let mut rng = SplitMix(1000 + seed);
        let marks: Vec<Mark> = points
            .iter()
            .map(|p| {
                let mut m = Mark {
                    disc_m: *p,
                    raw: cam.project(p).unwrap(),
                };
                m.raw.0.x += noise_px * normal(&mut rng);
                m.raw.0.y += noise_px * normal(&mut rng);
                m
            })
            .collect();
        let fit = solve_pose(&cam.lens, &marks).unwrap();
        errors.push(fit.derived.tilt_deg.value - truth);
        sd_sum += fit.derived.tilt_deg.sd;
    }
    (errors, sd_sum / seeds as f64)
}

#[test]
fn tilt_spread_matches_its_standard_error_under_pixel_noise() {
    let (cam, points) = realistic_layout();
    for p in &points {
        assert!(
            cam.lens.contains(cam.project(p).unwrap()),
            "{p:?} out of view"
        );
    }
    let (errors, mean_sd) = tilt_monte_carlo(&cam, &points, 400, 0.3);
    let n = errors.len() as f64;
    let mean = errors.iter().sum::<f64>() / n;
    let sd = (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let worst = errors.iter().fold(0.0_f64, |a, e| a.max(e.abs()));
    eprintln!(
        "tilt error over {n} seeds: mean {mean:.5}°, sd {sd:.5}°, mean reported sd {mean_sd:.5}°, \
         largest {worst:.5}°"
    );
    assert!(
        (sd / mean_sd - 1.0).abs() < 0.3,
        "spread {sd}° against reported {mean_sd}°"
    );
    assert!(mean.abs() < 3.0 * sd / n.sqrt() + 1e-3, "bias {mean}°");
    // The Cramér–Rao spread of this layout (the reported sd) is 0.04°.
    assert!(sd < 0.05, "tilt sd {sd}°");
}

#[test]
fn bad_inputs_are_errors_naming_them() {
    let lens = scenario_lens(BARREL);
    let cam = random_camera(&mut SplitMix(5), lens);
    let marks = random_marks(&mut SplitMix(6), &cam, 6, true);
    let err = solve_pose(&lens, &marks[..3]).unwrap_err().to_string();
    assert!(
        err.contains("3 mark") && err.contains("at least 4"),
        "{err}"
    );
    let mut bad = marks.clone();
    bad[2].raw.0.x = f64::NAN;
    let err = solve_pose(&lens, &bad).unwrap_err().to_string();
    assert!(err.contains("mark 3"), "{err}");
    // Marks on one line.
    let line: Vec<Mark> = (0..5)
        .map(|i| {
            let p = Point3::new(-0.1 + 0.05 * i as f64, -0.3, 0.0);
            Mark {
                disc_m: p,
                raw: cam.project(&p).unwrap(),
            }
        })
        .collect();
    let err = solve_pose(&lens, &line).unwrap_err().to_string();
    assert!(err.contains("one line"), "{err}");
    // Pixels that no camera sees in this order: 3-D marks' mirror image.
    let solid = random_marks(&mut SplitMix(7), &cam, 8, false);
    let mirrored: Vec<Mark> = solid
        .iter()
        .map(|m| Mark {
            disc_m: Point3::new(m.disc_m.x, -m.disc_m.y, m.disc_m.z),
            raw: m.raw,
        })
        .collect();
    if let Ok(fit) = solve_pose(&lens, &mirrored) {
        // A mirror has no exact pose: if a fit is found it shows a residual.
        assert!(fit.rms_px > 1.0, "{}", fit.rms_px);
    }
}
