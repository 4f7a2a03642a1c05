//! Procedural backgrounds seeded from the scenario, defined in world
//! coordinates on the background plane below the disc, so the camera's
//! distortion and perspective apply to them like to everything else: a dark
//! plastic tarpaulin, a creased canvas tarpaulin, light land scattered with
//! white particles.

use std::f64::consts::TAU;

use model::seed::mix64;
use nalgebra::Vector2;

use crate::scenario::optics::{BackgroundConfig, BackgroundKind};

/// Integer hash to [0, 1): the basis of the seeded procedural textures
/// (SplitMix64's finaliser over the seed and both lattice coordinates).
fn hash01(seed: u64, a: i64, b: i64) -> f64 {
    let z = mix64(
        seed ^ (a as u64).wrapping_mul(model::seed::GOLDEN_GAMMA)
            ^ (b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F),
    );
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
pub(crate) fn fbm(seed: u64, p: Vector2<f64>, scale_m: f64, octaves: u32) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;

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
