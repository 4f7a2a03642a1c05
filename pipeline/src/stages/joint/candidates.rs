//! The candidate ridge sets proposed from a fitted bundle ([`candidates`]).
//!
//! From the current ridges: each removed (a blend or a spurious line);
//! each doubled, as two parallel ridges ±[`DOUBLE_OFFSET_PX`] apart or two
//! crossing at ±[`DOUBLE_ANGLE_DEG`] about its middle (two streaks the
//! extraction took for one), or two parting from either end at
//! [`DIVERGE_DEG`] (two granules of one vane thrown side by side); each
//! carried on to its bundle's first or last λ when it stops
//! [`EXTEND_MIN_PX`] short (a streak the extraction found only where it
//! parts from another); each whose free amplitude steps along its
//! length split there, or doubled over its brighter part (a second
//! streak joining or leaving: one streak's brightness varies smoothly with
//! its speed, which the smooth amplitude follows and a step breaks); each
//! whose ends are dark trimmed to its lit extent (a streak that starts or
//! ends inside the strip); and one ridge added where the residual holds
//! the strongest unexplained ridge ([`residual_seed`]), or put in place of
//! each ridge (out of a local minimum with one ridge between two
//! streaks). A candidate keeps
//! the current fit's parameters as the start of every ridge it keeps.

use nalgebra::Vector2;

use super::super::FramePoint;
use super::super::PolarLine;
use super::super::profile::MIN_SLICES;
use super::fit::{NG, residuals};
use super::select::{MAX_RIDGES, MIN_AMPLITUDE_SHARE, Model, axis, median};
use super::strip::{Cut, Seed};
use model::frame::DiscPoint;

/// Offset of the two parallel ridges a line is doubled into, pixels.
pub const DOUBLE_OFFSET_PX: f64 = 0.75;
/// Half the angle between the two crossing ridges a line is doubled
/// into, degrees.
pub const DOUBLE_ANGLE_DEG: f64 = 0.75;
/// A ridge short of its bundle's extent by this much at an end, pixels,
/// is proposed carried on to that end.
pub const EXTEND_MIN_PX: f64 = 20.0;
/// Angles between the two ridges a line is doubled into when they
/// diverge from one of its ends, degrees.
pub const DIVERGE_DEG: [f64; 2] = [0.8, 1.6];
/// A relative step of a ridge's free amplitude (between the medians of
/// its two parts) that proposes a split.
pub const STEP_RATIO: f64 = 0.3;
/// A residual peak (the sum of three samples) counts towards a residual
/// ridge above this many of its noise sds.
pub const RESIDUAL_K: f64 = 4.0;
/// Consecutive peaks of a residual ridge are at most this far apart
/// across, samples, and this many slices along.
const LINK_ACROSS: f64 = 1.0;
const LINK_ALONG: i64 = 4;
/// Fewest dark windows at a ridge's ends that propose a trim.
const TRIM_MIN: usize = 8;

/// One candidate ridge set: its seeds, the original line each came from
/// (`None` for a new ridge), and each ridge's start (`None`: a new one).
#[derive(Debug, Clone)]
pub struct Candidate {
    pub seeds: Vec<Seed>,
    pub origin: Vec<Option<usize>>,
    pub warm: Vec<Option<[f64; NG]>>,
}

/// The line of normal angle θ_T + `dt` through `s`'s middle moved by
/// `offset` along the normal, with `s`'s λ range carried over (by
/// projection).
fn rotated(s: &Seed, dt: f64, offset: f64) -> Seed {
    pivoted(s, 0.5 * (s.lam.0 + s.lam.1), dt, offset)
}

/// The line of normal angle θ_T + `dt` through `s`'s point at `lam`
/// moved by `offset` along the normal, with `s`'s λ range carried over.
fn pivoted(s: &Seed, lam: f64, dt: f64, offset: f64) -> Seed {
    let p = s.line.line.point_at(lam).0 + s.line.line.normal.into_inner() * offset;
    let th = s.line.theta_t + dt;
    let n = Vector2::new(th.cos(), th.sin());
    let line = PolarLine::new(th, p.coords.dot(&n));
    moved(s, line)
}

/// `s`'s extent carried onto `line` (by projecting its ends).
fn moved(s: &Seed, line: PolarLine) -> Seed {
    let along = |l: f64| line.line.along(s.line.line.point_at(l));
    let (a, b) = (along(s.lam.0), along(s.lam.1));
    Seed {
        line,
        lam: (a.min(b), a.max(b)),
    }
}

/// Ridge `j` re-seeded at its fitted line, over its seed's extent.
fn refit_seed(m: &Model, cut: &Cut, j: usize) -> Seed {
    let s = &m.seeds[j];
    m.line(cut, j).map_or(*s, |l| moved(s, l))
}

/// Where ridge `j`'s free amplitude steps: the frame point of the split
/// into two runs of at least [`MIN_SLICES`] windows whose medians differ
/// most, when they differ by [`STEP_RATIO`] of the larger; and whether
/// the brighter run is the later one.
fn step(m: &Model, cut: &Cut, j: usize) -> Option<(DiscPoint, bool)> {
    let amps = m.local_amplitudes(j);
    let n = amps.len();
    if n < 2 * MIN_SLICES {
        return None;
    }
    let mut best: Option<(f64, usize, bool)> = None;
    for i in (MIN_SLICES..=n - MIN_SLICES).step_by(2) {
        let a = median(amps[..i].iter().map(|x| x.1).collect());
        let b = median(amps[i..].iter().map(|x| x.1).collect());
        let r = (a - b).abs() / a.max(b);
        if r > STEP_RATIO && best.is_none_or(|x| r > x.0) {
            best = Some((r, i, b > a));
        }
    }
    let (_, i, later) = best?;
    Some((window_point(m, cut, j, amps[i].0)?, later))
}

/// The frame point of ridge `j`'s fitted centre in window `i`.
fn window_point(m: &Model, cut: &Cut, j: usize, i: usize) -> Option<DiscPoint> {
    let act = m.windows[i].active.iter().find(|a| a.ridge == j)?;
    let c = super::fit::centre(&m.fit.params.global[j], act);
    Some(cut.frame_point(m.at[i], c))
}

/// Ridge `j`'s seed cut to its lit windows (free amplitude above
/// [`MIN_AMPLITUDE_SHARE`] of its median), when at least [`TRIM_MIN`]
/// dark windows lie at its ends.
fn trimmed(m: &Model, cut: &Cut, j: usize) -> Option<Seed> {
    let amps = m.local_amplitudes(j);
    let med = median(amps.iter().map(|x| x.1).collect());
    let lit = |x: &(usize, f64)| x.1 > MIN_AMPLITUDE_SHARE * med;
    let first = amps.iter().position(lit)?;
    let last = amps.iter().rposition(lit)?;
    if first + (amps.len() - 1 - last) < TRIM_MIN || last < first + MIN_SLICES {
        return None;
    }
    let s = &m.seeds[j];
    let (a, b) = (
        window_point(m, cut, j, amps[first].0)?,
        window_point(m, cut, j, amps[last].0)?,
    );
    let (la, lb) = (s.line.line.along(a), s.line.line.along(b));
    Some(Seed {
        line: s.line,
        lam: (la.min(lb) - 0.5, la.max(lb) + 0.5),
    })
}

/// The strongest residual peak of each window above [`RESIDUAL_K`] sds:
/// `(slice, sub-sample centre, score)`.
fn residual_peaks(m: &Model) -> Vec<(i64, f64, f64)> {
    let sd = m.fit.noise_var().sqrt() * 3f64.sqrt();
    let g = &m.fit.params.global;
    let mut out = Vec::new();
    for ((w, l), &k) in m.windows.iter().zip(&m.fit.params.local).zip(&m.at) {
        let r = residuals(w, g, l);
        let best = (1..r.len().saturating_sub(1))
            .map(|x| (x, r[x - 1] + r[x] + r[x + 1]))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let Some((x, score)) = best else { continue };
        if score <= RESIDUAL_K * sd {
            continue;
        }
        // The parabola through the three samples' residuals.
        let den = r[x - 1] - 2.0 * r[x] + r[x + 1];
        let off = if den < 0.0 {
            (0.5 * (r[x - 1] - r[x + 1]) / den).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        out.push((k, w.x0 + x as f64 + off, score));
    }
    out
}

/// A new ridge where the residual of `m` holds the strongest ridge: the
/// residual peaks linked into chains (each peak to the chain it
/// continues, within [`LINK_ACROSS`] and [`LINK_ALONG`]), the chain of
/// largest total score with at least [`MIN_SLICES`] peaks, its line the
/// principal axis of its peaks and its extent theirs.
pub fn residual_seed(m: &Model, cut: &Cut) -> Option<Seed> {
    let mut chains: Vec<Vec<(i64, f64, f64)>> = Vec::new();
    for p in residual_peaks(m) {
        let next = chains
            .iter_mut()
            .filter(|c| {
                let l = c[c.len() - 1];
                p.0 > l.0 && p.0 - l.0 <= LINK_ALONG && (p.1 - l.1).abs() <= LINK_ACROSS
            })
            .min_by(|a, b| {
                let (x, y) = (a[a.len() - 1], b[b.len() - 1]);
                (p.1 - x.1).abs().total_cmp(&(p.1 - y.1).abs())
            });
        match next {
            Some(c) => c.push(p),
            None => chains.push(vec![p]),
        }
    }
    let best = chains
        .into_iter()
        .filter(|c| c.len() >= MIN_SLICES)
        .max_by(|a, b| {
            let s = |c: &Vec<(i64, f64, f64)>| c.iter().map(|p| p.2).sum::<f64>();
            s(a).total_cmp(&s(b))
        })?;
    let pts: Vec<FramePoint> = best
        .iter()
        .map(|&(k, x, w)| FramePoint {
            pos: cut.frame_point(k, x),
            w,
            normal: None,
        })
        .collect();
    let line = axis(&pts)?;
    let lam = pts.iter().map(|p| line.line.along(p.pos));
    let lo = lam.clone().fold(f64::INFINITY, f64::min);
    let hi = lam.fold(f64::NEG_INFINITY, f64::max);
    Some(Seed {
        line,
        lam: (lo - 0.5, hi + 0.5),
    })
}

/// The candidates from model `m`.
pub fn candidates(m: &Model, cut: &Cut) -> Vec<Candidate> {
    let k = m.seeds.len();
    let keep = m.keep_all();
    let with = |j: usize, new: &[Seed]| {
        let mut c = keep.clone();
        c.seeds.remove(j);
        c.origin.remove(j);
        c.warm.remove(j);
        c.seeds.extend_from_slice(new);
        c.origin.extend(new.iter().map(|_| None));
        c.warm.extend(new.iter().map(|_| None));
        c
    };
    let mut out = Vec::new();
    // The bundle's extent in its seeds' λ: nearly one axis for lines
    // within a few degrees, and an overshoot finds no windows (they are
    // cut about the original lines) or dark ones.
    let all = (
        m.seeds
            .iter()
            .map(|s| s.lam.0)
            .fold(f64::INFINITY, f64::min),
        m.seeds
            .iter()
            .map(|s| s.lam.1)
            .fold(f64::NEG_INFINITY, f64::max),
    );
    for j in 0..k {
        let s = refit_seed(m, cut, j);
        // Ridge j on a seed of another extent: the track's t changes with
        // its extent, so its start keeps the offset and width only.
        let re_extended = |seed: Seed| {
            let mut c = keep.clone();
            let g = m.fit.params.global[j];
            let mut start = super::select::START;
            (start[0], start[3]) = (g[0], g[3]);
            (c.seeds[j], c.warm[j]) = (seed, Some(start));
            c
        };
        if k > 1 {
            out.push(with(j, &[]));
            // A ridge the extraction found only where it parts from
            // another (the rest of its streak went to the other's line,
            // whose fit that part then pulls): carried on to the bundle's
            // first or last λ.
            let ends = [(all.0, s.lam.1), (s.lam.0, all.1)];
            for lam in ends {
                if lam.1 - lam.0 < s.lam.1 - s.lam.0 + EXTEND_MIN_PX {
                    continue;
                }
                out.push(re_extended(Seed { line: s.line, lam }));
            }
        }
        if let Some(t) = trimmed(m, cut, j) {
            out.push(re_extended(t));
        }
        if k >= MAX_RIDGES {
            continue;
        }
        let (o, dt) = (DOUBLE_OFFSET_PX, DOUBLE_ANGLE_DEG.to_radians());
        out.push(with(j, &[rotated(&s, 0.0, o), rotated(&s, 0.0, -o)]));
        out.push(with(j, &[rotated(&s, dt, 0.0), rotated(&s, -dt, 0.0)]));
        // Two streaks leaving one place nearly together (two granules of
        // one vane side by side): ridges diverging from either end.
        for end in [s.lam.0, s.lam.1] {
            for d in DIVERGE_DEG {
                let h = 0.5 * d.to_radians();
                out.push(with(
                    j,
                    &[pivoted(&s, end, h, 0.0), pivoted(&s, end, -h, 0.0)],
                ));
            }
        }
        if let Some((p, later)) = step(m, cut, j) {
            let lam = s.line.line.along(p);
            let a = Seed {
                lam: (s.lam.0, lam),
                ..s
            };
            let b = Seed {
                lam: (lam, s.lam.1),
                ..s
            };
            out.push(with(j, &[a, b]));
            let bright = if later { b } else { a };
            let extra = rotated(&bright, 0.0, 0.5 * o);
            out.push(with(j, &[rotated(&s, 0.0, -0.5 * o), extra]));
        }
    }
    if let Some(r) = residual_seed(m, cut) {
        // The residual's ridge added, or in place of each ridge (a ridge
        // the fit put between two streaks, which another can take).
        if k > 1 {
            out.extend((0..k).map(|j| with(j, &[r])));
        }
        if k < MAX_RIDGES {
            let mut c = keep;
            c.seeds.push(r);
            c.origin.push(None);
            c.warm.push(None);
            out.push(c);
        }
    }
    out
}
