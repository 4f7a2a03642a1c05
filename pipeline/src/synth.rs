//! Synthetic test images made analytically, for the pipeline's own tests,
//! benchmark and examples (the pipeline never depends on the simulator).
//!
//! Lines are drawn with a Gaussian cross-profile about an exact segment;
//! noise and clutter come from the workspace's small deterministic
//! generator ([`model::seed::SplitMix`], with [`normal`] for Gaussian
//! deviates), so every image is a pure function of its seed.
//! [`spreader_exposure`] draws streaks radiating as a spreader's do, for the
//! benchmark and end-to-end tests.

use model::seed::SplitMix;

use crate::gray::GrayImage;

/// A standard normal deviate from two uniforms of `rng` (Box–Muller, the
/// cosine branch).
pub fn normal(rng: &mut SplitMix) -> f64 {
    let u1 = rng.uniform().max(1e-300);
    let u2 = rng.uniform();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Adds a bright line along the segment `p0 → p1` (pixel coordinates, pixel
/// centres at integers): `amplitude · exp(−d² / 2σ²)` with `d` the distance
/// to the segment.
pub fn draw_line(img: &mut GrayImage, p0: [f64; 2], p1: [f64; 2], sigma: f64, amplitude: f64) {
    let (w, h) = (img.width as i64, img.height as i64);
    let reach = 4.0 * sigma + 1.0;
    let x0 = (p0[0].min(p1[0]) - reach).floor().max(0.0) as i64;
    let x1 = (p0[0].max(p1[0]) + reach).ceil().min((w - 1) as f64) as i64;
    let y0 = (p0[1].min(p1[1]) - reach).floor().max(0.0) as i64;
    let y1 = (p0[1].max(p1[1]) + reach).ceil().min((h - 1) as f64) as i64;
    let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
    let len2 = (dx * dx + dy * dy).max(1e-300);
    let inv = 1.0 / (2.0 * sigma * sigma);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (px, py) = (x as f64 - p0[0], y as f64 - p0[1]);
            let t = ((px * dx + py * dy) / len2).clamp(0.0, 1.0);
            let (ex, ey) = (px - t * dx, py - t * dy);
            let d2 = ex * ex + ey * ey;
            if d2 < reach * reach {
                img.data[(y * w + x) as usize] += (amplitude * (-d2 * inv).exp()) as f32;
            }
        }
    }
}

/// Adds white Gaussian noise of standard deviation `sigma`.
pub fn add_noise(img: &mut GrayImage, sigma: f64, seed: u64) {
    let mut rng = SplitMix(seed ^ 0x5eed_0000_0000_0001);
    for p in img.data.iter_mut() {
        *p += (sigma * normal(&mut rng)) as f32;
    }
}

/// Adds smooth clutter: a sum of `waves` random plane waves (wavelengths
/// 8–80 px) and `blobs` Gaussian blobs (σ 3–15 px), peak-to-peak about
/// `amplitude`: the texture of a tarpaulin or of soil, without any straight
/// thin bright line.
pub fn add_clutter(img: &mut GrayImage, amplitude: f64, waves: usize, blobs: usize, seed: u64) {
    let mut rng = SplitMix(seed ^ 0xc1u64.rotate_left(40));
    let (w, h) = (img.width as usize, img.height as usize);
    let mut comps = Vec::new();
    for _ in 0..waves {
        let lambda = 8.0 + 72.0 * rng.uniform();
        let dir = std::f64::consts::TAU * rng.uniform();
        let phase = std::f64::consts::TAU * rng.uniform();
        let k = std::f64::consts::TAU / lambda;
        comps.push((k * dir.cos(), k * dir.sin(), phase));
    }
    let wave_amp = amplitude / (2.0 * (waves.max(1) as f64).sqrt());
    for y in 0..h {
        for x in 0..w {
            let mut s = 0.0;
            for &(kx, ky, ph) in &comps {
                s += (kx * x as f64 + ky * y as f64 + ph).cos();
            }
            img.data[y * w + x] += (wave_amp * s) as f32;
        }
    }
    for _ in 0..blobs {
        let cx = rng.uniform() * w as f64;
        let cy = rng.uniform() * h as f64;
        let sg = 3.0 + 12.0 * rng.uniform();
        let a = amplitude * (rng.uniform() - 0.3);
        let r = (4.0 * sg) as i64;
        for y in (cy as i64 - r).max(0)..(cy as i64 + r).min(h as i64) {
            for x in (cx as i64 - r).max(0)..(cx as i64 + r).min(w as i64) {
                let d2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
                img.data[y as usize * w + x as usize] += (a * (-d2 / (2.0 * sg * sg)).exp()) as f32;
            }
        }
    }
}

/// One drawn streak of [`spreader_exposure`], in ideal pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Streak {
    /// Normal angle θ_T (seen from above, ccw) and distance ρ of the line.
    pub theta_t: f64,
    pub rho: f64,
    /// First and last point along the motion, ideal pixels.
    pub start: [f64; 2],
    pub end: [f64; 2],
}

/// A spreader-like exposure through `lens`: `n` streaks leaving the vane
/// circle (radius `r_vane_px` about `center_ideal`, ideal pixels) at
/// apparent outlet angles in `theta_out_range` (radians, from the tangent)
/// for a ccw disc seen from above, each starting between the vane circle
/// and 60 px along the line beyond it and 0.6–1 × `length` px long, drawn
/// straight in ideal pixels and mapped through the lens distortion, on a
/// textured, noisy background.
#[allow(clippy::too_many_arguments)]
pub fn spreader_exposure(
    lens: &model::camera::Lens,
    center_ideal: [f64; 2],
    r_vane_px: f64,
    n: usize,
    theta_out_range: (f64, f64),
    length: f64,
    seed: u64,
) -> (GrayImage, Vec<Streak>) {
    use model::camera::IdealPixel;
    let mut img = GrayImage::filled(lens.width_px, lens.height_px, 40.0);
    add_clutter(&mut img, 20.0, 6, 40, seed);
    let mut rng = SplitMix(seed);
    let mut streaks = Vec::with_capacity(n);
    for _ in 0..n {
        let vane = std::f64::consts::TAU * rng.uniform();
        let th_o = theta_out_range.0 + (theta_out_range.1 - theta_out_range.0) * rng.uniform();
        // Seen from above the ejection point is at polar angle `vane` and the
        // line's normal at θ_T = vane − θ_o (eq. 11).
        let theta_t = vane - th_o;
        let rho = r_vane_px * th_o.cos();
        let (n_x, n_y) = (theta_t.cos(), theta_t.sin());
        let (d_x, d_y) = (-n_y, n_x);
        let lam0 = r_vane_px * th_o.sin() + 60.0 * rng.uniform();
        let lam1 = lam0 + length * (0.6 + 0.4 * rng.uniform());
        let ideal = |lam: f64| {
            let (x, y) = (rho * n_x + lam * d_x, rho * n_y + lam * d_y);
            [center_ideal[0] + x, center_ideal[1] - y]
        };
        let steps = ((lam1 - lam0) / 4.0).ceil().max(1.0) as usize;
        let pts: Vec<[f64; 2]> = (0..=steps)
            .map(|k| {
                let q = ideal(lam0 + (lam1 - lam0) * k as f64 / steps as f64);
                let r = lens
                    .raw_from_ideal(IdealPixel(nalgebra::Point2::new(q[0], q[1])))
                    .0;
                [r.x, r.y]
            })
            .collect();
        let amp = 25.0 + 35.0 * rng.uniform();
        draw_polyline(&mut img, &pts, 0.9 + 0.4 * rng.uniform(), amp);
        streaks.push(Streak {
            theta_t,
            rho,
            start: ideal(lam0),
            end: ideal(lam1),
        });
    }
    add_noise(&mut img, 2.0, seed);
    (img, streaks)
}

/// Adds a bright curve through the vertices `pts` with a Gaussian
/// cross-profile about the polyline (distance to the nearest segment), so a
/// densely sampled curve — e.g. the distorted image of a straight line — is
/// drawn without bright joints.
pub fn draw_polyline(img: &mut GrayImage, pts: &[[f64; 2]], sigma: f64, amplitude: f64) {
    if pts.len() < 2 {
        return;
    }
    let (w, h) = (img.width as i64, img.height as i64);
    let reach = 4.0 * sigma + 1.0;
    let (mut bx0, mut by0, mut bx1, mut by1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for p in pts {
        bx0 = bx0.min(p[0]);
        by0 = by0.min(p[1]);
        bx1 = bx1.max(p[0]);
        by1 = by1.max(p[1]);
    }
    let x0 = (bx0 - reach).floor().max(0.0) as i64;
    let y0 = (by0 - reach).floor().max(0.0) as i64;
    let x1 = (bx1 + reach).ceil().min((w - 1) as f64) as i64;
    let y1 = (by1 + reach).ceil().min((h - 1) as f64) as i64;
    if x1 < x0 || y1 < y0 {
        return;
    }
    let bw = (x1 - x0 + 1) as usize;
    let mut d2min = vec![f64::INFINITY; bw * (y1 - y0 + 1) as usize];
    for s in pts.windows(2) {
        let (p0, p1) = (s[0], s[1]);
        let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
        let len2 = (dx * dx + dy * dy).max(1e-300);
        let sx0 = ((p0[0].min(p1[0]) - reach).floor() as i64).max(x0);
        let sx1 = ((p0[0].max(p1[0]) + reach).ceil() as i64).min(x1);
        let sy0 = ((p0[1].min(p1[1]) - reach).floor() as i64).max(y0);
        let sy1 = ((p0[1].max(p1[1]) + reach).ceil() as i64).min(y1);
        for y in sy0..=sy1 {
            for x in sx0..=sx1 {
                let (px, py) = (x as f64 - p0[0], y as f64 - p0[1]);
                let t = ((px * dx + py * dy) / len2).clamp(0.0, 1.0);
                let d2 = (px - t * dx).powi(2) + (py - t * dy).powi(2);
                let k = (y - y0) as usize * bw + (x - x0) as usize;
                if d2 < d2min[k] {
                    d2min[k] = d2;
                }
            }
        }
    }
    let inv = 1.0 / (2.0 * sigma * sigma);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let d2 = d2min[(y - y0) as usize * bw + (x - x0) as usize];
            if d2 < reach * reach {
                img.data[(y * w + x) as usize] += (amplitude * (-d2 * inv).exp()) as f32;
            }
        }
    }
}
