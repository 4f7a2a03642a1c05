//! The static scene and the turning vanes.
//!
//! - [`RayGrid`]: every pixel's line of sight, as its points in the ejection
//!   plane and in the background plane (exact on a coarse grid, bilinear in
//!   between: lines of sight vary smoothly across the sensor).
//! - [`Background`]: procedural textures seeded from the scenario, defined
//!   in world coordinates on the background plane below the disc, so the
//!   camera's distortion and perspective apply to them like to everything
//!   else: a dark plastic tarpaulin, a creased canvas tarpaulin, light land
//!   scattered with white particles.
//! - [`static_radiance`]: background lit by the ambient light and the
//!   spotlights' spill, the disc plate and hub (rasterised with tiny-skia
//!   from their projected outlines, anti-aliased), and the dust haze.
//! - [`vane_exposure`]: the specular vanes' blurred arcs, integrated in
//!   closed form: a point of the vane surface at horizontal distance ℓ along
//!   the vane is covered by a vane of width w for `w / (ω ℓ)` each time that
//!   vane sweeps past it, and that window is intersected with the shutter.

use std::f64::consts::TAU;

use model::camera::{Camera, RawPixel};
use nalgebra::{Point2, Point3, Vector2};
use tiny_skia::{FillRule, Paint, PathBuilder, Pixmap, Transform};

use crate::render::camera::ray_to_plane;
use crate::render::lighting::Lights;
use crate::scenario::optics::{BackgroundConfig, BackgroundKind};

/// Grid step of [`RayGrid`], pixels.
const GRID_STEP: usize = 8;

/// Lines of sight of every pixel.
#[derive(Debug, Clone)]
pub struct RayGrid {
    width: usize,
    height: usize,
    gw: usize,
    /// Ejection-plane point per grid node.
    plane: Vec<Point3<f64>>,
    /// Lighting per grid node: horizontal irradiance of the background and
    /// the spotlights' irradiance in the ejection plane (for the haze).
    light: Vec<[f64; 2]>,
    /// Background-plane point per grid node.
    ground: Vec<Point3<f64>>,
    depth_m: f64,
}

impl RayGrid {
    /// Lines of sight of `cam`, meeting the ejection plane z = 0 and the
    /// background plane z = −`depth_m`.
    pub fn new(cam: &Camera, depth_m: f64) -> Self {
        let (w, h) = (cam.lens.width_px as usize, cam.lens.height_px as usize);
        let gw = w / GRID_STEP + 2;
        let gh = h / GRID_STEP + 2;
        let mut plane = Vec::with_capacity(gw * gh);
        let mut ground = Vec::with_capacity(gw * gh);
        for gy in 0..gh {
            for gx in 0..gw {
                let raw = RawPixel(Point2::new(
                    (gx * GRID_STEP) as f64,
                    (gy * GRID_STEP) as f64,
                ));
                // A camera tilted so far that a line of sight misses a plane
                // is rejected by the scenario's ranges; fall back to a far
                // point rather than fail.
                let far = Point3::new(1e3, 1e3, 0.0);
                plane.push(ray_to_plane(cam, raw, 0.0).unwrap_or(far));
                ground.push(ray_to_plane(cam, raw, -depth_m).unwrap_or(far));
            }
        }
        RayGrid {
            width: w,
            height: h,
            gw,
            plane,
            ground,
            light: Vec::new(),
            depth_m,
        }
    }

    /// Evaluates the lighting at the grid nodes; it varies over tens of
    /// centimetres, so the renderer interpolates it between nodes.
    pub fn with_lights(mut self, lights: &Lights) -> Self {
        self.light = self
            .ground
            .iter()
            .zip(&self.plane)
            .map(|(g, p)| [lights.horizontal_irradiance(g), lights.spot_irradiance(p)])
            .collect();
        self
    }

    /// Evaluates `f` at every grid node: `f(ground point, plane point)`.
    pub fn node_values(&self, f: impl Fn(&Point3<f64>, &Point3<f64>) -> f64 + Sync) -> Vec<f64> {
        use rayon::prelude::*;
        self.ground
            .par_iter()
            .zip(&self.plane)
            .map(|(g, p)| f(g, p))
            .collect()
    }

    /// Bilinear interpolation of node `values` along row `y`, into `out`
    /// (one value per pixel): the fast path for whole-image fields.
    pub fn upsample_row(&self, values: &[f64], y: usize, out: &mut [f64]) {
        let gy = y / GRID_STEP;
        let fy = (y % GRID_STEP) as f64 / GRID_STEP as f64;
        let top = &values[gy * self.gw..(gy + 1) * self.gw];
        let bottom = &values[(gy + 1) * self.gw..(gy + 2) * self.gw];
        let column: Vec<f64> = top
            .iter()
            .zip(bottom)
            .map(|(a, b)| a + (b - a) * fy)
            .collect();
        for (x, o) in out.iter_mut().enumerate() {
            let gx = x / GRID_STEP;
            let fx = (x % GRID_STEP) as f64 / GRID_STEP as f64;
            *o = column[gx] + (column[gx + 1] - column[gx]) * fx;
        }
    }

    /// One coordinate of the plane points (`plane = true`) or of the ground
    /// points at every node (`axis` 0 for x, 1 for y).
    pub fn node_coordinate(&self, plane: bool, axis: usize) -> Vec<f64> {
        let pts = if plane { &self.plane } else { &self.ground };
        pts.iter().map(|p| p[axis]).collect()
    }

    /// The background and ejection-plane irradiances at every node.
    pub fn node_lighting(&self) -> (Vec<f64>, Vec<f64>) {
        (
            self.light.iter().map(|l| l[0]).collect(),
            self.light.iter().map(|l| l[1]).collect(),
        )
    }

    /// The depth of the background plane below the ejection plane, m.
    pub fn depth_m(&self) -> f64 {
        self.depth_m
    }

    /// Bilinear interpolation at pixel (x, y) of values at the grid nodes.
    pub fn interpolate(&self, values: &[f64], x: usize, y: usize) -> f64 {
        let (gx, gy) = (x / GRID_STEP, y / GRID_STEP);
        let fx = (x % GRID_STEP) as f64 / GRID_STEP as f64;
        let fy = (y % GRID_STEP) as f64 / GRID_STEP as f64;
        let i = gy * self.gw + gx;
        let a = values[i] * (1.0 - fx) + values[i + 1] * fx;
        let b = values[i + self.gw] * (1.0 - fx) + values[i + self.gw + 1] * fx;
        a * (1.0 - fy) + b * fy
    }

    fn interp(&self, grid: &[Point3<f64>], x: usize, y: usize) -> Point3<f64> {
        let (gx, gy) = (x / GRID_STEP, y / GRID_STEP);
        let fx = (x % GRID_STEP) as f64 / GRID_STEP as f64;
        let fy = (y % GRID_STEP) as f64 / GRID_STEP as f64;
        let i = gy * self.gw + gx;
        let a = grid[i].coords * (1.0 - fx) + grid[i + 1].coords * fx;
        let b = grid[i + self.gw].coords * (1.0 - fx) + grid[i + self.gw + 1].coords * fx;
        Point3::from(a * (1.0 - fy) + b * fy)
    }

    /// Where pixel (x, y)'s line of sight meets the ejection plane.
    pub fn plane_point(&self, x: usize, y: usize) -> Point3<f64> {
        self.interp(&self.plane, x, y)
    }

    /// Where pixel (x, y)'s line of sight meets the background plane.
    pub fn ground_point(&self, x: usize, y: usize) -> Point3<f64> {
        self.interp(&self.ground, x, y)
    }

    /// The point at height `z` on pixel (x, y)'s line of sight (straight
    /// between its plane and ground points).
    pub fn point_at_height(&self, x: usize, y: usize, z: f64) -> Point3<f64> {
        let a = self.plane_point(x, y);
        let b = self.ground_point(x, y);
        a + (b - a) * (z / -self.depth_m)
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }
}

/// Integer hash to [0, 1): the basis of the seeded procedural textures.
fn hash01(seed: u64, a: i64, b: i64) -> f64 {
    let mut z = seed
        ^ (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth value noise in [−1, 1] with unit lattice spacing.
fn value_noise(seed: u64, x: f64, y: f64) -> f64 {
    let (xf, yf) = (x.floor(), y.floor());
    let (ix, iy) = (xf as i64, yf as i64);
    let (fx, fy) = (x - xf, y - yf);
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(fx), s(fy));
    let v = |i: i64, j: i64| 2.0 * hash01(seed, i, j) - 1.0;
    let a = v(ix, iy) * (1.0 - sx) + v(ix + 1, iy) * sx;
    let b = v(ix, iy + 1) * (1.0 - sx) + v(ix + 1, iy + 1) * sx;
    a * (1.0 - sy) + b * sy
}

/// Fractal noise: `octaves` octaves of value noise from `scale_m`, halving
/// amplitude and wavelength each octave; roughly in [−1, 1].
fn fbm(seed: u64, p: Vector2<f64>, scale_m: f64, octaves: u32) -> f64 {
    let mut sum = 0.0;
    let mut amp = 0.5;
    let mut freq = 1.0 / scale_m;
    for o in 0..octaves {
        sum += amp * value_noise(seed.wrapping_add(o as u64 * 7919), p.x * freq, p.y * freq);
        amp *= 0.5;
        freq *= 2.0;
    }
    sum * 1.07
}

/// A crease of the canvas tarpaulin: a ridge along a segment.
#[derive(Debug, Clone, Copy)]
struct Crease {
    a: Vector2<f64>,
    dir: Vector2<f64>,
    length: f64,
    width: f64,
    strength: f64,
}

/// A white particle on the land.
#[derive(Debug, Clone, Copy)]
struct Particle {
    centre: Vector2<f64>,
    radius: f64,
}

/// A procedural background: its albedo at any point of the background plane.
#[derive(Debug, Clone)]
pub struct Background {
    kind: BackgroundKind,
    seed: u64,
    albedo: f64,
    creases: Vec<Crease>,
    /// Particles bucketed on a square grid of `cell_m`.
    cell_m: f64,
    particle_cells: std::collections::HashMap<(i64, i64), Vec<Particle>>,
}

impl Background {
    /// The background of `cfg`, its random features drawn from `seed` over
    /// the square `[-extent_m, extent_m]²`.
    pub fn new(cfg: &BackgroundConfig, seed: u64, extent_m: f64) -> Self {
        let mut creases = Vec::new();
        let mut particle_cells: std::collections::HashMap<(i64, i64), Vec<Particle>> =
            std::collections::HashMap::new();
        let cell_m = 0.02;
        let mut counter = 0i64;
        let mut next = |k: i64| {
            counter += 1;
            hash01(seed ^ 0xC0FFEE, counter, k)
        };
        match cfg.kind {
            BackgroundKind::DarkPlastic => {
                // A few long, soft folds: plastic sheeting is smooth.
                for _ in 0..6 {
                    creases.push(random_crease(
                        &mut next,
                        extent_m,
                        (0.6, 1.6),
                        (0.01, 0.03),
                        (0.1, 0.25),
                    ));
                }
            }
            BackgroundKind::Canvas => {
                for _ in 0..70 {
                    creases.push(random_crease(
                        &mut next,
                        extent_m,
                        (0.1, 0.8),
                        (0.002, 0.008),
                        (0.2, 0.5),
                    ));
                }
            }
            BackgroundKind::Land => {
                // About 500 white particles per m² (2–8 mm clods and stones).
                let area = (2.0 * extent_m).powi(2);
                let n = (500.0 * area) as usize;
                for _ in 0..n {
                    let x = (2.0 * next(1) - 1.0) * extent_m;
                    let y = (2.0 * next(2) - 1.0) * extent_m;
                    let radius = 0.001 + 0.003 * next(3).powi(2);
                    let key = ((x / cell_m).floor() as i64, (y / cell_m).floor() as i64);
                    particle_cells.entry(key).or_default().push(Particle {
                        centre: Vector2::new(x, y),
                        radius,
                    });
                }
            }
        }
        Background {
            kind: cfg.kind,
            seed,
            albedo: cfg.mean_albedo(),
            creases,
            cell_m,
            particle_cells,
        }
    }

    /// Albedo at a point `(x, y)` of the background plane; `pixel_m` is
    /// the size of a pixel there, used to anti-alias small features.
    pub fn albedo_at(&self, p: Vector2<f64>, pixel_m: f64) -> f64 {
        self.fine_albedo(p, pixel_m, self.smooth_albedo(p))
    }

    /// The slowly varying part of the albedo (features over 4 cm), which
    /// the renderer evaluates on a coarse grid.
    pub fn smooth_albedo(&self, p: Vector2<f64>) -> f64 {
        match self.kind {
            BackgroundKind::DarkPlastic => {
                let broad = fbm(self.seed, p, 0.35, 3);
                let sheen = fbm(self.seed ^ 0x51, p, 0.08, 2);
                self.albedo * (1.0 + 0.25 * broad + 0.08 * sheen)
            }
            BackgroundKind::Canvas => self.albedo * (1.0 + 0.22 * fbm(self.seed, p, 0.25, 3)),
            BackgroundKind::Land => self.albedo * (1.0 + 0.3 * fbm(self.seed, p, 0.3, 4)),
        }
    }

    /// The albedo from its smooth part and the fine features at `p`
    /// (creases, the canvas's grain, clods and white particles).
    pub fn fine_albedo(&self, p: Vector2<f64>, pixel_m: f64, smooth: f64) -> f64 {
        match self.kind {
            BackgroundKind::DarkPlastic => smooth * (1.0 + self.crease_shading(p, pixel_m)),
            BackgroundKind::Canvas => {
                let fine = fbm(self.seed ^ 0x77, p, 0.01, 2);
                (smooth * (1.0 + 0.08 * fine) * (1.0 + self.crease_shading(p, pixel_m)))
                    .clamp(0.0, 1.0)
            }
            BackgroundKind::Land => {
                let clods = fbm(self.seed ^ 0x99, p, 0.015, 3);
                let soil = smooth * (1.0 + 0.2 * clods);
                let white = self.particle_cover(p, pixel_m);
                (soil * (1.0 - white) + 0.92 * white).clamp(0.0, 1.0)
            }
        }
    }

    /// Relative shading of the creases at `p`: a crease is a ridge whose
    /// lit side is brighter and shadowed side darker (a derivative-of-
    /// Gaussian profile across it), fading out at its ends.
    fn crease_shading(&self, p: Vector2<f64>, pixel_m: f64) -> f64 {
        let mut s = 0.0;
        for c in &self.creases {
            let d = p - c.a;
            let along = d.dot(&c.dir);
            if along < -3.0 * c.width || along > c.length + 3.0 * c.width {
                continue;
            }
            let across = d.x * -c.dir.y + d.y * c.dir.x;
            let w = c.width.max(pixel_m);
            let x = across / w;
            if x.abs() > 4.0 {
                continue;
            }
            let t = (along / c.length).clamp(0.0, 1.0);
            let fade = (std::f64::consts::PI * t).sin();
            s += c.strength * fade * 1.65 * x * (-x * x).exp();
        }
        s.clamp(-0.8, 1.5)
    }

    /// Fraction of the area about `p` covered by white particles.
    fn particle_cover(&self, p: Vector2<f64>, pixel_m: f64) -> f64 {
        let (cx, cy) = (
            (p.x / self.cell_m).floor() as i64,
            (p.y / self.cell_m).floor() as i64,
        );
        let mut cover: f64 = 0.0;
        for dy in -1..=1 {
            for dx in -1..=1 {
                if let Some(list) = self.particle_cells.get(&(cx + dx, cy + dy)) {
                    for q in list {
                        let d = (p - q.centre).norm();
                        // Linear ramp one pixel wide across the edge.
                        let c = ((q.radius - d) / pixel_m + 0.5).clamp(0.0, 1.0);
                        cover = cover.max(c);
                    }
                }
            }
        }
        cover
    }
}

fn random_crease(
    next: &mut impl FnMut(i64) -> f64,
    extent_m: f64,
    length: (f64, f64),
    width: (f64, f64),
    strength: (f64, f64),
) -> Crease {
    let a = Vector2::new(
        (2.0 * next(10) - 1.0) * extent_m,
        (2.0 * next(11) - 1.0) * extent_m,
    );
    let ang = next(12) * TAU;
    let lerp = |r: (f64, f64), u: f64| r.0 + (r.1 - r.0) * u;
    let sign = if next(13) < 0.5 { -1.0 } else { 1.0 };
    Crease {
        a,
        dir: Vector2::new(ang.cos(), ang.sin()),
        length: lerp(length, next(14)),
        width: lerp(width, next(15)),
        strength: sign * lerp(strength, next(16)),
    }
}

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
    /// −1 for a clockwise disc (world y mirrored into the model frame).
    pub mirror: f64,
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
        .map(|s| s.position_w.y.atan2(s.position_w.x) * sweep.mirror)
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
                let (px, py) = (qx, sweep.mirror * qy);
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
    use crate::render::camera::camera_from_config;
    use crate::scenario::optics::{CameraConfig, LightingConfig};

    fn small_cam() -> Camera {
        camera_from_config(&CameraConfig {
            width_px: 200,
            height_px: 200,
            pixel_pitch_m: 9e-6 * 1008.0 / 200.0,
            offset_y_m: 0.0,
            ..CameraConfig::default()
        })
    }

    #[test]
    fn ray_grid_points_project_back_to_their_pixels() {
        let cam = small_cam();
        let rays = RayGrid::new(&cam, 0.8);
        for (x, y) in [(0, 0), (13, 101), (199, 199), (77, 3)] {
            for p in [
                rays.plane_point(x, y),
                rays.ground_point(x, y),
                rays.point_at_height(x, y, -0.3),
            ] {
                let q = cam.project(&p).unwrap().0;
                assert!(
                    (q.x - x as f64).abs() < 0.02 && (q.y - y as f64).abs() < 0.02,
                    "{x},{y}: {q}"
                );
            }
        }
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
            mirror: 1.0,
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

    #[test]
    fn backgrounds_differ_and_are_seeded() {
        for kind in [
            BackgroundKind::DarkPlastic,
            BackgroundKind::Canvas,
            BackgroundKind::Land,
        ] {
            let cfg = BackgroundConfig {
                kind,
                ..BackgroundConfig::default()
            };
            let a = Background::new(&cfg, 1, 1.5);
            let b = Background::new(&cfg, 1, 1.5);
            let c = Background::new(&cfg, 2, 1.5);
            let pts: Vec<Vector2<f64>> = (0..500)
                .map(|i| Vector2::new(i as f64 * 0.003 - 0.7, 0.2))
                .collect();
            let va: Vec<f64> = pts.iter().map(|p| a.albedo_at(*p, 0.002)).collect();
            let vb: Vec<f64> = pts.iter().map(|p| b.albedo_at(*p, 0.002)).collect();
            let vc: Vec<f64> = pts.iter().map(|p| c.albedo_at(*p, 0.002)).collect();
            assert_eq!(va, vb);
            assert_ne!(va, vc);
            let mean = va.iter().sum::<f64>() / va.len() as f64;
            assert!(
                (mean - cfg.mean_albedo()).abs() < 0.5 * cfg.mean_albedo(),
                "{kind:?} mean {mean}"
            );
            assert!(va.iter().all(|v| (0.0..=1.0).contains(v)));
        }
    }
}
