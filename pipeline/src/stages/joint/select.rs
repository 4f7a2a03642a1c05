//! How many ridges a bundle holds: the penalised choice among fits of
//! candidate ridge sets (BIC), each fitted jointly by [`super::fit`].
//!
//! From the bundle's current lines, the candidates are: each line removed
//! (a blend or a spurious line); each line doubled, as two parallel ridges
//! ±[`DOUBLE_OFFSET_PX`] apart or two crossing at ±[`DOUBLE_ANGLE_DEG`]
//! about its middle (two streaks the extraction took for one); and each
//! line whose fitted amplitude steps along its length split there, or
//! doubled over its brighter part (a second streak joining or leaving:
//! one streak's brightness varies smoothly with its speed). The best
//! candidate replaces the current set when its BIC is lower by
//! [`BIC_MARGIN`] and every ridge in it carries light.

use nalgebra::Vector2;

use super::super::extract::{Refinement, principal_axis};
use super::super::profile::MIN_SLICES;
use super::super::{FramePoint, PolarLine};
use super::fit::{Fit, NG, Window, centre, fit};
use super::strip::{Cut, Seed, Track, assign};

/// Offset of the two parallel ridges a line is doubled into, pixels.
pub const DOUBLE_OFFSET_PX: f64 = 0.75;
/// Half the angle between the two crossing ridges a line is doubled
/// into, degrees.
pub const DOUBLE_ANGLE_DEG: f64 = 0.75;
/// A BIC this much lower is needed to change the ridge set: the rendered
/// and real cross profiles are not exact Gaussians, and a ridge's worth of
/// local amplitudes could otherwise soak up the misfit of another.
pub const BIC_MARGIN: f64 = 25.0;
/// A ridge carries light when its median amplitude is at least this
/// share of the brightest ridge's in the bundle.
pub const MIN_AMPLITUDE_SHARE: f64 = 0.2;
/// A relative step of a ridge's amplitude (between the medians of its two
/// parts) that proposes a split.
pub const STEP_RATIO: f64 = 0.3;
/// Most ridges in one bundle.
pub const MAX_RIDGES: usize = 6;
/// Iterations of one joint fit.
pub const MAX_ITER: usize = 40;
/// Rounds of the candidate search.
const ROUNDS: usize = 3;
/// The start width of every ridge, samples.
pub const WIDTH0: f64 = 1.3;

/// A bundle's samples: the windows its original lines cut, with their
/// slice indices.
pub type Data = (Vec<Window>, Vec<i64>);

/// One fitted ridge set: the seeds, which original line each came from,
/// the windows it was fitted on and the fit.
#[derive(Debug, Clone)]
pub struct Model {
    pub seeds: Vec<Seed>,
    pub origin: Vec<Option<usize>>,
    pub windows: Vec<Window>,
    /// Slice index of each window.
    pub at: Vec<i64>,
    pub fit: Fit,
}

/// Median of a list (NaN when empty).
fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

impl Model {
    /// The ridge set `seeds` fitted jointly on `cut`; `None` when the fit
    /// fails or a ridge has fewer than [`MIN_SLICES`] windows.
    pub fn fit(
        cut: &Cut,
        data: &Data,
        seeds: Vec<Seed>,
        origin: Vec<Option<usize>>,
    ) -> Option<Model> {
        let tracks: Vec<Track> = seeds.iter().map(|s| cut.track(s)).collect();
        let windows = assign(&data.0, &data.1, &tracks);
        let at = data.1.clone();
        let start = vec![[0.0, 0.0, 0.0, WIDTH0]; seeds.len()];
        for j in 0..seeds.len() {
            let n = windows
                .iter()
                .filter(|w| w.active.iter().any(|a| a.ridge == j))
                .count();
            if n < MIN_SLICES {
                return None;
            }
        }
        let fit = fit(&windows, &start, MAX_ITER)?;
        Some(Model {
            seeds,
            origin,
            windows,
            at,
            fit,
        })
    }

    /// Ridge `j`'s amplitudes, in slice order, with their window indices.
    pub fn amplitudes(&self, j: usize) -> Vec<(usize, f64)> {
        self.windows
            .iter()
            .enumerate()
            .filter_map(|(i, w)| {
                let q = w.active.iter().position(|a| a.ridge == j)?;
                Some((i, self.fit.params.local[i][q + 1]))
            })
            .collect()
    }

    /// Every ridge carries light (see [`MIN_AMPLITUDE_SHARE`]).
    pub fn all_lit(&self) -> bool {
        let med: Vec<f64> = (0..self.seeds.len())
            .map(|j| median(self.amplitudes(j).into_iter().map(|x| x.1).collect()))
            .collect();
        let top = med.iter().copied().fold(0.0, f64::max);
        top > 0.0 && med.iter().all(|&m| m >= MIN_AMPLITUDE_SHARE * top)
    }

    /// Ridge `j`'s samples: the fitted centre at each of its windows with
    /// the centre's precision (its Fisher information alone, from the
    /// window's amplitude and the fit's noise), dropping the windows where
    /// the ridge is dark; `global` overrides the fitted track (for the
    /// covariance's differences).
    pub fn samples(&self, cut: &Cut, j: usize, global: &[f64; NG]) -> Vec<FramePoint> {
        let amps = self.amplitudes(j);
        let med = median(amps.iter().map(|x| x.1).collect());
        let var = self.fit.noise_var().max(1e-300);
        let s = global[3];
        amps.iter()
            .filter(|&&(_, a)| a > MIN_AMPLITUDE_SHARE * med)
            .map(|&(i, a)| {
                let w = &self.windows[i];
                let act = w.active.iter().find(|x| x.ridge == j).unwrap();
                let c = centre(global, act);
                let info: f64 = (0..w.y.len())
                    .map(|x| {
                        let d = w.x0 + x as f64 - c;
                        let e = (-0.5 * d * d / (s * s)).exp();
                        (a * e * d / (s * s)).powi(2)
                    })
                    .sum();
                FramePoint {
                    pos: cut.frame_point(self.at[i], c),
                    w: info / var,
                    normal: None,
                }
            })
            .collect()
    }

    /// Ridge `j`'s line: the principal axis of its samples.
    pub fn line(&self, cut: &Cut, j: usize) -> Option<PolarLine> {
        axis(&self.samples(cut, j, &self.fit.params.global[j]))
    }
}

/// The weighted principal axis of samples.
pub fn axis(s: &[FramePoint]) -> Option<PolarLine> {
    let idx: Vec<usize> = (0..s.len()).collect();
    match principal_axis(s, &idx) {
        Refinement::Refined(l) => Some(l),
        Refinement::Failed(_) => None,
    }
}

/// The line of normal angle θ_T + `dt` through `line`'s point at λ `mid`,
/// with the λ range `lam` of `line` carried over (by projection).
fn rotated(s: &Seed, dt: f64, offset: f64) -> Seed {
    let mid = 0.5 * (s.lam.0 + s.lam.1);
    let p = s.line.line.point_at(mid).0 + s.line.line.normal.into_inner() * offset;
    let th = s.line.theta_t + dt;
    let n = Vector2::new(th.cos(), th.sin());
    let line = PolarLine::new(th, p.coords.dot(&n));
    let along = |l: f64| line.line.along(s.line.line.point_at(l));
    Seed {
        line,
        lam: (along(s.lam.0), along(s.lam.1)),
    }
}

/// Where ridge `j`'s amplitude steps: the split (as a λ of its seed) into
/// two runs of at least [`MIN_SLICES`] windows whose medians differ most,
/// when they differ by [`STEP_RATIO`] of the larger; and whether the
/// brighter run is the one after the split.
fn step(m: &Model, cut: &Cut, j: usize) -> Option<(f64, bool)> {
    let amps = m.amplitudes(j);
    let n = amps.len();
    if n < 2 * MIN_SLICES {
        return None;
    }
    let mut best: Option<(f64, usize, bool)> = None;
    for i in (MIN_SLICES..=n - MIN_SLICES).step_by(4) {
        let a = median(amps[..i].iter().map(|x| x.1).collect());
        let b = median(amps[i..].iter().map(|x| x.1).collect());
        let r = (a - b).abs() / a.max(b);
        if r > STEP_RATIO && best.is_none_or(|x| r > x.0) {
            best = Some((r, i, b > a));
        }
    }
    let (_, i, later) = best?;
    let (wi, _) = amps[i];
    let act = m.windows[wi].active.iter().find(|a| a.ridge == j)?;
    let g = &m.fit.params.global[j];
    let p = cut.frame_point(m.at[wi], centre(g, act));
    Some((m.seeds[j].line.line.along(p), later))
}

/// The candidate ridge sets from model `m` (its ridges re-seeded at their
/// fitted lines), with their origins.
fn candidates(m: &Model, cut: &Cut) -> Vec<(Vec<Seed>, Vec<Option<usize>>)> {
    let k = m.seeds.len();
    let seeds: Vec<Seed> = (0..k)
        .map(|j| Seed {
            line: m.line(cut, j).unwrap_or(m.seeds[j].line),
            lam: m.seeds[j].lam,
        })
        .collect();
    let mut out = Vec::new();
    let with = |j: usize, new: &[Seed]| {
        let mut s = seeds.clone();
        let mut o = m.origin.clone();
        s.remove(j);
        o.remove(j);
        s.extend_from_slice(new);
        o.extend(new.iter().map(|_| None));
        (s, o)
    };
    for (j, s) in seeds.iter().enumerate() {
        if k > 1 {
            out.push(with(j, &[]));
        }
        if k >= MAX_RIDGES {
            continue;
        }
        let dt = DOUBLE_ANGLE_DEG.to_radians();
        out.push(with(
            j,
            &[
                rotated(s, 0.0, DOUBLE_OFFSET_PX),
                rotated(s, 0.0, -DOUBLE_OFFSET_PX),
            ],
        ));
        out.push(with(j, &[rotated(s, dt, 0.0), rotated(s, -dt, 0.0)]));
        if let Some((lam, later)) = step(m, cut, j) {
            let (lo, hi) = (s.lam.0.min(s.lam.1), s.lam.0.max(s.lam.1));
            let (a, b) = (
                Seed {
                    lam: (lo, lam),
                    ..*s
                },
                Seed {
                    lam: (lam, hi),
                    ..*s
                },
            );
            out.push(with(j, &[a, b]));
            let bright = if later { b } else { a };
            let extra = rotated(&bright, 0.0, 0.5 * DOUBLE_OFFSET_PX);
            out.push(with(j, &[rotated(s, 0.0, -0.5 * DOUBLE_OFFSET_PX), extra]));
        }
    }
    out
}

/// A window is a bad fit (an unmodelled streak crossing, a streak's cap)
/// when its residual variance passes this many times the median window's.
pub const BAD_FIT_FACTOR: f64 = 6.0;

/// The data without the windows `m` fits badly (see [`BAD_FIT_FACTOR`]).
fn robust(m: &Model, data: Data) -> Data {
    let var: Vec<f64> = m
        .windows
        .iter()
        .zip(&m.fit.params.local)
        .map(|(w, l)| {
            let p = super::fit::Params {
                global: m.fit.params.global.clone(),
                local: vec![l.clone()],
            };
            super::fit::ssr(std::slice::from_ref(w), &p) / w.y.len() as f64
        })
        .collect();
    let med = median(var.clone());
    let (w, at): (Vec<Window>, Vec<i64>) = data
        .0
        .into_iter()
        .zip(data.1)
        .zip(&var)
        .filter(|&(_, &v)| v <= BAD_FIT_FACTOR * med)
        .map(|(x, _)| x)
        .unzip();
    (w, at)
}

/// The ridge set of a bundle chosen by BIC, starting from `seeds`.
pub fn choose(cut: &Cut, seeds: Vec<Seed>) -> Option<Model> {
    let origin = (0..seeds.len()).map(Some).collect();
    let tracks: Vec<Track> = seeds.iter().map(|s| cut.track(s)).collect();
    let mut data = cut.windows(&tracks);
    let first = Model::fit(cut, &data, seeds.clone(), origin)?;
    data = robust(&first, data);
    let origin = (0..seeds.len()).map(Some).collect();
    let mut cur = Model::fit(cut, &data, seeds, origin)?;
    for _ in 0..ROUNDS {
        let best = candidates(&cur, cut)
            .into_iter()
            .filter_map(|(s, o)| Model::fit(cut, &data, s, o))
            .filter(Model::all_lit)
            .min_by(|a, b| a.fit.bic().total_cmp(&b.fit.bic()));
        match best {
            Some(b) if b.fit.bic() < cur.fit.bic() - BIC_MARGIN => cur = b,
            _ => break,
        }
    }
    Some(cur)
}
