//! The four fuzz targets. Each input either gives a result whose numbers are
//! finite or an error naming what is wrong.

use model::rig::{EXAMPLE_RIG, Rig};
use pipeline::{GrayImage, MeasureOptions, Measurement};
use sim::scenario::Scenario;
use toml::Table;

use crate::inputs::{Rng, key_names, mutate_image, mutate_toml};

pub const NAMES: [&str; 4] = ["scenario", "rig", "image", "measure"];

/// The shipped scenarios: the seeds of the scenario mutations.
const SCENARIOS: [&str; 5] = [
    include_str!("../../scenarios/paper-concave-kcl.toml"),
    include_str!("../../scenarios/flat-plastic-spheres.toml"),
    include_str!("../../scenarios/rope-concave.toml"),
    include_str!("../../scenarios/rope-steep.toml"),
    include_str!("../../scenarios/impact-screen-kcl.toml"),
];

/// Per-target state kept across inputs (parsed seeds, a scratch directory).
pub struct Context {
    target: String,
    scenarios: Vec<Table>,
    rig: Table,
    dir: std::path::PathBuf,
}

impl Context {
    pub fn new(target: &str) -> Context {
        let dir =
            std::env::temp_dir().join(format!("spreadcam-fuzz-{}-{target}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a scratch directory");
        Context {
            target: target.into(),
            scenarios: SCENARIOS
                .iter()
                .map(|s| s.parse().expect("shipped scenario"))
                .collect(),
            rig: EXAMPLE_RIG.parse().expect("example rig"),
            dir,
        }
    }

    /// Seconds one input may take: the bound for any command on an
    /// accepted input.
    pub fn time_limit_s(&self) -> f64 {
        60.0
    }

    /// Runs input `k`: `Ok(true)` when the input was accepted (and its
    /// result checked), `Ok(false)` when it was refused with a good error.
    pub fn run_one(&mut self, seed: u64, k: u64) -> Result<bool, String> {
        let mut rng = Rng::for_input(seed, k);
        match self.target.as_str() {
            "scenario" => self.scenario(&mut rng),
            "rig" => self.rig(&mut rng),
            "image" => self.image(&mut rng),
            "measure" => measure_random(&mut rng),
            other => Err(format!("unknown target {other}")),
        }
    }

    fn scenario(&mut self, rng: &mut Rng) -> Result<bool, String> {
        let base = rng.pick(&self.scenarios).clone();
        let (text, names) = mutate_toml(&base, rng);
        dump(&text);
        let s = match Scenario::from_toml_str(&text) {
            Ok(s) => s,
            Err(e) => return names_a_field(&e.to_string(), &names, &text).map(|()| false),
        };
        // A scenario that validates always renders: its rig validates, and
        // the granules of its window can be simulated (and, for some, the
        // exposure rendered) within the memory cap and the time limit.
        let rig = sim::render::rig_for(&s)
            .map_err(|e| format!("accepted scenario has no rig: {e}\n{text}"))?;
        rig.validate()
            .map_err(|e| format!("accepted scenario's rig is invalid: {e}\n{text}"))?;
        if rng.chance(0.2) {
            let window = sim::physics::TimeWindow::exposure(&s);
            if let Ok(sim) = sim::physics::simulate(&s, window) {
                for g in &sim.granules {
                    let t = &g.truth;
                    if !(t.speed.is_finite() && t.theta_out_deg.is_finite()) {
                        return Err(format!("non-finite truth {t:?}\n{text}"));
                    }
                }
            }
        }
        if rng.chance(0.02)
            && let Err(e) = sim::render::render_exposure(&s, 0)
            && e.to_string().trim().is_empty()
        {
            return Err(format!("render failed with an empty message\n{text}"));
        }
        Ok(true)
    }

    fn rig(&mut self, rng: &mut Rng) -> Result<bool, String> {
        let (text, names) = mutate_toml(&self.rig, rng);
        let rig = match Rig::from_toml_str(&text) {
            Ok(r) => r,
            Err(e) => return names_a_field(&e.to_string(), &names, &text).map(|()| false),
        };
        // An accepted rig measures an image of its size without trouble
        // (images up to 4 Mpx; larger ones are the image target's business).
        let (w, h) = (rig.image.width_px, rig.image.height_px);
        if (w as u64) * (h as u64) <= 4_000_000 && rng.chance(0.25) {
            let mut img = GrayImage::filled(w, h, 100.0);
            pipeline::synth::add_noise(&mut img, 5.0, rng.next_u64());
            check_measurement(
                pipeline::measure(&img, &rig, &MeasureOptions::default()),
                &text,
            )?;
        }
        Ok(true)
    }

    fn image(&mut self, rng: &mut Rng) -> Result<bool, String> {
        let (w, h) = (1 + rng.below(48) as u32, 1 + rng.below(48) as u32);
        let mut bytes = encode_random(w, h, rng);
        let mutated = rng.chance(0.9);
        if mutated {
            mutate_image(&mut bytes, rng);
        }
        let path = self.dir.join("input.img");
        std::fs::write(&path, &bytes).map_err(|e| format!("writing the input: {e}"))?;
        if std::env::var_os("FUZZ_DUMP").is_some_and(|v| v == "1") {
            let copy = std::env::temp_dir().join("spreadcam-fuzz-image.img");
            eprintln!("--- input written to {} ---", copy.display());
            let _ = std::fs::write(copy, &bytes);
        }
        // Half the time as `measure` loads it: against the rig's size.
        let with_rig = rng.chance(0.5);
        let loaded = if with_rig {
            pipeline::load_image_for(&path, w, h)
        } else {
            pipeline::load_image(&path)
        };
        if !mutated && let Err(e) = &loaded {
            return Err(format!("a valid {w} × {h} image was refused: {e}"));
        }
        match loaded {
            Ok(img) if with_rig && (img.width, img.height) != (w, h) => Err(format!(
                "loaded {} × {} for a rig of {w} × {h}",
                img.width, img.height
            )),
            Ok(img) => {
                if img.data.len() != img.width as usize * img.height as usize {
                    return Err(format!(
                        "decoded {} values for {} × {}",
                        img.data.len(),
                        img.width,
                        img.height
                    ));
                }
                Ok(true)
            }
            Err(e) if e.to_string().trim().is_empty() => Err("an empty error message".into()),
            Err(_) => Ok(false),
        }
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// With `FUZZ_DUMP=1`, the input's text on stderr (to reproduce one input).
fn dump(text: &str) {
    if std::env::var_os("FUZZ_DUMP").is_some_and(|v| v == "1") {
        eprintln!("--- input ---\n{text}\n---");
    }
}

/// An error must name a field the input holds (a key of the file, or the
/// position and key that TOML's parser quotes).
fn names_a_field(message: &str, names: &[String], text: &str) -> Result<(), String> {
    if names.iter().any(|n| message.contains(n.as_str())) {
        Ok(())
    } else {
        Err(format!(
            "the error names no field of the input: {message:?}\n--- input ---\n{text}"
        ))
    }
}

/// A small image in one of the formats a user may bring: 8- or 16-bit gray
/// PNG or TIFF, 32-bit float gray TIFF, or RGB PNG.
fn encode_random(w: u32, h: u32, rng: &mut Rng) -> Vec<u8> {
    use image::{DynamicImage, ImageBuffer, ImageFormat, Luma, Rgb};
    let n = (w * h) as usize;
    let img = match rng.below(4) {
        0 => DynamicImage::ImageLuma8(ImageBuffer::<Luma<u8>, _>::from_fn(w, h, |_, _| {
            Luma([rng.next_u64() as u8])
        })),
        1 => DynamicImage::ImageLuma16(ImageBuffer::<Luma<u16>, _>::from_fn(w, h, |_, _| {
            Luma([rng.next_u64() as u16])
        })),
        2 => DynamicImage::ImageRgb8(ImageBuffer::<Rgb<u8>, _>::from_fn(w, h, |_, _| {
            Rgb([rng.next_u64() as u8, 7, 200])
        })),
        _ => {
            let v: Vec<f32> = (0..n).map(|_| rng.uniform(0.0, 1.0) as f32).collect();
            DynamicImage::ImageRgb32F(ImageBuffer::from_fn(w, h, |x, y| {
                let p = v[(y * w + x) as usize];
                Rgb([p, p, p])
            }))
        }
    };
    let format = if matches!(img, DynamicImage::ImageRgb32F(_)) || rng.chance(0.4) {
        ImageFormat::Tiff
    } else {
        ImageFormat::Png
    };
    let mut out = std::io::Cursor::new(Vec::new());
    let img = if format == ImageFormat::Png && matches!(img, DynamicImage::ImageRgb32F(_)) {
        DynamicImage::ImageLuma16(img.to_luma16())
    } else {
        img
    };
    img.write_to(&mut out, format)
        .expect("encoding a small image");
    out.into_inner()
}

/// A random small rig (every field within its documented range) and a
/// random image: noise, lines, extreme values, non-finite pixels.
fn measure_random(rng: &mut Rng) -> Result<bool, String> {
    let (w, h) = (16 + rng.below(145) as u32, 16 + rng.below(145) as u32);
    let f = rng.uniform(20.0, 400.0);
    let pitch = 9e-6;
    let text = format!(
        "[image]\nwidth_px = {w}\nheight_px = {h}\n\
         [camera]\nfx_px = {f}\nfy_px = {fy}\ncx_px = {cx}\ncy_px = {cy}\n\
         dist = [{k1}, {k2}, 0.0, 0.0, 0.0]\npixel_pitch_m = {pitch}\nfocal_length_m = {fl}\n\
         height_above_ejection_plane_m = {hgt}\n\
         [disc]\ncenter_px = [{au}, {av}]\nspeed_rpm = {rpm}\nsense = \"{sense}\"\n\
         vane_radius_m = {rv}\nvane_pitch_deg = {alpha}\ncone_angle_deg = {cone}\n",
        fy = f * rng.uniform(0.98, 1.02),
        cx = rng.uniform(0.0, w as f64),
        cy = rng.uniform(0.0, h as f64),
        k1 = rng.uniform(-0.3, 0.3),
        k2 = rng.uniform(-0.05, 0.05),
        fl = f * pitch,
        hgt = rng.uniform(0.05, 5.0),
        au = rng.uniform(-2.0 * w as f64, 3.0 * w as f64),
        av = rng.uniform(-2.0 * h as f64, 3.0 * h as f64),
        rpm = rng.uniform(1.0, 20_000.0),
        sense = if rng.chance(0.5) { "ccw" } else { "cw" },
        rv = rng.uniform(0.01, 5.0),
        alpha = rng.uniform(-60.0, 60.0),
        cone = rng.uniform(0.0, 44.9),
    );
    let rig = match Rig::from_toml_str(&text) {
        Ok(r) => r,
        // Ranges that depend on each other (the vane circle within the
        // image) are refused with a field name.
        Err(e) => {
            return names_a_field(&e.to_string(), &key_names(&text.parse().unwrap()), &text)
                .map(|()| false);
        }
    };
    let mut img = GrayImage::filled(w, h, rng.uniform(0.0, 1000.0) as f32);
    for _ in 0..rng.below(6) {
        let a = [rng.uniform(0.0, w as f64), rng.uniform(0.0, h as f64)];
        let b = [rng.uniform(0.0, w as f64), rng.uniform(0.0, h as f64)];
        pipeline::synth::draw_line(
            &mut img,
            a,
            b,
            rng.uniform(0.5, 3.0),
            rng.uniform(-500.0, 3000.0),
        );
    }
    if rng.chance(0.5) {
        pipeline::synth::add_noise(&mut img, rng.uniform(0.0, 50.0), rng.next_u64());
    }
    let special = rng.chance(0.2);
    if special {
        for _ in 0..1 + rng.below(4) {
            let i = rng.below(img.data.len());
            img.data[i] = *rng.pick(&[
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
                1e30,
                -1e30,
                f32::MAX,
            ]);
        }
    }
    let result = pipeline::measure(&img, &rig, &MeasureOptions::default());
    let non_finite = img.data.iter().any(|v| !v.is_finite());
    if non_finite && result.is_ok() {
        return Err(format!(
            "an image with non-finite pixels was measured without an error\n{text}"
        ));
    }
    check_measurement(result, &text)
}

/// A measurement is an error with a message, or a result whose numbers are
/// all finite.
fn check_measurement(
    result: Result<Measurement, pipeline::Error>,
    text: &str,
) -> Result<bool, String> {
    let m = match result {
        Ok(m) => m,
        Err(e) if e.to_string().trim().is_empty() => return Err("an empty error message".into()),
        Err(_) => return Ok(false),
    };
    for t in &m.trajectories {
        let xs = [
            t.theta_vane_deg,
            t.theta_out_deg,
            t.omega_out_deg,
            t.v_r,
            t.v_t,
            t.v_k,
            t.speed,
            t.rho_px,
            t.theta_t_deg,
            t.rms_px,
        ];
        if xs.iter().any(|x| !x.is_finite()) {
            return Err(format!("a trajectory with non-finite values {t:?}\n{text}"));
        }
    }
    Ok(true)
}
