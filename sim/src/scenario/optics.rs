//! Scenario sections for the camera, lighting, background, sensor and the
//! two physical references (`[camera]`, `[lighting]`, `[background]`,
//! `[sensor]`, `[rope]`, `[impact_screen]`).
//!
//! Every section is optional in a scenario file and every field has a
//! default: the defaults describe the paper's rig (a 1008 × 1018 px
//! monochrome camera with an 8.5 mm lens, 9 µm pixels, about 1 m above the
//! ejection plane, sitting above the outgoing flow), four spotlights 10 cm
//! above the disc and ambient laboratory light, a dark plastic tarpaulin
//! and an 8-bit sensor. [`validate_sections`] (in `checks`) checks every field and names
//! the offending one (`camera.height_m`, `sensor.bit_depth`, …).

use serde::{Deserialize, Serialize};

/// The sections' checks live with the scenario's other checks.
pub use super::checks::{validate_optics, validate_sections};

/// `[camera]`: the lens (OpenCV camera matrix and distortion), its pose in
/// the world, and the optical blur.
///
/// The pose is the optical centre's position (horizontal offset from the
/// axle and height above the ejection plane Π) and an attitude about the
/// nominal straight-down one (`model::camera::Attitude`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Sensor width, pixels.
    pub width_px: u32,
    /// Sensor height, pixels.
    pub height_px: u32,
    /// Focal length, metres.
    pub focal_length_m: f64,
    /// Pixel pitch (square pixels), metres.
    pub pixel_pitch_m: f64,
    /// Principal point column; default the sensor centre `(width − 1) / 2`.
    pub cx_px: Option<f64>,
    /// Principal point row; default the sensor centre `(height − 1) / 2`.
    pub cy_px: Option<f64>,
    /// OpenCV distortion `[k1, k2, p1, p2, k3]`; default a mild barrel.
    pub dist: [f64; 5],
    /// Height of the optical centre above the ejection plane Π, metres.
    pub height_m: f64,
    /// World x of the optical centre (horizontal offset from the axle), metres.
    pub offset_x_m: f64,
    /// World y of the optical centre, metres. The default puts the camera
    /// above the outgoing flow on the −y side, so the disc centre images
    /// near the top edge of the frame and the spreading sector fills it.
    pub offset_y_m: f64,
    /// Tilt about the camera x axis, degrees.
    pub tilt_x_deg: f64,
    /// Tilt about the camera y axis, degrees.
    pub tilt_y_deg: f64,
    /// Roll about the optical axis, degrees.
    pub roll_deg: f64,
    /// Standard deviation of the Gaussian optical blur (lens PSF), pixels.
    pub psf_sigma_px: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            width_px: 1008,
            height_px: 1018,
            focal_length_m: 8.5e-3,
            pixel_pitch_m: 9e-6,
            cx_px: None,
            cy_px: None,
            dist: [-0.08, 0.01, 0.0, 0.0, 0.0],
            height_m: 1.0,
            offset_x_m: -0.2,
            offset_y_m: -0.4,
            tilt_x_deg: 0.0,
            tilt_y_deg: 0.0,
            roll_deg: 0.0,
            psf_sigma_px: 0.6,
        }
    }
}

/// Ambient light besides the spotlights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Ambient {
    /// Spotlights only: a dark room.
    None,
    /// Indoor daylight through windows: bright and diffuse, lowering contrast.
    Daylight,
    /// The laboratory's electric lighting (the paper's Figs. 12 and 13).
    #[default]
    Laboratory,
}

impl Ambient {
    /// Irradiance of a white Lambertian surface under this light, expressed
    /// as the signal it produces at the sensor, electrons per second per pixel.
    pub fn white_e_per_s(self) -> f64 {
        match self {
            Ambient::None => 0.0,
            Ambient::Daylight => 1.0e6,
            Ambient::Laboratory => 4.0e5,
        }
    }
}

/// `[lighting]`: four spotlights about 10 cm above the disc with horizontal
/// beams aimed across the spreading sector, ambient light, dust haze and
/// the specular vanes.
///
/// Radiances are expressed directly as the signal they produce at the
/// sensor (electrons per second per pixel of image covered), so the sensor
/// section needs no separate sensitivity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LightingConfig {
    /// Ambient light: `none`, `daylight` or `laboratory`.
    pub ambient: Ambient,
    /// Azimuths of the spotlights about the axle (world, from +x toward +y), degrees.
    pub spot_azimuths_deg: Vec<f64>,
    /// Horizontal distance of the spotlights from the axle, metres.
    pub spot_radius_m: f64,
    /// Height of the spotlights above the ejection plane, metres.
    pub spot_height_m: f64,
    /// Horizontal half-width (1/e² of the intensity) of each spotlight's
    /// beam, degrees.
    pub spot_beam_half_angle_deg: f64,
    /// Vertical half-width of the beams, degrees: narrow, so the lamps
    /// light the granules near the ejection plane and spill little on the
    /// background below.
    pub spot_beam_vertical_half_angle_deg: f64,
    /// Radiance of a white granule 1 m in front of one spotlight, on its
    /// axis: electrons per second per covered pixel.
    pub spot_white_e_per_s_at_1m: f64,
    /// Shortest distance used in the spotlights' inverse-square law, metres
    /// (a real lamp is not a point source).
    pub spot_min_distance_m: f64,
    /// Dust haze in the spreading sector: a veil of scattered light over the
    /// flow, as a fraction of the ambient-lit white level (0: clear air).
    pub haze: f64,
    /// Radiance of the specular vanes, electrons per second per covered pixel.
    pub vane_e_per_s: f64,
    /// Width of a vane seen from above (its top edge and lit face), metres.
    pub vane_width_m: f64,
}

impl Default for LightingConfig {
    fn default() -> Self {
        LightingConfig {
            ambient: Ambient::Laboratory,
            spot_azimuths_deg: vec![-150.0, -115.0, -65.0, -30.0],
            spot_radius_m: 1.1,
            spot_height_m: 0.1,
            spot_beam_half_angle_deg: 40.0,
            spot_beam_vertical_half_angle_deg: 15.0,
            spot_white_e_per_s_at_1m: 3.0e7,
            spot_min_distance_m: 0.25,
            haze: 0.15,
            vane_e_per_s: 5.0e6,
            vane_width_m: 0.012,
        }
    }
}

/// The backgrounds of the paper's experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BackgroundKind {
    /// A dark plastic tarpaulin: the high-contrast case.
    #[default]
    DarkPlastic,
    /// A creased canvas tarpaulin (the paper's Fig. 12).
    Canvas,
    /// Light land scattered with white particles (the paper's Fig. 13).
    Land,
}

impl BackgroundKind {
    /// The name used in scenario files and `docs/exposure-<name>.png`.
    pub fn name(self) -> &'static str {
        match self {
            BackgroundKind::DarkPlastic => "dark-plastic",
            BackgroundKind::Canvas => "canvas",
            BackgroundKind::Land => "land",
        }
    }
}

/// `[background]`: what lies under the disc, procedural from the seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BackgroundConfig {
    /// `dark-plastic`, `canvas` or `land`.
    pub kind: BackgroundKind,
    /// Depth of the background plane below the ejection plane, metres.
    pub depth_m: f64,
    /// Mean albedo of the background; default by kind (0.06, 0.45, 0.42).
    pub albedo: Option<f64>,
    /// Radiance of the disc plate, electrons per second per pixel.
    pub disc_e_per_s: f64,
}

impl Default for BackgroundConfig {
    fn default() -> Self {
        BackgroundConfig {
            kind: BackgroundKind::DarkPlastic,
            depth_m: 0.8,
            albedo: None,
            disc_e_per_s: 3.0e4,
        }
    }
}

impl BackgroundConfig {
    /// The mean albedo, explicit or the kind's default.
    pub fn mean_albedo(&self) -> f64 {
        self.albedo.unwrap_or(match self.kind {
            BackgroundKind::DarkPlastic => 0.06,
            BackgroundKind::Canvas => 0.45,
            BackgroundKind::Land => 0.42,
        })
    }
}

/// `[sensor]`: photoelectrons to digital numbers.
///
/// The signal in electrons gets Poisson shot noise, is clipped at the full
/// well, gets Gaussian read noise and the dark offset, and is divided by the
/// gain and rounded to `bit_depth` bits. 8-bit images are written as 8-bit
/// PNG; 12- and 16-bit images as 16-bit PNG, a 12-bit value `n` being
/// stored as `16 n` (scaled to the full 16-bit range, as most 12-bit
/// cameras' 16-bit output does).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// 8, 12 or 16.
    pub bit_depth: u32,
    /// Full-well capacity, electrons.
    pub full_well_e: f64,
    /// Read noise, electrons RMS.
    pub read_noise_e: f64,
    /// Dark offset (pedestal) added before quantisation, electrons.
    pub dark_offset_e: f64,
    /// Electrons per digital number; default `full_well_e / (2^bit_depth − 1)`.
    pub gain_e_per_dn: Option<f64>,
    /// Strength of the natural cos⁴ vignetting: 0 none, 1 full cos⁴.
    pub vignetting: f64,
    /// Poisson shot noise on (a noiseless sensor helps tests).
    pub shot_noise: bool,
}

impl Default for SensorConfig {
    fn default() -> Self {
        SensorConfig {
            bit_depth: 8,
            full_well_e: 20000.0,
            read_noise_e: 12.0,
            dark_offset_e: 300.0,
            gain_e_per_dn: None,
            vignetting: 0.5,
            shot_noise: true,
        }
    }
}

impl SensorConfig {
    /// Largest digital number.
    pub fn max_dn(&self) -> f64 {
        ((1u64 << self.bit_depth) - 1) as f64
    }

    /// Electrons per digital number.
    pub fn gain(&self) -> f64 {
        self.gain_e_per_dn
            .unwrap_or(self.full_well_e / self.max_dn())
    }
}

/// `[rope]`: the rope model (`kind = "rope"` scenarios). Static tightened
/// ropes stand for trajectories: each starts at a simulated vane tip at
/// vane location `theta_vane_deg[i]` and leaves it at the set horizontal
/// outlet angle `theta_out_deg` and at the vertical angle Ω_out that the
/// disc's cone angle implies (docs/model.md §4, eq. 6). One scenario is one cone
/// angle; the shipped pair `scenarios/rope-*.toml` gives the two vertical
/// angles of the paper's check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RopeConfig {
    /// Horizontal outlet angle of every rope, from the tangent, degrees.
    pub theta_out_deg: f64,
    /// Vane locations (polar angle of the ejection point in the world), degrees.
    pub theta_vane_deg: Vec<f64>,
    /// Rope diameter, metres.
    pub diameter_m: f64,
    /// Rope length from the vane tip, metres.
    pub length_m: f64,
    /// Signal on the rope's axis as a fraction of the full well.
    pub brightness: f64,
}

impl Default for RopeConfig {
    fn default() -> Self {
        RopeConfig {
            theta_out_deg: 35.0,
            theta_vane_deg: vec![200.0, 225.0, 250.0, 275.0],
            diameter_m: 0.003,
            length_m: 0.8,
            brightness: 0.6,
        }
    }
}

/// `[impact_screen]`: the carbon-paper impact screen, a vertical cylinder
/// about the axle covering an angular sector and a band of heights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImpactScreenConfig {
    /// Horizontal radius of the screen about the axle, metres.
    pub radius_m: f64,
    /// Lowest point of the screen relative to the ejection plane, metres.
    pub z_min_m: f64,
    /// Highest point of the screen relative to the ejection plane, metres.
    pub z_max_m: f64,
    /// Start of the screen's angular extent (world azimuth), degrees.
    pub azimuth_min_deg: f64,
    /// End of the screen's angular extent, degrees (> `azimuth_min_deg`).
    pub azimuth_max_deg: f64,
    /// Number of granules thrown at the screen.
    pub granules: usize,
}

impl Default for ImpactScreenConfig {
    fn default() -> Self {
        ImpactScreenConfig {
            radius_m: 0.6,
            z_min_m: -0.3,
            z_max_m: 0.4,
            azimuth_min_deg: -180.0,
            azimuth_max_deg: 0.0,
            granules: 400,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        validate_optics(
            &CameraConfig::default(),
            &LightingConfig::default(),
            &BackgroundConfig::default(),
            &SensorConfig::default(),
            Some(&RopeConfig::default()),
            Some(&ImpactScreenConfig::default()),
        )
        .unwrap();
    }

    #[test]
    fn bad_fields_are_named() {
        let cam = CameraConfig {
            height_m: -1.0,
            ..CameraConfig::default()
        };
        let err = validate_optics(
            &cam,
            &LightingConfig::default(),
            &BackgroundConfig::default(),
            &SensorConfig::default(),
            None,
            None,
        )
        .unwrap_err();
        assert!(err.to_string().contains("camera.height_m"), "{err}");
        let sensor = SensorConfig {
            bit_depth: 10,
            ..SensorConfig::default()
        };
        let err = validate_optics(
            &CameraConfig::default(),
            &LightingConfig::default(),
            &BackgroundConfig::default(),
            &sensor,
            None,
            None,
        )
        .unwrap_err();
        assert!(err.to_string().contains("sensor.bit_depth"), "{err}");
        assert!(err.to_string().contains("8, 12 or 16"), "{err}");
    }

    #[test]
    fn sections_parse_from_toml_with_defaults() {
        let cam: CameraConfig = toml::from_str("width_px = 200\nheight_px = 100").unwrap();
        assert_eq!(cam.width_px, 200);
        assert_eq!(cam.focal_length_m, 8.5e-3);
        let bg: BackgroundConfig = toml::from_str("kind = \"canvas\"").unwrap();
        assert_eq!(bg.kind, BackgroundKind::Canvas);
        let l: LightingConfig = toml::from_str("ambient = \"none\"").unwrap();
        assert_eq!(l.ambient, Ambient::None);
        assert!(toml::from_str::<CameraConfig>("bogus = 1").is_err());
    }
}
