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
