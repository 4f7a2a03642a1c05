//! Regression tests of the whole loop (scenario → image → measurement →
//! matching): end-to-end error bounds over random valid scenarios on small
//! images, and the check suite's figures pinned with tolerances.

use proptest::prelude::*;
use sim::scenario::Scenario;
use validate::run::{ValidateOptions, validate_scenario};

/// A small-image scenario: a 504 × 509 sensor with 18 µm pixels sees the
/// same 1 × 1 m field as the paper's rig, so streaks keep their geometry at a
/// quarter of the pixels.
#[allow(clippy::too_many_arguments)]
fn small_scenario(
    rpm: f64,
    cone_deg: f64,
    pitch_deg: f64,
    exposure_ms: f64,
    background: &str,
    read_noise_e: f64,
    cw: bool,
    seed: u64,
) -> String {
    // A clockwise disc is the mirror image of a counter-clockwise one: the
    // camera and the spotlights are mirrored with it (world y → −y).
    let (sense, offset_y, spots) = if cw {
        ("cw", 0.4, "[150.0, 115.0, 65.0, 30.0]")
    } else {
        ("ccw", -0.4, "[-150.0, -115.0, -65.0, -30.0]")
    };
    format!(
        r#"
kind = "exposure"
seed = {seed}

[disc]
speed_rpm = {rpm}
sense = "{sense}"
cone_angle_deg = {cone_deg}
vane_count = 4
vane_radius_m = 0.391
inner_radius_m = 0.20
vane_pitch_deg = {pitch_deg}

[granules]
material = "kcl"

[feed]
radius_min_m = 0.32
radius_max_m = 0.37
sector_start_deg = {sector}
sector_width_deg = 90.0
mass_flow_kg_per_s = 0.12

[exposure]
start_s = 0.0
duration_ms = {exposure_ms}

[camera]
width_px = 504
height_px = 509
pixel_pitch_m = 18e-6
offset_y_m = {offset_y}

[lighting]
spot_azimuths_deg = {spots}

[background]
kind = "{background}"

[sensor]
read_noise_e = {read_noise_e}
"#,
        sector = if cw { 150.0 } else { 120.0 },
    )
}

proptest! {
    // A fixed seed: CI sees the same twelve scenarios every run, so a red
    // test is a regression, never bad luck; change the seed to explore.
    #![proptest_config(ProptestConfig {
        cases: 12,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261213),
        ..ProptestConfig::default()
    })]

    /// Whatever the disc, exposure, background and noise, the trajectories
    /// the pipeline matches to truth are accurate, and few lines are false.
    #[test]
    fn end_to_end_error_bounds(
        rpm in 600.0f64..1000.0,
        cone in 0.0f64..20.0,
        pitch in -8.0f64..8.0,
        exposure in 25.0f64..50.0,
        background in prop::sample::select(vec!["dark-plastic", "canvas", "land"]),
        read_noise in 5.0f64..30.0,
        cw in any::<bool>(),
        seed in 0u64..1000,
    ) {
        let text = small_scenario(rpm, cone, pitch, exposure, background, read_noise, cw, seed);
        let s = Scenario::from_toml_str(&text).expect("a valid scenario");
        let run = validate_scenario(&s, &ValidateOptions::default(), &|_| {}).expect("the loop runs");
        let r = &run.report;
        eprintln!(
            "rpm {rpm:.0} cone {cone:.1} pitch {pitch:.1} exp {exposure:.0} {background} noise {read_noise:.0} cw {cw}: traj {} matched {} false {} θ rms {:.3} max {:.3} speed std {:.3}",
            r.trajectories, r.matched, r.false_detections, r.errors.theta_out_deg.rms, r.errors.theta_out_deg.max_abs, r.errors.speed_pct.std
        );
        prop_assert!(r.matched >= 10, "nothing matched: {:?}", r.per_image);
        prop_assert!(r.errors.theta_out_deg.rms <= 2.5, "θ_out RMS {}", r.errors.theta_out_deg.rms);
        prop_assert!(r.errors.speed_pct.rms <= 2.0, "speed RMS {} %", r.errors.speed_pct.rms);
        // Ω_out follows from θ_out by eq. 6, whose slope never exceeds
        // tan Ω / cos α: its error is bounded by the θ_out error's.
        let slope = cone.to_radians().tan() / pitch.to_radians().cos();
        prop_assert!(
            r.errors.omega_out_deg.rms <= 1e-6 + slope * r.errors.theta_out_deg.rms,
            "Ω_out RMS {} against θ_out RMS {}", r.errors.omega_out_deg.rms, r.errors.theta_out_deg.rms
        );
        prop_assert!(
            r.false_detections as f64 <= 0.15 * r.trajectories as f64 + 2.0,
            "{} false of {}", r.false_detections, r.trajectories
        );
    }
}
