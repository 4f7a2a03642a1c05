//! How many ridges a bundle holds: the penalised choice among fits of
//! candidate ridge sets (BIC), each fitted jointly by [`super::fit`].
//!
//! [`Model`] is one fitted ridge set with what the choice reads from it:
//! the smooth amplitudes, the windows' free amplitudes ([`fit::local_fit`]),
//! the samples each ridge gives the ballistic stage. [`choose`] fits the
//! bundle's lines, drops the windows something unmodelled crosses
//! ([`robust`]: judged per ridge, as the profile fit judges its slices),
//! then replaces the ridge set by the best candidate of
//! [`super::candidates`] while its BIC is lower by [`BIC_MARGIN`] and
//! every ridge in it carries light (a candidate whose fit leaves a ridge
//! dark is refitted without it, [`Model::lit_only`]). Every candidate is fitted on the same
//! windows, so their BICs compare, and starts from the current fit's
//! parameters for the ridges it keeps.

use super::super::extract::{Refinement, principal_axis};
use super::super::profile::{MIN_SLICES, RidgeShape, amplitude_step};
use super::super::{FramePoint, PolarLine};
use super::candidates::{Candidate, candidates};
use super::fit::{self, Active, Fit, NG, Window, amplitude, centre, local_fit};
use super::strip::{Cut, Seed, Track, assign};

/// A BIC this much lower is needed to change the ridge set: the rendered
/// and real cross profiles are not exact Gaussians, and a ridge could
/// otherwise soak up the misfit of another.
pub const BIC_MARGIN: f64 = 25.0;
/// A ridge carries light when its median amplitude is at least this
/// share of the brightest ridge's in the bundle; a window of a ridge is
/// dark (gives no sample) below this share of its median free amplitude.
pub const MIN_AMPLITUDE_SHARE: f64 = 0.2;
/// Most ridges in one bundle.
pub const MAX_RIDGES: usize = 6;
/// Iterations of one joint fit: of the current set, and of a candidate
/// screened against the others (the best is then polished; a candidate
/// starts from the current fit, so few iterations tell them apart).
pub const MAX_ITER: usize = 200;
/// (10 screening iterations against 30: on 4 exposures each the same or
/// more strict matches on six of seven density cases, 4 fewer on the flat
/// disc at × 1, in 0.5–0.8 of the time; README, dense flows.)
pub const SCREEN_ITER: usize = 10;
/// Screened candidates polished to convergence in each round.
pub const POLISH: usize = 6;
/// Rounds of the candidate search (one ridge more or less per round).
const ROUNDS: usize = 4;
/// The start width of every new ridge, samples.
pub const WIDTH0: f64 = 1.3;
/// A window is a bad fit for a ridge (an unmodelled streak crossing, a
/// streak's cap) when its residual near the ridge, with free amplitudes,
/// passes this many times the ridge's median window's (as profile.rs).
pub const BAD_FIT_FACTOR: f64 = 6.0;
/// A window's free amplitude of a ridge outside this range of the
/// running median of the ridge's (over [`RUN`] windows) marks a crossing
/// or a hole; a running median, so a real brightness step is kept.
pub const AMPLITUDE_RANGE: (f64, f64) = (0.4, 2.5);
/// The widths a ridge may take, as shares of the bundle's first fit's.
pub const WIDTH_SHARE: (f64, f64) = (0.6, 1.6);
/// The least separation of two ridges sharing windows, in widths.
pub const MIN_SEPARATION: f64 = 1.2;
/// Candidates within this much of the lowest BIC tie (see [`choose`]).
pub const TIE: f64 = 10.0;
/// Centres closer than this, samples, coincide (a third of a width).
pub const COINCIDENT: f64 = 0.4;
/// Half the windows of the running median.
const RUN: usize = 10;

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
pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The start of a new ridge: on its seed, [`WIDTH0`] wide (the
/// amplitudes come from the linear solve).
pub const START: [f64; NG] = {
    let mut g = [0.0; NG];
    g[3] = WIDTH0;
    g
};

impl Model {
    /// Candidate `c` fitted jointly on `data`; `None` when the fit fails
    /// or a ridge has fewer than [`MIN_SLICES`] windows.
    pub fn fit(cut: &Cut, data: &Data, c: Candidate, iter: usize) -> Option<Model> {
        let tracks: Vec<Track> = c.seeds.iter().map(|s| cut.track(s)).collect();
        let windows = assign(&data.0, &data.1, &tracks);
        for j in 0..c.seeds.len() {
            let n = windows
                .iter()
                .filter(|w| w.active.iter().any(|a| a.ridge == j))
                .count();
            if n < MIN_SLICES {
                return None;
            }
        }
        let start: Vec<[f64; NG]> = c.warm.iter().map(|w| w.unwrap_or(START)).collect();
        let fit = fit::fit(&windows, &start, iter)?;
        Some(Model {
            seeds: c.seeds,
            origin: c.origin,
            windows,
            at: data.1.clone(),
            fit,
        })
    }

    /// Ridge `j`'s windows, in slice order: window index and active entry
    /// with its place in the window.
    pub fn entries(&self, j: usize) -> Vec<(usize, usize, Active)> {
        self.windows
            .iter()
            .enumerate()
            .filter_map(|(i, w)| {
                let q = w.active.iter().position(|a| a.ridge == j)?;
                Some((i, q, w.active[q]))
            })
            .collect()
    }

    /// Ridge `j`'s free amplitudes (see [`local_fit`]) at its windows.
    pub fn local_amplitudes(&self, j: usize) -> Vec<(usize, f64)> {
        self.entries(j)
            .into_iter()
            .map(|(i, q, _)| {
                (
                    i,
                    local_fit(&self.windows[i], &self.fit.params.global).0[q + 1],
                )
            })
            .collect()
    }

    /// Every ridge carries light (see [`MIN_AMPLITUDE_SHARE`]).
    pub fn all_lit(&self) -> bool {
        self.dark().is_empty()
    }

    /// The set without its dark ridges, from this fit's parameters (`None`
    /// when every ridge carries light or none would be left).
    pub fn lit_only(&self) -> Option<Candidate> {
        let dark = self.dark();
        if dark.is_empty() || dark.len() == self.seeds.len() {
            return None;
        }
        let mut c = self.keep_all();
        for &j in dark.iter().rev() {
            c.seeds.remove(j);
            c.origin.remove(j);
            c.warm.remove(j);
        }
        Some(c)
    }

    /// The ridges whose median amplitude is under [`MIN_AMPLITUDE_SHARE`]
    /// of the brightest ridge's, in order.
    fn dark(&self) -> Vec<usize> {
        let med: Vec<f64> = (0..self.seeds.len())
            .map(|j| {
                let g = &self.fit.params.global[j];
                median(
                    self.entries(j)
                        .iter()
                        .map(|e| amplitude(g, e.2.t))
                        .collect(),
                )
            })
            .collect();
        let top = med.iter().copied().fold(0.0, f64::max);
        if top <= 0.0 {
            return (0..med.len()).collect();
        }
        (0..med.len())
            // A ridge without windows has a NaN median: dark too.
            .filter(|&j| med[j].is_nan() || med[j] < MIN_AMPLITUDE_SHARE * top)
            .collect()
    }

    /// Ridge `j`'s lit windows ([`Model::entries`]) with their free
    /// amplitudes: those above [`MIN_AMPLITUDE_SHARE`] of the ridge's
    /// median (a dark window is where a streak ends inside its extent).
    fn lit_entries(&self, j: usize) -> Vec<((usize, usize, Active), f64)> {
        let amps = self.local_amplitudes(j);
        let med = median(amps.iter().map(|x| x.1).collect());
        self.entries(j)
            .into_iter()
            .zip(amps)
            .filter(|(_, x)| x.1 > MIN_AMPLITUDE_SHARE * med)
            .map(|(e, x)| (e, x.1))
            .collect()
    }

    /// Ridge `j`'s samples: the fitted centre at each of its windows with
    /// the centre's precision (its Fisher information alone, from the
    /// smooth amplitude and the fit's noise), dropping the windows where
    /// the ridge is dark (its free amplitude; where a streak ends inside
    /// its extent); `global` overrides the fitted track (for the
    /// covariance's differences).
    pub fn samples(&self, cut: &Cut, j: usize, global: &[f64; NG]) -> Vec<FramePoint> {
        let var = self.fit.noise_var().max(1e-300);
        let s = global[3];
        self.lit_entries(j)
            .into_iter()
            .map(|((i, _, act), _)| {
                let w = &self.windows[i];
                let (c, a) = (centre(global, &act), amplitude(global, act.t));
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

    /// Ridge `j`'s [`RidgeShape`]: its fitted width, and the step of its
    /// lit windows' free amplitudes along `line` (as the profile fit's
    /// slices', [`amplitude_step`]: a streak joining or leaving a ridge
    /// the fit did not split steps it). The width is one per ridge here,
    /// so it has no trend: the joint fit models two diverging streaks
    /// as two ridges.
    pub fn shape(&self, cut: &Cut, j: usize, line: &PolarLine) -> RidgeShape {
        let g = &self.fit.params.global[j];
        let along: Vec<(f64, f64)> = self
            .lit_entries(j)
            .into_iter()
            .map(|((i, _, act), a)| {
                let p = cut.frame_point(self.at[i], centre(g, &act));
                (line.line.along(p), a)
            })
            .collect();
        RidgeShape {
            width_px: g[3],
            amplitude_step: amplitude_step(along),
            width_trend: 0.0,
            width_bend: 0.0,
            beside: None,
        }
    }

    /// Ridge `j`'s line: the principal axis of its samples.
    pub fn line(&self, cut: &Cut, j: usize) -> Option<PolarLine> {
        axis(&self.samples(cut, j, &self.fit.params.global[j]))
    }

    /// Every ridge is as wide as a streak of the bundle (within
    /// [`WIDTH_SHARE`] of `width`, the first fit's narrowest), and every two
    /// that share windows part by [`MIN_SEPARATION`] widths somewhere: the
    /// rendered and real cross profiles are not Gaussians, and two narrow
    /// or coincident ridges fit one streak's flat top better than one
    /// Gaussian does.
    pub fn plausible(&self, width: f64) -> bool {
        let g = &self.fit.params.global;
        if !g
            .iter()
            .all(|x| (WIDTH_SHARE.0 * width..=WIDTH_SHARE.1 * width).contains(&x[3]))
        {
            return false;
        }
        let k = self.seeds.len();
        let mut apart = vec![vec![f64::NAN; k]; k];
        for w in &self.windows {
            for a in &w.active {
                for b in &w.active {
                    let d = (centre(&g[a.ridge], a) - centre(&g[b.ridge], b)).abs();
                    let x = &mut apart[a.ridge][b.ridge];
                    *x = if x.is_nan() { d } else { x.max(d) };
                }
            }
        }
        (0..k).all(|i| {
            (i + 1..k).all(|j| {
                let d = apart[i][j];
                d.is_nan() || d >= MIN_SEPARATION * 0.5 * (g[i][3] + g[j][3])
            })
        })
    }

    /// The narrowest ridge's width: a blend of two streaks is wider than
    /// either, so the narrowest is the best guess of one streak's.
    pub fn width(&self) -> f64 {
        self.fit
            .params
            .global
            .iter()
            .map(|g| g[3])
            .fold(f64::INFINITY, f64::min)
    }

    /// Windows where two ridges' centres lie within [`COINCIDENT`] samples.
    pub fn coincident(&self) -> usize {
        let g = &self.fit.params.global;
        self.windows
            .iter()
            .filter(|w| {
                let c: Vec<f64> = w.active.iter().map(|a| centre(&g[a.ridge], a)).collect();
                c.iter()
                    .enumerate()
                    .any(|(i, x)| c[i + 1..].iter().any(|y| (x - y).abs() < COINCIDENT))
            })
            .count()
    }

    /// The current ridge set as a candidate that keeps every ridge (its
    /// fitted parameters as the start).
    pub fn keep_all(&self) -> Candidate {
        Candidate {
            seeds: self.seeds.clone(),
            origin: self.origin.clone(),
            warm: self.fit.params.global.iter().copied().map(Some).collect(),
        }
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

/// The windows of `m` that are bad for some ridge: a residual near the
/// ridge (within two widths and a sample of its centre) passing
/// [`BAD_FIT_FACTOR`] times the ridge's median, or a free amplitude out of
/// [`AMPLITUDE_RANGE`] of the ridge's running median.
fn bad_windows(m: &Model) -> Vec<bool> {
    let g = &m.fit.params.global;
    let fits: Vec<(Vec<f64>, Vec<f64>)> = m.windows.iter().map(|w| local_fit(w, g)).collect();
    let mut bad = vec![false; m.windows.len()];
    for (j, gj) in g.iter().enumerate() {
        let e = m.entries(j);
        let near: Vec<f64> = e
            .iter()
            .map(|&(i, _, act)| {
                let w = &m.windows[i];
                let (c, s) = (centre(gj, &act), gj[3]);
                let r: Vec<f64> = (0..w.y.len())
                    .filter(|&x| (w.x0 + x as f64 - c).abs() <= 2.0 * s + 1.0)
                    .map(|x| fits[i].1[x].powi(2))
                    .collect();
                r.iter().sum::<f64>() / r.len().max(1) as f64
            })
            .collect();
        let amps: Vec<f64> = e.iter().map(|&(i, q, _)| fits[i].0[q + 1]).collect();
        let med = median(near.clone());
        for (n, &(i, _, _)) in e.iter().enumerate() {
            let lo = n.saturating_sub(RUN);
            let hi = (n + RUN + 1).min(e.len());
            let run = median(amps[lo..hi].to_vec());
            let r = amps[n] / run;
            if near[n] > BAD_FIT_FACTOR * med
                || !(AMPLITUDE_RANGE.0..=AMPLITUDE_RANGE.1).contains(&r)
            {
                bad[i] = true;
            }
        }
    }
    bad
}

/// The data without the windows `m` fits badly for some ridge.
fn robust(m: &Model, data: Data) -> Data {
    let bad = bad_windows(m);
    data.0
        .into_iter()
        .zip(data.1)
        .zip(bad)
        .filter(|&(_, b)| !b)
        .map(|(x, _)| x)
        .unzip()
}

/// The best candidate from `cur`: every candidate screened by a short
/// fit from its warm start, the [`POLISH`] best of them fitted to
/// convergence, those that are lit compared. Coincident
/// ridges sharing windows explain a brightness step as well as a split
/// does (the data cannot tell them apart): among the near-best (within
/// [`TIE`]), the one with the fewest shared windows.
fn best_candidate(cur: &Model, cut: &Cut, data: &Data) -> Option<Model> {
    let mut screened: Vec<Model> = candidates(cur, cut)
        .into_iter()
        .filter_map(|c| Model::fit(cut, data, c, SCREEN_ITER))
        .collect();
    screened.sort_by(|a, b| a.fit.bic().total_cmp(&b.fit.bic()));
    let fits: Vec<Model> = screened
        .into_iter()
        .take(POLISH)
        .filter_map(|m| Model::fit(cut, data, m.keep_all(), MAX_ITER))
        .filter_map(|m| {
            if m.all_lit() {
                return Some(m);
            }
            // A ridge that went dark in the fit was not needed: the set
            // without it, refitted.
            Model::fit(cut, data, m.lit_only()?, MAX_ITER).filter(Model::all_lit)
        })
        .collect();
    let top = fits
        .iter()
        .map(|m| m.fit.bic())
        .fold(f64::INFINITY, f64::min);
    fits.into_iter()
        .filter(|m| m.fit.bic() <= top + TIE)
        .min_by(|a, b| {
            (a.coincident(), a.fit.bic())
                .partial_cmp(&(b.coincident(), b.fit.bic()))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
}

/// The ridge set of a bundle chosen by BIC, starting from `seeds`.
pub fn choose(cut: &Cut, seeds: Vec<Seed>) -> Option<Model> {
    let k = seeds.len();
    let tracks: Vec<Track> = seeds.iter().map(|s| cut.track(s)).collect();
    let mut data = cut.windows(&tracks);
    let first = Model::fit(
        cut,
        &data,
        Candidate {
            seeds,
            origin: (0..k).map(Some).collect(),
            warm: vec![None; k],
        },
        MAX_ITER,
    )?;
    data = robust(&first, data);
    let mut cur = Model::fit(cut, &data, first.keep_all(), MAX_ITER)?;
    // The search may pass through implausible sets (two ridges on one
    // streak, on the way to three streaks); the result is the last
    // plausible set it passed, else the start.
    let width = cur.width();
    let mut path = Vec::new();
    for _ in 0..ROUNDS {
        match best_candidate(&cur, cut, &data) {
            Some(b) if b.fit.bic() < cur.fit.bic() - BIC_MARGIN => {
                path.push(std::mem::replace(&mut cur, b));
            }
            _ => break,
        }
    }
    path.push(cur);
    let last = path.len() - 1;
    let at = (1..=last)
        .rev()
        .find(|&i| path[i].plausible(width))
        .unwrap_or(0);
    Some(path.swap_remove(at))
}
