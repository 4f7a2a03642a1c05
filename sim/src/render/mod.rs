//! Exposure rendering: what one camera frame of the spreader records.
//!
//! [`render_exposure`] renders exposure `index` of a scenario to a
//! grayscale image plus its ground truth ([`RenderedExposure`]); [`rig_for`]
//! gives the rig (calibration) file a user would write for the scenario's
//! camera and disc (a rig failure named by the scenario fields behind it).
//! The truth types are [`crate::truth`]'s, re-exported here. The pieces:
//! - [`camera`]: `[camera]` → `model::camera::{Lens, Camera}` (the one
//!   camera model) and → `model::rig::Rig`;
//! - [`rays`]: every pixel's line of sight on the ejection and background
//!   planes;
//! - [`background`]: the procedural tarpaulins and land;
//! - [`splat`]: the path sampler of moving sources (the streaks), and
//!   [`accumulate`]: their deposits, blurred and summed;
//! - [`lighting`]: spotlights and ambient light;
//! - [`scene`]: the static radiance (background, disc plate and hub, haze)
//!   and the turning vanes' blurred arcs;
//! - [`sensor`]: electrons → shot/read noise, full well, gain, bit depth.
//!
//! Derived seeds (exposures, noise, textures) are `model::seed::derive_seed`.
//!
//! The pixel value is the time integral of the irradiance over the open
//! shutter `[t₀, t₀ + T]` (docs/model.md §7): the static scene contributes its
//! radiance × T (less the time a vane hides it), each vane its radiance ×
//! the time it covers the pixel, each granule its flux × the time its image
//! covers the pixel, so a streak's brightness falls as 1/speed. Every
//! granule on a vane or in flight during the exposure is rendered,
//! including those that left before t₀ and those leaving just before
//! t₀ + T. A granule's footprint is a Gaussian whose variance is the PSF's
//! plus that of its projected disc (d²/16 per axis), taken at its ejection
//! point's depth; granules are too small and bright for their occlusion of
//! the background to matter and it is not modelled.
//!
//! Exposure `index` uses the scenario's granule population for index 0 and
//! an independent one (a seed derived from the scenario's seed and the
//! index) for the others; all start at `exposure.start_s`. The background
//! texture belongs to the scenario seed (the same tarpaulin in every
//! frame); the sensor noise to the exposure.

pub mod accumulate;
pub mod background;
pub mod camera;
pub mod lighting;
pub mod rays;
pub mod scene;
pub mod sensor;
pub mod splat;

use image::DynamicImage;
use model::camera::{Camera, RawPixel};
use model::rig::Rig;
use model::seed::derive_seed;
use nalgebra::{Point2, Point3};
use rayon::prelude::*;

use crate::error::Error;
use crate::physics::{self, Granule, TimeWindow};
use crate::references::rope::{Rope, ropes_for};
use crate::scenario::{Kind, Scenario};
/// The truth types live in [`crate::truth`]; `TruthFile` is render's file.
pub use crate::truth::{ExposureTruth, GranuleRecord, RenderTruth as TruthFile, StreakTruth};
use camera::{RigPose, camera_from_config, rig_for_pose};
use lighting::Lights;
use scene::{Background, DiscShape, RayGrid, VaneSweep};
use splat::{Accumulator, Footprint, sample_path};

/// A rendered exposure.
#[derive(Debug, Clone)]
pub struct RenderedExposure {
    /// `Luma8` for an 8-bit sensor, `Luma16` for 12 and 16 bits.
    pub image: DynamicImage,
    pub truth: ExposureTruth,
}

impl RenderedExposure {
    /// The image encoded as PNG (8- or 16-bit grayscale).
    pub fn png_bytes(&self) -> Result<Vec<u8>, Error> {
        let mut out = std::io::Cursor::new(Vec::new());
        self.image
            .write_to(&mut out, image::ImageFormat::Png)
            .map_err(|source| Error::Encode {
                what: "exposure.png".into(),
                source,
            })?;
        Ok(out.into_inner())
    }
}

/// The camera of a scenario.
pub fn camera_for(s: &Scenario) -> Camera {
    camera_from_config(&s.camera)
}

/// The rig file a user would write for the scenario's camera and disc,
/// validated; a failure names the scenario fields behind it (so
/// `Scenario::validate`, which calls this, guarantees a valid rig).
pub fn rig_for(s: &Scenario) -> Result<Rig, Error> {
    rig_for_pose(s, RigPose::Nominal)
}

/// The scenario whose granules exposure `index` shows.
pub fn scenario_for_exposure(s: &Scenario, index: usize) -> Scenario {
    let mut si = s.clone();
    if index > 0 {
        si.seed = derive_seed(s.seed, index as u64);
    }
    if s.exposure.start_spread_ms > 0.0 {
        // Its own stream, so the spread moves no other draw.
        let u = derive_seed(si.seed, START_SPREAD_SALT) as f64 / (u64::MAX as f64 + 1.0);
        si.exposure.start_s += u * s.exposure.start_spread_ms * 1e-3;
    }
    si
}

/// Salt of the stream of an exposure's opening time within
/// `exposure.start_spread_ms`.
const START_SPREAD_SALT: u64 = 0x57A7;

/// Renders exposure `index` of the scenario: granules of an `exposure` or
/// `impact-screen` scenario, ropes of a `rope` scenario.
pub fn render_exposure(s: &Scenario, index: usize) -> Result<RenderedExposure, Error> {
    s.validate()?;
    let si = scenario_for_exposure(s, index);
    match s.kind {
        Kind::Rope => {
            let ropes = ropes_for(s)?;
            Ok(render_scene(
                s,
                index,
                &[],
                &ropes,
                derive_seed(si.seed, 0x5E45),
            ))
        }
        Kind::Exposure | Kind::ImpactScreen => {
            let sim = physics::simulate(&si, TimeWindow::exposure(&si))?;
            Ok(render_scene(
                s,
                index,
                &sim.granules,
                &[],
                derive_seed(si.seed, 0x5E45),
            ))
        }
    }
}

/// Renders given granules (for benchmarks and callers that simulate
/// themselves) as exposure `index` of the scenario.
pub fn render_granules(s: &Scenario, index: usize, granules: &[Granule]) -> RenderedExposure {
    let si = scenario_for_exposure(s, index);
    render_scene(s, index, granules, &[], derive_seed(si.seed, 0x5E45))
}

/// Frame `k` of the scene without flow, as a trial's reference frame is
/// taken (a `--background` of `measure` and `spread`): no granules, no
/// dust haze (the dust comes with the flow), the exposure's duration and
/// lighting, and sensor noise of its own (frame `k` of a stream no
/// exposure draws from). The vanes stand where exposure 0 has them, on
/// the disc, within the inner edge of the ring the flow is measured in.
pub fn render_reference(s: &Scenario, k: usize) -> Result<RenderedExposure, Error> {
    s.validate()?;
    let mut still = s.clone();
    still.lighting.haze = 0.0;
    let seed = derive_seed(derive_seed(s.seed, REFERENCE_SALT), k as u64);
    Ok(render_scene(&still, 0, &[], &[], seed))
}

/// The stream of the reference frames' sensor noise.
const REFERENCE_SALT: u64 = 0x0BAC_F4A3;

/// Granules rendered per parallel batch: bounds the memory of the sample
/// lists while keeping both cores busy.
const BATCH: usize = 128;

/// A granule's deposits and truth, computed in parallel and applied in order.
struct GranuleSplats {
    footprint: Footprint,
    samples: Vec<(f32, f32, f32)>,
    streak: Option<StreakTruth>,
}

fn render_scene(
    s: &Scenario,
    index: usize,
    granules: &[Granule],
    ropes: &[Rope],
    noise_seed: u64,
) -> RenderedExposure {
    let cam = camera_for(s);
    let (w, h) = (cam.lens.width_px as usize, cam.lens.height_px as usize);
    let exposure = scenario_for_exposure(s, index).exposure;
    let t0 = exposure.start();
    let duration = exposure.duration();
    let lights = Lights::from_config(&s.lighting);
    let rays = RayGrid::new(&cam, s.background.depth_m).with_lights(&lights);
    let background = Background::new(&s.background, derive_seed(s.seed, 0xBAC6), 3.0);
    let disc = DiscShape {
        plate_radius_m: s.disc.vane_radius_m,
        hub_radius_m: 0.05_f64.min(0.5 * s.disc.inner_radius_m),
        plate_e_per_s: s.background.disc_e_per_s,
    };
    let scene = scene::static_radiance(
        &cam,
        &rays,
        &background,
        &lights,
        &disc,
        s.lighting.haze,
        derive_seed(s.seed, 0x4A2E),
    );
    let mut acc = Accumulator::new(w, h);
    let psf = s.camera.psf_sigma_px;
    // The static scene and the vanes (a rope scene is static: no vanes
    // sweep, and the ropes stand for the flight).
    let mut fixed: Vec<f64> = scene.iter().map(|l| l * duration).collect();
    if s.kind != Kind::Rope {
        let geom = s.vane_geometry();
        let rp = geom.offset_m();
        let sense = s.disc.sense;
        let sweep = VaneSweep {
            omega_rad_s: s.omega_rad_s(),
            offset_m: rp,
            cone_rad: geom.cone_rad,
            ell_inner_m: (s.disc.inner_radius_m.powi(2) - rp * rp).max(0.0).sqrt(),
            ell_tip_m: (geom.vane_radius_m.powi(2) - rp * rp).max(0.0).sqrt(),
            angles_at_open_rad: (0..s.disc.vane_count)
                .map(|i| sense.mirror_angle(physics::vane_angle_rad(s, i, t0)))
                .collect(),
            sense,
            width_m: s.lighting.vane_width_m,
            radiance_e_per_s: s.lighting.vane_e_per_s,
        };
        let (vanes, hidden) = scene::vane_exposure(&rays, &sweep, &lights, duration);
        for ((f, l), (v, hd)) in fixed.iter_mut().zip(&scene).zip(vanes.iter().zip(&hidden)) {
            *f = l * (duration - hd).max(0.0) + v;
        }
    }
    acc.add_image(psf, &fixed);
    drop(fixed);

    let f_px = 0.5 * (cam.lens.intrinsics.fx_px + cam.lens.intrinsics.fy_px);
    let mut records = Vec::with_capacity(granules.len());
    for batch in granules.chunks(BATCH) {
        let splats: Vec<GranuleSplats> = batch
            .par_iter()
            .map(|g| splat_granule(&cam, &lights, g, t0, duration, psf, f_px))
            .collect();
        for (g, sp) in batch.iter().zip(splats) {
            let mut layer = acc.layer(sp.footprint.layer);
            for (u, v, wgt) in &sp.samples {
                layer.deposit(
                    *u as f64,
                    *v as f64,
                    *wgt as f64,
                    sp.footprint.deposit_variance,
                );
            }
            records.push(GranuleRecord::new(g, sp.streak));
        }
    }
    let mut rope_truths = Vec::with_capacity(ropes.len());
    for rope in ropes {
        let e_axis = s.rope.as_ref().map(|r| r.brightness).unwrap_or(0.6) * s.sensor.full_well_e;
        let (fp, samples) = splat_rope(&cam, rope, e_axis, psf, f_px);
        let mut layer = acc.layer(fp.layer);
        for (u, v, wgt) in &samples {
            layer.deposit(*u, *v, *wgt, fp.deposit_variance);
        }
        rope_truths.push(rope.truth(&cam));
    }
    let electrons = acc.finish();
    let dn = sensor::digitize(&electrons, &cam.lens, &s.sensor, noise_seed);
    let image = sensor::to_image(
        &dn,
        cam.lens.width_px,
        cam.lens.height_px,
        s.sensor.bit_depth,
    );
    RenderedExposure {
        image,
        truth: ExposureTruth {
            index,
            t0_s: t0,
            duration_s: duration,
            granules: records,
            ropes: rope_truths,
        },
    }
}

/// Samples between two evaluations of a granule's flux (about 6 px).
const FLUX_EVERY: usize = 24;

/// The diameter of a sphere's image in pixels at camera depth `depth_m`.
fn image_diameter_px(diameter_m: f64, depth_m: f64, f_px: f64) -> f64 {
    diameter_m * f_px / depth_m.max(1e-6)
}

fn splat_granule(
    cam: &Camera,
    lights: &Lights,
    g: &Granule,
    t0: f64,
    duration: f64,
    psf: f64,
    f_px: f64,
) -> GranuleSplats {
    let e = Point3::from(nalgebra::Vector3::from(g.truth.ejection_point_m));
    let d_ref = image_diameter_px(g.diameter_m, cam.to_camera(&e).z, f_px);
    let sigma = (psf * psf + d_ref * d_ref / 16.0).sqrt();
    let footprint = Footprint::new(sigma);
    let t1 = t0 + duration;
    let ta = t0.max(g.t_pickup_s);
    let tb = t1.min(g.t_end_s());
    let mut samples = Vec::new();
    let mut first: Option<Point2<f64>> = None;
    let mut last: Option<Point2<f64>> = None;
    let area_k = std::f64::consts::FRAC_PI_4 * (g.diameter_m * f_px).powi(2);
    // The lighting and the depth vary over centimetres, the samples are a
    // quarter pixel (a quarter millimetre) apart: the flux is re-evaluated
    // every FLUX_EVERY samples rather than at each.
    let mut flux = 0.0;
    let mut since = FLUX_EVERY;
    let mut on_sample = |smp: &splat::PathSample| {
        if since >= FLUX_EVERY {
            let world = smp.world();
            let depth = cam.to_camera(&world).z;
            flux = lights.granule_radiance(&world, g.reflectance) * area_k / (depth * depth);
            since = 0;
        }
        since += 1;
        samples.push((smp.raw.x as f32, smp.raw.y as f32, (flux * smp.dt) as f32));
        if smp.t >= g.t_out_s && cam.lens.contains(RawPixel(smp.raw)) {
            if first.is_none() {
                first = Some(smp.raw);
            }
            last = Some(smp.raw);
        }
    };
    // The outlet is a kink of the path (the acceleration jumps): the vane
    // part and the flight are sampled separately.
    let margin = 3.0 * sigma + 2.0;
    let split = g.t_out_s.clamp(ta, tb.max(ta));
    sample_path(cam, |t| g.position_at(t), ta, split, margin, &mut on_sample);
    sample_path(cam, |t| g.position_at(t), split, tb, margin, &mut on_sample);
    let in_frame = |t: f64| {
        g.position_at(t)
            .and_then(|p| cam.project(&p))
            .filter(|q| cam.lens.contains(*q))
    };
    let streak = match (first, last) {
        (Some(f), Some(l)) => {
            let t_start = t0.max(g.t_out_s);
            let exact_start = in_frame(t_start);
            let exact_end = in_frame(tb);
            let start = exact_start.map(|q| q.0).unwrap_or(f);
            let end = exact_end.map(|q| q.0).unwrap_or(l);
            Some(StreakTruth {
                start_px: [start.x, start.y],
                end_px: [end.x, end.y],
                reaches_ejection_point: g.t_out_s >= t0 && exact_start.is_some(),
            })
        }
        _ => None,
    };
    GranuleSplats {
        footprint,
        samples,
        streak,
    }
}

/// A static rope: a line of Gaussian cross-section σ (PSF plus the rope's
/// projected width), with energy `e_axis · √(2π) σ` per pixel of image
/// length, so that it records `e_axis` electrons on its axis.
fn splat_rope(
    cam: &Camera,
    rope: &Rope,
    e_axis: f64,
    psf: f64,
    f_px: f64,
) -> (Footprint, Vec<(f64, f64, f64)>) {
    let d_px = image_diameter_px(rope.diameter_m, cam.to_camera(&rope.start_w).z, f_px);
    let sigma = (psf * psf + d_px * d_px / 16.0).sqrt();
    let fp = Footprint::new(sigma);
    let line_density = e_axis * (std::f64::consts::TAU).sqrt() * sigma;
    let mut samples = Vec::new();
    let at = |s: f64| Some(rope.start_w + rope.direction_w.into_inner() * s);
    sample_path(cam, at, 0.0, rope.length_m, 3.0 * sigma + 2.0, |smp| {
        // Image length of this sub-interval: the local scale |dq/ds| · ds.
        let ds = 1e-4;
        let a = rope.start_w + rope.direction_w.into_inner() * (smp.t - 0.5 * ds);
        let b = rope.start_w + rope.direction_w.into_inner() * (smp.t + 0.5 * ds);
        if let (Some(qa), Some(qb)) = (cam.project(&a), cam.project(&b)) {
            let len_px = (qb.0 - qa.0).norm() / ds * smp.dt;
            samples.push((smp.raw.x, smp.raw.y, line_density * len_px));
        }
    });
    (fp, samples)
}

#[cfg(test)]
mod tests;
