//! Scenario parsing and validation: the shipped files load, and every
//! malformed or impossible file is an error naming the offending field.

use super::*;

const BASE: &str = r#"
seed = 3

[disc]
speed_rpm = 800.0
sense = "ccw"
cone_angle_deg = 10.7
vane_count = 4
vane_radius_m = 0.391
inner_radius_m = 0.2
vane_offset_m = -0.024

[granules]
material = "kcl"

[feed]
radius_min_m = 0.32
radius_max_m = 0.37
sector_start_deg = 120.0
sector_width_deg = 90.0
mass_flow_kg_per_s = 0.15

[exposure]
start_s = 0.0
duration_ms = 35.0
"#;

fn shipped(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

#[test]
fn base_parses_with_defaults() {
    let s = Scenario::from_toml_str(BASE).unwrap();
    assert_eq!(s.kind, Kind::Exposure);
    assert_eq!(s.flight, FlightConfig::default());
    assert!(s.rope.is_none() && s.impact_screen.is_none());
    // r_p = −24 mm on a 391 mm tip: sin α = −24/391.
    let g = s.vane_geometry();
    assert!((g.pitch_rad.sin() - (-0.024 / 0.391)).abs() < 1e-15);
    assert!((g.cone_rad - 10.7f64.to_radians()).abs() < 1e-15);
    assert!((s.omega_rad_s() - 800.0 * 2.0 * std::f64::consts::PI / 60.0).abs() < 1e-12);
    let o = s.vane_offsets_rad();
    assert_eq!(o.len(), 4);
    assert!((o[3] - 1.5 * std::f64::consts::PI).abs() < 1e-15);
    assert!((s.exposure.end() - 0.035).abs() < 1e-15);
}

#[test]
fn pitch_angle_and_offset_agree() {
    let s =
        Scenario::from_toml_str(&BASE.replace("vane_offset_m = -0.024", "vane_pitch_deg = -3.518"))
            .unwrap();
    assert!((s.vane_offset_m() - 0.391 * (-3.518f64).to_radians().sin()).abs() < 1e-15);
    let radial = Scenario::from_toml_str(&BASE.replace("vane_offset_m = -0.024\n", "")).unwrap();
    assert_eq!(radial.vane_offset_m(), 0.0);
}

#[test]
fn overrides_replace_preset_fields_only() {
    let s = Scenario::from_toml_str(&BASE.replace(
        "material = \"kcl\"",
        "material = \"kcl\"\nfriction_vane = 0.3\ndiameter_mean_mm = 4.0",
    ))
    .unwrap();
    let m = s.granules.resolve();
    let p = MaterialPreset::Kcl.material();
    assert_eq!(m.friction_vane, 0.3);
    assert_eq!(m.diameter_mean_mm, 4.0);
    assert_eq!(m.friction_disc, p.friction_disc);
    assert_eq!(m.density_kg_per_m3, p.density_kg_per_m3);
    for name in ["kcl", "ammonium-nitrate", "npk", "plastic-6mm"] {
        Scenario::from_toml_str(&BASE.replace("\"kcl\"", &format!("\"{name}\""))).unwrap();
    }
    let plastic = MaterialPreset::Plastic6mm.material();
    assert_eq!(plastic.diameter_mean_mm, 6.0);
}

#[test]
fn round_trips_through_toml() {
    let s = Scenario::from_toml_str(BASE).unwrap();
    let again = Scenario::from_toml_str(&s.to_toml_string().unwrap()).unwrap();
    assert_eq!(s, again);
}

#[test]
fn shipped_scenarios_load() {
    let kcl = Scenario::load(&shipped("paper-concave-kcl.toml")).unwrap();
    assert_eq!(kcl.disc.speed_rpm, 800.0);
    assert_eq!(kcl.disc.cone_angle_deg, 10.7);
    assert_eq!(kcl.disc.vane_radius_m, 0.391);
    assert_eq!(kcl.vane_offset_m(), -0.024);
    assert_eq!(kcl.exposure.duration_ms, 35.0);
    assert_eq!(kcl.granules.material, MaterialPreset::Kcl);
    let flat = Scenario::load(&shipped("flat-plastic-spheres.toml")).unwrap();
    assert_eq!(flat.disc.cone_angle_deg, 0.0);
    assert_eq!(flat.granules.material, MaterialPreset::Plastic6mm);
}

#[test]
fn missing_file_is_an_io_error() {
    let err = Scenario::load(Path::new("/nonexistent/x.toml")).unwrap_err();
    assert!(matches!(err, Error::Io { .. }), "{err}");
}

/// Each case: (text to replace in BASE, replacement, what the error must name).
const BAD: &[(&str, &str, &str)] = &[
    ("speed_rpm = 800.0", "speed_rpm = 0.0", "disc.speed_rpm"),
    ("speed_rpm = 800.0", "speed_rpm = -800.0", "disc.speed_rpm"),
    ("speed_rpm = 800.0", "speed_rpm = \"fast\"", "speed_rpm"),
    (
        "cone_angle_deg = 10.7",
        "cone_angle_deg = 45.0",
        "disc.cone_angle_deg",
    ),
    (
        "cone_angle_deg = 10.7",
        "cone_angle_deg = -1.0",
        "disc.cone_angle_deg",
    ),
    (
        "inner_radius_m = 0.2",
        "inner_radius_m = 0.391",
        "disc.inner_radius_m",
    ),
    (
        "vane_offset_m = -0.024",
        "vane_offset_m = -0.25",
        "disc.vane_offset_m",
    ),
    (
        "vane_offset_m = -0.024",
        "vane_pitch_deg = 40.0",
        "disc.vane_pitch_deg",
    ),
    (
        "vane_offset_m = -0.024",
        "vane_offset_m = -0.024\nvane_pitch_deg = -3.5",
        "disc.vane_offset_m",
    ),
    ("vane_count = 4", "vane_count = 0", "disc.vane_count"),
    ("vane_count = 4", "vane_count = -2", "vane_count"),
    (
        "vane_count = 4",
        "vane_count = 4\nvane_offsets_deg = [0.0, 90.0]",
        "disc.vane_offsets_deg",
    ),
    ("sense = \"ccw\"", "sense = \"up\"", "sense"),
    ("material = \"kcl\"", "material = \"sand\"", "material"),
    (
        "material = \"kcl\"",
        "material = \"kcl\"\nfriction_vane = -0.1",
        "granules.friction_vane",
    ),
    (
        "material = \"kcl\"",
        "material = \"kcl\"\nfriction_disc = -0.1",
        "granules.friction_disc",
    ),
    (
        "material = \"kcl\"",
        "material = \"kcl\"\ndiameter_mean_mm = 0.0",
        "granules.diameter_mean_mm",
    ),
    (
        "material = \"kcl\"",
        "material = \"kcl\"\ndensity_kg_per_m3 = -1000.0",
        "granules.density_kg_per_m3",
    ),
    (
        "material = \"kcl\"",
        "material = \"kcl\"\nreflectance = 1.5",
        "granules.reflectance",
    ),
    (
        "duration_ms = 35.0",
        "duration_ms = 0.0",
        "exposure.duration_ms",
    ),
    (
        "radius_min_m = 0.32",
        "radius_min_m = 0.1",
        "feed.radius_min_m",
    ),
    (
        "radius_max_m = 0.37",
        "radius_max_m = 0.391",
        "feed.radius_max_m",
    ),
    (
        "radius_max_m = 0.37",
        "radius_max_m = 0.3",
        "feed.radius_max_m",
    ),
    (
        "sector_width_deg = 90.0",
        "sector_width_deg = 0.0",
        "feed.sector_width_deg",
    ),
    (
        "sector_width_deg = 90.0",
        "sector_width_deg = 361.0",
        "feed.sector_width_deg",
    ),
    (
        "mass_flow_kg_per_s = 0.15",
        "mass_flow_kg_per_s = 0.0",
        "feed.mass_flow_kg_per_s",
    ),
    (
        "[exposure]",
        "[flight]\nmax_radius_m = 0.3\n[exposure]",
        "flight.max_radius_m",
    ),
    (
        "[exposure]",
        "[flight]\nstep_ms = 0.0\n[exposure]",
        "flight.step_ms",
    ),
    ("[disc]", "[disc]\nbogus_key = 1", "bogus_key"),
    ("seed = 3", "seed = 3\ncolour = \"red\"", "colour"),
    ("seed = 3", "seed = 3\nkind = \"movie\"", "kind"),
    ("[feed]", "[feeder]", "feed"),
];

#[test]
fn bad_scenarios_name_the_field() {
    for (from, to, field) in BAD {
        assert!(BASE.contains(from), "case {from:?} does not apply");
        let err = match Scenario::from_toml_str(&BASE.replace(from, to)) {
            Ok(_) => panic!("{to:?} was accepted"),
            Err(e) => e.to_string(),
        };
        assert!(
            err.contains(field),
            "{to:?}: error {err:?} does not name {field}"
        );
    }
}

#[test]
fn range_errors_give_value_and_range() {
    let err = Scenario::from_toml_str(&BASE.replace("speed_rpm = 800.0", "speed_rpm = -5.0"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("-5") && err.contains("(0, 20000]"), "{err}");
    let err =
        Scenario::from_toml_str(&BASE.replace("cone_angle_deg = 10.7", "cone_angle_deg = 45.0"))
            .unwrap_err()
            .to_string();
    assert!(err.contains("45") && err.contains("[0, 45)"), "{err}");
}

/// Whether `dotted` (`camera.offset_x_m`, `camera.dist (k1)`) is a key the
/// scenario file has: an error must name what the user can write.
fn is_scenario_field(s: &Scenario, dotted: &str) -> bool {
    let table: toml::Table = s.to_toml_string().unwrap().parse().unwrap();
    let path = dotted.split(" (").next().unwrap();
    let mut at = toml::Value::Table(table);
    for key in path.split('.') {
        match at.get(key) {
            Some(v) => at = v.clone(),
            None => return false,
        }
    }
    true
}

/// The fields an error names: `field` of a range error, or the
/// comma-separated list of an inconsistency.
fn named_fields(e: &Error) -> Vec<String> {
    match e {
        Error::Model(model::Error::InvalidField { field, .. }) => vec![field.clone()],
        Error::Inconsistent { field, .. } => field.split(", ").map(str::to_owned).collect(),
        other => panic!("not a field error: {other}"),
    }
}

#[test]
fn a_camera_far_from_the_disc_image_fails_validation_on_camera_fields() {
    // 16 × 16 pixels of 9 µm: a 1.6° field of view, which the default pose
    // (0.45 m off the axle at 1 m) leaves far from the disc centre. The rig
    // would state the centre ~370 px outside the frame; the scenario check
    // names the pose, not the rig's disc.center_px.
    let text = format!("{BASE}\n[camera]\nwidth_px = 16\nheight_px = 16\n");
    let err = Scenario::from_toml_str(&text).unwrap_err();
    let fields = named_fields(&err);
    assert_eq!(fields, ["camera.offset_x_m", "camera.offset_y_m"], "{err}");
    let s: Scenario = toml::from_str(&text).unwrap();
    assert!(fields.iter().all(|f| is_scenario_field(&s, f)), "{err}");
    assert!(err.to_string().contains("disc.center_px"), "{err}");
    // Over the axle the same camera sees the disc centre, but its 17 mm
    // field holds none of the 0.391 m vane circle: refused on the fields
    // that set the vane's image.
    let centred = text.replace(
        "height_px = 16\n",
        "height_px = 16\noffset_x_m = 0.0\noffset_y_m = 0.0\n",
    );
    let err = Scenario::from_toml_str(&centred).unwrap_err();
    assert_eq!(
        named_fields(&err),
        ["disc.vane_radius_m", "camera.height_m"],
        "{err}"
    );
    // 16 px of 0.85 mm behind the 8.5 mm lens see 1.6 m of the ejection
    // plane (10 px per metre): the vane circle is 3.9 px, inside the frame.
    let wide = centred.replace(
        "height_px = 16\n",
        "height_px = 16\npixel_pitch_m = 8.5e-4\n",
    );
    Scenario::from_toml_str(&wide).unwrap();
}

#[test]
fn rig_limits_are_the_scenario_limits() {
    // Shared with the rig: the rig's range, the scenario's field name.
    let cases = [
        (
            "speed_rpm = 800.0",
            "speed_rpm = 20000.1",
            "disc.speed_rpm",
            "(0, 20000]",
        ),
        (
            "vane_radius_m = 0.391",
            "vane_radius_m = 5.5",
            "disc.vane_radius_m",
            "(0, 5]",
        ),
        (
            "vane_offset_m = -0.024",
            "vane_pitch_deg = -61.0",
            "disc.vane_pitch_deg",
            "[-60, 60]",
        ),
    ];
    for (from, to, field, allowed) in cases {
        let err = Scenario::from_toml_str(&BASE.replace(from, to))
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with(&format!("{field} = ")) && err.contains(allowed),
            "{err}"
        );
    }
    // Up to the shared limit the rig follows.
    let fast =
        Scenario::from_toml_str(&BASE.replace("speed_rpm = 800.0", "speed_rpm = 20000.0")).unwrap();
    assert_eq!(
        crate::render::rig_for(&fast).unwrap().disc.speed_rpm,
        20000.0
    );
    // An offset asking for a 67° pitch (sin α = 0.36 / 0.391), inside the
    // inner radius, is named as the offset the user wrote.
    let steep = BASE
        .replace("inner_radius_m = 0.2", "inner_radius_m = 0.385")
        .replace("vane_offset_m = -0.024", "vane_offset_m = 0.36");
    let err = Scenario::from_toml_str(&steep).unwrap_err().to_string();
    assert!(err.starts_with("disc.vane_offset_m = 0.36"), "{err}");
    for (cam, field) in [
        ("width_px = 65537", "camera.width_px"),
        ("dist = [10.5, 0.0, 0.0, 0.0, 0.0]", "camera.dist (k1)"),
        ("pixel_pitch_m = 2e-3", "camera.pixel_pitch_m"),
        ("focal_length_m = 1.5", "camera.focal_length_m"),
        // f / Δp = 0.1 pixel: outside the rig's camera matrix range.
        (
            "focal_length_m = 1e-4\npixel_pitch_m = 1e-3",
            "camera.focal_length_m",
        ),
    ] {
        let err = Scenario::from_toml_str(&format!("{BASE}\n[camera]\n{cam}\n"))
            .unwrap_err()
            .to_string();
        assert!(err.starts_with(&format!("{field} = ")), "{cam}: {err}");
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(96))]

    /// A scenario that validates yields a rig file that the model accepts
    /// (as written to disk and read back); one that does not names a
    /// field of the scenario file.
    #[test]
    fn valid_scenarios_give_valid_rigs(
        speed in 1.0f64..20_000.0, cone in 0.0f64..44.9, radius in 0.05f64..5.0,
        inner_frac in 0.1f64..0.95, offset_frac in -0.99f64..0.99, by_pitch: bool,
        width in 16u32..600, height in 16u32..600, focal in 1e-3f64..0.05, pitch in 1e-6f64..5e-4,
        height_m in 0.2f64..10.0, ox in -3.0f64..3.0, oy in -3.0f64..3.0,
        tilt_x in -30.0f64..30.0, tilt_y in -30.0f64..30.0, roll in -180.0f64..180.0,
        k1 in -0.5f64..0.5, k2 in -0.2f64..0.2,
    ) {
        let mut s = Scenario::from_toml_str(BASE).unwrap();
        s.disc.speed_rpm = speed;
        s.disc.cone_angle_deg = cone;
        s.disc.vane_radius_m = radius;
        s.disc.inner_radius_m = inner_frac * radius;
        let rp = offset_frac * s.disc.inner_radius_m;
        if by_pitch {
            s.disc.vane_offset_m = None;
            s.disc.vane_pitch_deg = Some((rp / radius).asin().to_degrees());
        } else {
            s.disc.vane_offset_m = Some(rp);
        }
        s.feed.radius_min_m = s.disc.inner_radius_m;
        s.feed.radius_max_m = 0.5 * (s.disc.inner_radius_m + radius);
        s.flight.max_radius_m = 1.5 * radius + 0.1;
        s.camera.width_px = width;
        s.camera.height_px = height;
        s.camera.focal_length_m = focal;
        s.camera.pixel_pitch_m = pitch;
        s.camera.height_m = height_m;
        s.camera.offset_x_m = ox;
        s.camera.offset_y_m = oy;
        s.camera.tilt_x_deg = tilt_x;
        s.camera.tilt_y_deg = tilt_y;
        s.camera.roll_deg = roll;
        s.camera.dist = [k1, k2, 0.0, 0.0, 0.0];
        match s.validate() {
            Ok(()) => {
                let rig = crate::render::rig_for(&s).unwrap();
                let back = model::rig::Rig::from_toml_str(&rig.to_toml_string()).unwrap();
                proptest::prop_assert_eq!(back.disc.speed_rpm, speed);
                proptest::prop_assert_eq!((back.image.width_px, back.image.height_px), (width, height));
            }
            Err(e) => {
                for f in named_fields(&e) {
                    proptest::prop_assert!(is_scenario_field(&s, &f), "{} names {}", e, f);
                }
            }
        }
    }
}

/// The error of BASE with `from` replaced by `to` (panics if accepted).
fn refusal(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "case {from:?} does not apply");
    match Scenario::from_toml_str(&BASE.replace(from, to)) {
        Ok(_) => panic!("{to:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn issue_11_item_3_window_drops_are_bounded_up_front() {
    // 300 kg/s over 10 s of KCl (mean mass 3.15e-5 kg): 9.5e7 drops, far
    // beyond the 50,000 the window may hold; 4 GB on the old code.
    let err = refusal(
        "mass_flow_kg_per_s = 0.15\n\n[exposure]\nstart_s = 0.0\nduration_ms = 35.0",
        "mass_flow_kg_per_s = 300.0\n\n[exposure]\nstart_s = 0.0\nduration_ms = 10000.0",
    );
    for name in ["feed.mass_flow_kg_per_s", "exposure.duration_ms", "50000"] {
        assert!(err.contains(name), "{name} missing from {err}");
    }
    // Just inside: 0.15 kg/s over 10 s is 0.15 · 10 / 3.153e-5 ≈ 47,600 drops.
    let s = Scenario::from_toml_str(&BASE.replace("duration_ms = 35.0", "duration_ms = 10000.0"))
        .unwrap();
    let kcl_mean_mass = 1990.0 * std::f64::consts::PI / 6.0 * (27e-9 + 3.0 * 3e-3 * 0.36e-6);
    assert!((s.window_drops() - 1.5 / kcl_mean_mass).abs() < 1e-6 * s.window_drops());
}

#[test]
fn issue_11_item_3_flight_steps_per_granule_are_bounded() {
    // 100 s at 0.1 ms: a million nodes (80 MB) per granule.
    let err = refusal(
        "[exposure]",
        "[flight]\nmax_time_s = 100.0\nstep_ms = 0.1\n[exposure]",
    );
    for name in ["flight.max_time_s", "flight.step_ms", "200000"] {
        assert!(err.contains(name), "{name} missing from {err}");
    }
    // 100 s at 0.5 ms is 200,000 steps: the limit itself is allowed.
    Scenario::from_toml_str(&BASE.replace(
        "[exposure]",
        "[flight]\nmax_time_s = 100.0\nstep_ms = 0.5\n[exposure]",
    ))
    .unwrap();
}

#[test]
fn issue_11_item_3_camera_pixels_are_bounded() {
    // 65536 × 65536 is 4.3e9 pixels: each f32 layer alone would be 17 GB.
    let err = refusal(
        "[exposure]",
        "[camera]\nwidth_px = 65536\nheight_px = 65536\n[exposure]",
    );
    for name in ["camera.width_px", "camera.height_px", "3000000"] {
        assert!(err.contains(name), "{name} missing from {err}");
    }
    let err = refusal(
        "[exposure]",
        "[camera]\nwidth_px = 2048\nheight_px = 1465\n[exposure]",
    );
    assert!(err.contains("camera.width_px"), "{err}");
}

#[test]
fn issue_11_item_5_vertical_beam_angle_is_validated() {
    for bad in ["nan", "-40.0", "0.0", "90.5"] {
        let err = refusal(
            "[exposure]",
            &format!("[lighting]\nspot_beam_vertical_half_angle_deg = {bad}\n[exposure]"),
        );
        assert!(
            err.contains("lighting.spot_beam_vertical_half_angle_deg"),
            "{bad}: {err}"
        );
    }
}

#[test]
fn issue_11_fuzz_580_a_default_field_is_named_with_the_field_written() {
    // A vane radius beyond the default flight.max_radius_m (1.5 m): the
    // error must name disc.vane_radius_m, the field the user wrote.
    let err = refusal("vane_radius_m = 0.391", "vane_radius_m = 3.91");
    assert!(err.contains("flight.max_radius_m"), "{err}");
    assert!(err.contains("disc.vane_radius_m = 3.91"), "{err}");
}

#[test]
fn issue_11_vane_step_is_bounded() {
    // 36000 / 0.001 = 3.6e7 slide nodes (1.15 GB) for one slow granule.
    let err = refusal(
        "vane_offset_m = -0.024",
        "vane_offset_m = -0.024\nstep_deg = 0.001",
    );
    assert!(err.contains("disc.step_deg"), "{err}");
}

#[test]
fn issue_11_impact_screen_granules_are_all_kept_within_the_cap() {
    // 100,000 was accepted and then refused by the simulation's 60,000 cap.
    let err = refusal(
        "[exposure]",
        "[impact_screen]\ngranules = 60001\n[exposure]",
    );
    assert!(err.contains("impact_screen.granules"), "{err}");
    assert!(err.contains("60000"), "{err}");
}

#[test]
fn issue_11_a_rope_reaching_the_camera_is_refused() {
    // The fuzzer's input 110699 (seed 1): the steep rope 8 m long rises to
    // the camera's height and took 444 s to render; 2 m renders in 0.2 s.
    let rope = include_str!("../../../scenarios/rope-steep.toml");
    let long = rope.replace("length_m = 0.8", "length_m = 8.0");
    assert_ne!(long, rope);
    let err = Scenario::from_toml_str(&long).unwrap_err().to_string();
    assert!(
        err.starts_with("rope.length_m = 8 is out of range"),
        "{err}"
    );
    Scenario::from_toml_str(&rope.replace("length_m = 0.8", "length_m = 2.0")).unwrap();
}

#[test]
fn the_scenarios_measurement_section_is_the_rigs() {
    // Absent, the rig keeps every default (and the scenario writes none).
    let plain = Scenario::from_toml_str(BASE).unwrap();
    assert_eq!(
        crate::render::rig_for(&plain).unwrap().measurement,
        model::rig::MeasurementSection::default()
    );
    assert!(!plain.to_toml_string().unwrap().contains("[measurement]"));
    // Written, it is the rig's as written, whatever pose the rig states.
    let text = format!(
        "{BASE}\n[measurement]\nring_inner_px = 600.0\nring_width_px = 250.0\ntheta_out_min_deg = 7.0\n"
    );
    let s = Scenario::from_toml_str(&text).unwrap();
    for pose in [
        crate::render::camera::RigPose::Nominal,
        crate::render::camera::RigPose::Exact,
    ] {
        let rig = crate::render::camera::rig_for_pose(&s, pose).unwrap();
        assert_eq!(rig.ring_px(), (600.0, 850.0), "{pose:?}");
        assert_eq!(rig.measurement.theta_out_min_deg, Some(7.0), "{pose:?}");
    }
    // It survives the round trip a sweep makes of its cases.
    let again = Scenario::from_toml_str(&s.to_toml_string().unwrap()).unwrap();
    assert_eq!(again.measurement, s.measurement);
}

#[test]
fn a_bad_measurement_setting_names_its_own_field() {
    let cases = [
        (
            "ring_width_px = -1.0",
            "measurement.ring_width_px",
            "(0, 100000)",
        ),
        // Past the farthest image corner the ring holds nothing.
        (
            "ring_inner_px = 5000.0",
            "measurement.ring_inner_px",
            "farthest image corner",
        ),
        (
            "theta_out_min_deg = 95.0",
            "measurement.theta_out_min_deg",
            "(0, 90)",
        ),
        (
            "granule_diameter_mm = 2.0",
            "measurement.granule_diameter_mm",
            "only with measurement.granule",
        ),
    ];
    for (line, field, allowed) in cases {
        let text = format!("{BASE}\n[measurement]\n{line}\n");
        let err = Scenario::from_toml_str(&text).unwrap_err();
        assert_eq!(named_fields(&err), [field], "{err}");
        assert!(err.to_string().contains(allowed), "{err}");
        let s: Scenario = toml::from_str(&text).unwrap();
        assert!(is_scenario_field(&s, field), "{err}");
    }
    let unknown = format!("{BASE}\n[measurement]\nring_outer_px = 5.0\n");
    let err = Scenario::from_toml_str(&unknown).unwrap_err().to_string();
    assert!(err.contains("ring_outer_px"), "{err}");
}
