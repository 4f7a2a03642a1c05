//! The static scene and the turning vanes.
//!
//! - [`RayGrid`] (in `rays`): every pixel's line of sight, as its points in
//!   the ejection plane and in the background plane.
//! - [`Background`] (in `background`): procedural textures seeded from the
//!   scenario on the background plane below the disc.
//! - [`static_radiance`]: background lit by the ambient light and the
//!   spotlights' spill, the disc plate and hub (rasterised with tiny-skia
//!   from their projected outlines, anti-aliased), and the dust haze.
//! - [`vane_exposure`]: the specular vanes' blurred arcs, integrated in
//!   closed form: a point of the vane surface at horizontal distance ℓ along
//!   the vane is covered by a vane of width w for `w / (ω ℓ)` each time that
//!   vane sweeps past it, and that window is intersected with the shutter.

use std::f64::consts::TAU;

use model::camera::Camera;
use model::frame::Sense;
use nalgebra::{Point3, Vector2};
use tiny_skia::{FillRule, Paint, PathBuilder, Pixmap, Transform};

use crate::render::background::fbm;
use crate::render::lighting::Lights;
/// Re-exported: the scene's parts keep their `scene::` paths.
pub use crate::render::{background::Background, rays::RayGrid};

/// What the static scene needs of the disc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscShape {
    /// Radius of the disc plate (the vane tips), m.
    pub plate_radius_m: f64,
    /// Radius of the central hub, m.
    pub hub_radius_m: f64,
    /// Radiance of the plate, e⁻/s per pixel.
    pub plate_e_per_s: f64,
}

/// Coverage in [0, 1] of a world circle about the axle in the ejection
/// plane, rasterised with tiny-skia from its projected outline.
fn circle_mask(cam: &Camera, radius_m: f64, z_m: f64) -> Vec<f64> {
    let (w, h) = (cam.lens.width_px, cam.lens.height_px);
    let mut out = vec![0.0; (w * h) as usize];
    let Some(mut pixmap) = Pixmap::new(w, h) else {
        return out;
    };
    let mut pb = PathBuilder::new();
    let n = 720;
    let mut started = false;
    for i in 0..n {
        let a = i as f64 / n as f64 * TAU;
        let p = Point3::new(radius_m * a.cos(), radius_m * a.sin(), z_m);
        if let Some(q) = cam.project(&p) {
            // tiny-skia's pixel i spans [i, i + 1]; ours is centred on i.
            let (x, y) = ((q.0.x + 0.5) as f32, (q.0.y + 0.5) as f32);
            if started {
                pb.line_to(x, y);
            } else {
                pb.move_to(x, y);
                started = true;
            }
        }
    }
    pb.close();
    let Some(path) = pb.finish() else {
        return out;
    };
    let mut paint = Paint::default();
    paint.set_color_rgba8(255, 255, 255, 255);
    paint.anti_alias = true;
    pixmap.fill_path(
        &path,
        &paint,
        FillRule::Winding,
        Transform::identity(),
        None,
    );
    for (o, px) in out.iter_mut().zip(pixmap.data().chunks_exact(4)) {
        *o = px[3] as f64 / 255.0;
    }
    out
}

/// The static radiance of every pixel (e⁻/s): the lit background, the disc
/// plate and hub over it, and the dust haze in front.
pub fn static_radiance(
    cam: &Camera,
    rays: &RayGrid,
    background: &Background,
    lights: &Lights,
    disc: &DiscShape,
    haze: f64,
    seed: u64,
) -> Vec<f64> {
    let (w, h) = (rays.width(), rays.height());
    let plate = circle_mask(cam, disc.plate_radius_m, 0.0);
    let hub = circle_mask(cam, disc.hub_radius_m, 0.02);
    let f_px = 0.5 * (cam.lens.intrinsics.fx_px + cam.lens.intrinsics.fy_px);
    let cam_z = cam.centre_w().z;
    // The smooth parts of the texture and of the haze's dust clouds vary
    // over centimetres: evaluated on the grid, interpolated per pixel.
    let smooth = rays.node_values(|g, _| background.smooth_albedo(Vector2::new(g.x, g.y)));
    let clouds = rays.node_values(|_, p| {
        (0.5 + 0.5 * fbm(seed ^ 0xD057, Vector2::new(p.x, p.y), 0.15, 3)).max(0.0)
    });
    let fields = [
        rays.node_coordinate(false, 0),
        rays.node_coordinate(false, 1),
        rays.node_coordinate(true, 0),
        rays.node_coordinate(true, 1),
        rays.node_lighting().0,
        rays.node_lighting().1,
        smooth,
        clouds,
    ];
    let pixel_m = (cam_z + rays.depth_m()) / f_px;
    let mut out = vec![0.0; w * h];
    use rayon::prelude::*;
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let mut f = vec![vec![0.0; w]; fields.len()];
        for (field, buf) in fields.iter().zip(f.iter_mut()) {
            rays.upsample_row(field, y, buf);
        }
        for (x, o) in row.iter_mut().enumerate() {
            let i = y * w + x;
            let (gx, gy, px, py) = (f[0][x], f[1][x], f[2][x], f[3][x]);
            let (e_ground, e_plane) = (f[4][x], f[5][x]);
            let albedo = background.fine_albedo(Vector2::new(gx, gy), pixel_m, f[6][x]);
            let bg = albedo * e_ground;
            let r = (px * px + py * py).sqrt();
            // The disc plate: brushed steel, a little brighter toward the
            // rim where it rises toward the spotlights.
            let plate_l = disc.plate_e_per_s * (0.8 + 0.4 * (r / disc.plate_radius_m).min(1.0));
            let hub_l = 2.5 * disc.plate_e_per_s;
            let mut l = bg * (1.0 - plate[i]) + plate_l * plate[i];
            l = l * (1.0 - hub[i]) + hub_l * hub[i];
            if haze > 0.0 {
                // Dust scatters a small part of the spotlights' light toward
                // the camera, in patchy clouds over the flow.
                let scatter = 2e-4 * e_plane + 0.05 * lights.ambient;
                l += haze * scatter * f[7][x];
            }
            *o = l;
        }
    });
    out
}

/// The vanes' geometry and motion, in the model (counter-clockwise) frame.
#[derive(Debug, Clone, PartialEq)]
pub struct VaneSweep {
    pub omega_rad_s: f64,
    /// r_p, m.
    pub offset_m: f64,
    /// Cone angle Ω, radians.
    pub cone_rad: f64,
    /// Horizontal distance along the vane of the inner end and of the tip.
    pub ell_inner_m: f64,
    pub ell_tip_m: f64,
    /// Model-frame angle of each vane's h at the shutter's opening.
    pub angles_at_open_rad: Vec<f64>,
    /// The disc's sense: world points are mirrored into the model frame
    /// through it.
    pub sense: Sense,
    pub width_m: f64,
    pub radiance_e_per_s: f64,
}

/// The vanes' contribution to the exposure (electrons) and, per pixel, the
/// time during which a vane hides what lies behind it.
pub fn vane_exposure(
    rays: &RayGrid,
    sweep: &VaneSweep,
    lights: &Lights,
    duration_s: f64,
) -> (Vec<f64>, Vec<f64>) {
    let (w, h) = (rays.width(), rays.height());
    let mut energy = vec![0.0; w * h];
    let mut hidden = vec![0.0; w * h];
    let omega = sweep.omega_rad_s;
    let rev = TAU / omega;
    let tan_cone = sweep.cone_rad.tan();
    let rp = sweep.offset_m;
    let r_tip = (sweep.ell_tip_m.powi(2) + rp * rp).sqrt();
    // Specular glints: a vane's face lights up when it turns its normal
    // toward a spotlight.
    let spot_az: Vec<f64> = lights
        .spots
        .iter()
        .map(|s| {
            sweep
                .sense
                .mirror_angle(s.position_w.y.atan2(s.position_w.x))
        })
        .collect();
    let fields = [
        rays.node_coordinate(true, 0),
        rays.node_coordinate(true, 1),
        rays.node_coordinate(false, 0),
        rays.node_coordinate(false, 1),
    ];
    let depth = rays.depth_m();
    let reach2 = (1.3 * r_tip).powi(2);
    use rayon::prelude::*;
    energy
        .par_chunks_mut(w)
        .zip(hidden.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, (erow, hrow))| {
            let mut f = vec![vec![0.0; w]; fields.len()];
            for (field, buf) in fields.iter().zip(f.iter_mut()) {
                rays.upsample_row(field, y, buf);
            }
            for x in 0..w {
                let (ppx, ppy) = (f[0][x], f[1][x]);
                if ppx * ppx + ppy * ppy > reach2 {
                    continue;
                }
                // Find the vane surface z(ℓ) = (ℓ − ℓ_tip) tan Ω along the
                // line of sight: a contraction (the line of sight is steep,
                // the cone shallow), converged to far below a pixel in four
                // steps.
                let (dx, dy) = ((f[2][x] - ppx) / depth, (f[3][x] - ppy) / depth);
                let mut z = 0.0;
                let (mut qx, mut qy) = (ppx, ppy);
                let mut ell = 0.0;
                let mut ok = true;
                for _ in 0..4 {
                    qx = ppx - dx * z;
                    qy = ppy - dy * z;
                    let r2 = qx * qx + qy * qy;
                    if r2 <= rp * rp {
                        ok = false;
                        break;
                    }
                    ell = (r2 - rp * rp).sqrt();
                    z = (ell - sweep.ell_tip_m) * tan_cone;
                }
                if !ok || ell < sweep.ell_inner_m || ell > sweep.ell_tip_m {
                    continue;
                }
                let p = sweep.sense.mirror_point(Point3::new(qx, qy, 0.0));
                let (px, py) = (p.x, p.y);
                let r = (px * px + py * py).sqrt();
                let phi = py.atan2(px);
                // The vane line passes through this point when its h is at
                // angle β_c (p·t = r_p with t = k × h).
                let beta_c = phi - (rp / r).asin();
                let cross = sweep.width_m / (omega * ell);
                let mut hid = 0.0;
                for b0 in &sweep.angles_at_open_rad {
                    let tau0 = (beta_c - b0).rem_euclid(TAU) / omega;
                    let mut tau = tau0 - rev;
                    while tau - 0.5 * cross < duration_s {
                        let lo = (tau - 0.5 * cross).max(0.0);
                        let hi = (tau + 0.5 * cross).min(duration_s);
                        if hi > lo {
                            hid += hi - lo;
                        }
                        tau += rev;
                    }
                }
                if hid > 0.0 {
                    // The glint depends on the vane's orientation only,
                    // which is the same for every vane crossing here.
                    let glint = spot_az
                        .iter()
                        .map(|a| {
                            let d = (beta_c + 0.5 * std::f64::consts::PI - a).cos();
                            (-((1.0 - d.abs()) / 0.02)).exp()
                        })
                        .fold(0.0, f64::max);
                    erow[x] = sweep.radiance_e_per_s * (0.35 + 0.65 * glint) * hid;
                    hrow[x] = hid;
                }
            }
        });
    (energy, hidden)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::optics::LightingConfig;

    fn small_cam() -> Camera {
        crate::render::camera::small_test_camera()
    }

    #[test]
    fn vane_arc_energy_matches_closed_form() {
        // A flat radial vane (r_p = 0, Ω = 0) sweeping a quarter turn during
        // the shutter: a pixel it passes over gets L · w / (ω ℓ).
        let cam = small_cam();
        let rays = RayGrid::new(&cam, 0.8);
        let omega = 80.0;
        let duration = 0.25 * TAU / omega;
        let sweep = VaneSweep {
            omega_rad_s: omega,
            offset_m: 0.0,
            cone_rad: 0.0,
            ell_inner_m: 0.1,
            ell_tip_m: 0.4,
            angles_at_open_rad: vec![0.0],
            sense: Sense::Ccw,
            width_m: 0.01,
            radiance_e_per_s: 1e6,
        };
        let lights = Lights::from_config(&LightingConfig {
            spot_azimuths_deg: vec![],
            ..LightingConfig::default()
        });
        let (e, hidden) = vane_exposure(&rays, &sweep, &lights, duration);
        let mut checked = 0;
        for y in 0..200 {
            for x in 0..200 {
                let p = rays.plane_point(x, y);
                let (r, phi) = (p.x.hypot(p.y), p.y.atan2(p.x));
                if r > 0.12 && r < 0.38 && phi > 0.1 && phi < 1.45 {
                    let expect = 1e6 * 0.35 * 0.01 / (omega * r);
                    let got = e[y * 200 + x];
                    assert!((got - expect).abs() < 1e-6 * expect, "{got} vs {expect}");
                    assert!((hidden[y * 200 + x] - 0.01 / (omega * r)).abs() < 1e-12);
                    checked += 1;
                }
                if phi < -0.1 || r > 0.42 {
                    assert_eq!(e[y * 200 + x], 0.0);
                }
            }
        }
        assert!(checked > 1000);
    }
}
