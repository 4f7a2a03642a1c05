//! A blend split into its streaks (issue 10 item 1: "split a ridge where
//! its brightness jumps").
//!
//! A line whose profile says it is two streaks (its brightness steps, or
//! its width trends: [`super::uncertainty::is_parted_blend`]) is cut along its
//! length where the slices say so, from the slices' own centres,
//! amplitudes and weights:
//!
//! - **A step** ([`step_split`]). One streak's brightness varies
//!   smoothly; a second one running with it over part of the line adds
//!   its amplitude there. The slices' amplitudes are fitted piecewise
//!   linearly with one or two change points (the fewest that explain
//!   them, [`STEP_PENALTY`]); where the pieces are dim–bright (or
//!   bright–dim), the dim part is streak A alone, the bright part A and
//!   B. Where they are dim–bright–dim, the two dim parts are one streak
//!   (a line fits both) or two (staggered streaks, each its own end).
//!   Streak A is the line of its dim slices. B is what the bright slices
//!   hold besides A: a single Gaussian fitted to two ridges much closer
//!   than their width sits at their amplitude-weighted mean, so
//!   `c_B = (a c − a_A c_A) / (a − a_A)`, with A's centre and amplitude
//!   carried over from its dim slices (a line through each), and the
//!   variance of both terms.
//! - **A kink** ([`kink_split`]). Two streaks end to end, of nearly one
//!   brightness, crossing at a small angle: the centres follow one line,
//!   then another. Split where two lines fit the centres better than one
//!   quadratic by more than [`KINK_GAIN`] (weighted residuals, in units
//!   of their variance).
//!
//! A piece shorter than [`MIN_PIECE_PX`] gives no line (the matcher's
//! own rule for a detectable streak: 60 px), nor does one whose centres
//! scatter about their quadratic by more than [`MAX_PIECE_SCATTER`] times
//! their variance ([`scatter`]), one lying along another line
//! ([`DUPLICATE_PX`]: that line's streak), or one that is a blend itself
//! by the same two flags (in a crowd, a piece of a blend of several
//! streaks is still several). When no piece is left the line stays as the
//! profile left it.
//!
//! Main items: [`split_lines`] (every line of a measurement), [`split`]
//! (one line's slices into [`Piece`]s) and [`piece_line`] (a piece's
//! line and shape).

use super::crowding::{Segment, segment, to_segment};
use super::extract::{FittedLine, Refinement, principal_axis};
use super::profile::{
    END_TRIM_PX, MIN_SLICES, RidgeShape, amplitude_step, median, quadratic_chi2, width_bend,
    width_trend,
};
use super::uncertainty::is_parted_blend;
use super::{FramePoint, PolarLine};
use model::frame::DiscPoint;

/// Shortest piece that gives a line, frame pixels along it.
pub const MIN_PIECE_PX: f64 = 60.0;

/// A step: the bright part's amplitude over the dim part's, at their
/// junction, at least this.
pub const STEP_RATIO: f64 = 1.3;

/// The price of a change point in the amplitude fit, in units of the
/// amplitudes' noise variance per slice count's log (BIC-like: 3
/// parameters a change point).
pub const STEP_PENALTY: f64 = 3.0;

/// Two lines must fit the centres better than one quadratic by this much
/// (weighted residual sum, noise-variance units) to split at a kink.
pub const KINK_GAIN: f64 = 300.0;

/// A piece whose centres scatter about their quadratic by more than this
/// many times their variance (reduced χ², [`scatter`]) is no one streak's.
pub const MAX_PIECE_SCATTER: f64 = 5.0;

/// B's smallest amplitude in a bright slice, as a share of the slice's:
/// below it the slice says nothing of B.
const MIN_B_SHARE: f64 = 0.2;

/// A piece's slices beyond a gap of more than this (λ, pixels) from the
/// rest form an island; see [`mainland`].
pub const ISLAND_GAP_PX: f64 = 20.0;

/// An island of fewer slices than this is left out of its piece.
pub const MIN_ISLAND: usize = 5;

/// One slice of a line, in the line's own (λ, e) coordinates.
#[derive(Debug, Clone, Copy)]
struct Sl {
    lam: f64,
    e: f64,
    w: f64,
    a: f64,
    s: f64,
}

/// Weighted sums over a run of samples, for a straight-line fit of y on x.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    w: f64,
    x: f64,
    xx: f64,
    y: f64,
    xy: f64,
    yy: f64,
}

impl Sums {
    fn add(&mut self, w: f64, x: f64, y: f64) {
        self.w += w;
        self.x += w * x;
        self.xx += w * x * x;
        self.y += w * y;
        self.xy += w * x * y;
        self.yy += w * y * y;
    }
    fn minus(&self, o: &Sums) -> Sums {
        Sums {
            w: self.w - o.w,
            x: self.x - o.x,
            xx: self.xx - o.xx,
            y: self.y - o.y,
            xy: self.xy - o.xy,
            yy: self.yy - o.yy,
        }
    }
    /// The line `y = p + q (x − x̄)`: `(x̄, p, q)`, or `None` if degenerate.
    fn line(&self) -> Option<(f64, f64, f64)> {
        let xb = self.x / self.w;
        let sxx = self.xx - self.x * xb;
        let sxy = self.xy - self.x * self.y / self.w;
        (self.w > 0.0 && sxx > 1e-12 * self.xx.abs().max(1.0))
            .then(|| (xb, self.y / self.w, sxy / sxx))
    }
    /// The straight line's weighted residual sum.
    fn ssr(&self) -> f64 {
        if self.w <= 0.0 {
            return 0.0;
        }
        let sxx = self.xx - self.x * self.x / self.w;
        let syy = self.yy - self.y * self.y / self.w;
        let sxy = self.xy - self.x * self.y / self.w;
        if sxx <= 1e-12 * self.xx.abs().max(1.0) {
            return syy.max(0.0);
        }
        (syy - sxy * sxy / sxx).max(0.0)
    }
    /// Variance of the line's value at `x` per unit weight.
    fn var_at(&self, x: f64) -> f64 {
        let xb = self.x / self.w;
        let sxx = self.xx - self.x * xb;
        1.0 / self.w + (x - xb).powi(2) / sxx
    }
}

/// Prefix sums: `p[k]` over samples `0..k`.
fn prefix(sl: &[Sl], f: impl Fn(&Sl) -> (f64, f64, f64)) -> Vec<Sums> {
    let mut p = vec![Sums::default(); sl.len() + 1];
    for (k, s) in sl.iter().enumerate() {
        let (w, x, y) = f(s);
        p[k + 1] = p[k];
        p[k + 1].add(w, x, y);
    }
    p
}

/// One streak the split found: its samples and their slices' (amplitude,
/// width), in the frame.
#[derive(Debug, Clone)]
pub struct Piece {
    pub pts: Vec<FramePoint>,
    pub ridges: Vec<(f64, f64)>,
}

/// The slices of a profiled line in its (λ, e) coordinates, by λ.
fn slices_of(line: &PolarLine, pts: &[FramePoint], ridges: &[(f64, f64)]) -> Vec<Sl> {
    let mut sl: Vec<Sl> = pts
        .iter()
        .zip(ridges)
        .map(|(p, &(a, s))| Sl {
            lam: line.line.along(p.pos),
            e: line.line.distance(p.pos),
            w: p.w,
            a,
            s,
        })
        .collect();
    sl.sort_by(|a, b| a.lam.total_cmp(&b.lam));
    sl
}

/// The frame point at (λ, e) of `line`.
fn at(line: &PolarLine, lam: f64, e: f64) -> DiscPoint {
    DiscPoint(line.line.point_at(lam).0 + line.line.normal.into_inner() * e)
}

/// A run of slices (by λ) without its islands: the runs of fewer than
/// [`MIN_ISLAND`] slices cut off from the others by gaps of more than
/// [`ISLAND_GAP_PX`]. A change point is a slice index, so a piece can
/// take a lone slice of the other streak across a long gap (where
/// neighbours kept the profile from slicing); at the far end of a short
/// piece such a slice is a lever that turned a line 2.6° of θ_out away
/// from its streak (concave disc × 0.05: a dim streak's 25 slices and one
/// of the bright streak's, 160 px off, ahead of it on the same line).
fn mainland(sl: &[Sl]) -> Vec<Sl> {
    let mut out = Vec::with_capacity(sl.len());
    let mut start = 0;
    for k in 1..=sl.len() {
        if k == sl.len() || gap_before(sl, k) {
            if k - start >= MIN_ISLAND {
                out.extend_from_slice(&sl[start..k]);
            }
            start = k;
        }
    }
    out
}

/// Is there a gap of more than [`ISLAND_GAP_PX`] between slices `k − 1`
/// and `k` (by λ)?
fn gap_before(sl: &[Sl], k: usize) -> bool {
    sl[k].lam - sl[k - 1].lam > ISLAND_GAP_PX
}

/// A run of slices as a piece, as it is (one streak's).
fn piece_of(line: &PolarLine, sl: &[Sl]) -> Piece {
    Piece {
        pts: sl
            .iter()
            .map(|s| FramePoint {
                pos: at(line, s.lam, s.e),
                w: s.w,
                normal: None,
            })
            .collect(),
        ridges: sl.iter().map(|s| (s.a, s.s)).collect(),
    }
}

fn span(sl: &[Sl]) -> f64 {
    match (sl.first(), sl.last()) {
        (Some(a), Some(b)) => b.lam - a.lam,
        _ => 0.0,
    }
}

/// The amplitudes' noise variance: half the median squared difference of
/// neighbouring slices (robust to the steps themselves).
fn amplitude_noise(sl: &[Sl]) -> f64 {
    let d: Vec<f64> = sl
        .windows(2)
        .map(|w| (w[1].a - w[0].a).powi(2) / 2.0)
        .collect();
    // The median of a χ²₁ is 0.455 of its mean.
    median(d) / 0.455
}

/// The change points of the amplitudes' piecewise-linear fit: none, one
/// or two, whichever is cheapest with [`STEP_PENALTY`].
fn amplitude_changes(sl: &[Sl], min_n: usize) -> Vec<usize> {
    amplitude_changes_up_to(sl, min_n, 2)
}

/// Change points are searched on a grid of at most this many, then
/// refined to the slice about the best: a long line's slices (a thousand)
/// would make the pairs of change points too many.
const CHANGE_GRID: usize = 64;

/// [`amplitude_changes`] with at most `most` change points.
fn amplitude_changes_up_to(sl: &[Sl], min_n: usize, most: usize) -> Vec<usize> {
    let n = sl.len();
    let p = prefix(sl, |s| (1.0, s.lam, s.a));
    let ssr = |i: usize, j: usize| p[j].minus(&p[i]).ssr();
    let var = amplitude_noise(sl).max(1e-12);
    let pen = STEP_PENALTY * (n as f64).ln() * var;
    let (lo, hi) = (min_n, n.saturating_sub(min_n));
    if lo > hi {
        return Vec::new();
    }
    let step = (n / CHANGE_GRID).max(1);
    // The range about `c` the refinement searches, within the bounds.
    let near = |c: usize, lo: usize, hi: usize| c.saturating_sub(step).max(lo)..=(c + step).min(hi);
    let one = |cs: &mut dyn Iterator<Item = usize>| {
        cs.map(|c| (ssr(0, c) + ssr(c, n), c))
            .fold((f64::INFINITY, lo), |a, b| if b.0 < a.0 { b } else { a })
    };
    let (_, c) = one(&mut (lo..=hi).step_by(step));
    let (v1, c) = one(&mut near(c, lo, hi));
    let mut best = (ssr(0, n), Vec::new());
    if v1 + pen < best.0 {
        best = (v1 + pen, vec![c]);
    }
    if most >= 2 {
        let two = |pairs: &mut dyn Iterator<Item = (usize, usize)>| {
            pairs
                .filter(|&(a, b)| b >= a + min_n && b <= hi)
                .map(|(a, b)| (ssr(0, a) + ssr(a, b) + ssr(b, n), (a, b)))
                .fold(
                    (f64::INFINITY, (0, 0)),
                    |a, b| if b.0 < a.0 { b } else { a },
                )
        };
        let grid: Vec<usize> = (lo..=hi).step_by(step).collect();
        let (v, (a, b)) = two(&mut grid.iter().flat_map(|&a| grid.iter().map(move |&b| (a, b))));
        if v.is_finite() {
            let (ra, rb) = (near(a, lo, hi), near(b, lo, hi));
            let (v2, (a, b)) = two(&mut ra.flat_map(|a| rb.clone().map(move |b| (a, b))));
            if v2 + 2.0 * pen < best.0 {
                best = (v2 + 2.0 * pen, vec![a, b]);
            }
        }
    }
    best.1
}

/// The amplitude of run `sl` extrapolated to λ by its straight line.
fn amplitude_line(sl: &[Sl]) -> Option<(f64, f64, f64)> {
    let mut s = Sums::default();
    sl.iter().for_each(|x| s.add(1.0, x.lam, x.a));
    s.line()
}

/// Streak B from the bright slices, A being the line and brightness of
/// `dim`.
fn beside(line: &PolarLine, dim: &[Sl], bright: &[Sl]) -> Option<Piece> {
    let mut c = Sums::default();
    dim.iter().for_each(|s| c.add(s.w, s.lam, s.e));
    let (xb, pe, qe) = c.line()?;
    let (xa, pa, qa) = amplitude_line(dim)?;
    let b: Vec<Sl> = bright
        .iter()
        .filter_map(|s| {
            let a_a = pa + qa * (s.lam - xa);
            let a_b = s.a - a_a;
            if a_a <= 0.0 || a_b < MIN_B_SHARE * s.a {
                return None;
            }
            let e_a = pe + qe * (s.lam - xb);
            let e = (s.a * s.e - a_a * e_a) / a_b;
            let var = (s.a / a_b).powi(2) / s.w + (a_a / a_b).powi(2) * c.var_at(s.lam);
            Some(Sl {
                lam: s.lam,
                e,
                w: 1.0 / var,
                a: a_b,
                s: s.s,
            })
        })
        .collect();
    Some(piece_of(line, &b))
}

/// Do the two runs' centres follow one line, within the noise? (Two lines
/// beat one by less than [`KINK_GAIN`].)
fn one_line(l: &[Sl], r: &[Sl]) -> bool {
    let sums = |x: &[Sl]| {
        let mut s = Sums::default();
        x.iter().for_each(|v| s.add(v.w, v.lam, v.e));
        s
    };
    let (a, b) = (sums(l), sums(r));
    let mut both = a;
    r.iter().for_each(|v| both.add(v.w, v.lam, v.e));
    both.ssr() - a.ssr() - b.ssr() < KINK_GAIN
}

/// The split at the amplitude's steps, or `None` when it does not step:
/// the cheapest of none, one or two change points, or, when two are not
/// dim–bright–dim, the best one.
fn step_split(line: &PolarLine, sl: &[Sl], min_n: usize) -> Option<Vec<Piece>> {
    step_split_with(line, sl, amplitude_changes(sl, min_n))
        .or_else(|| step_split_with(line, sl, amplitude_changes_up_to(sl, min_n, 1)))
}

/// The pieces of the amplitude's change points `ch`, when they are a step.
fn step_split_with(line: &PolarLine, sl: &[Sl], ch: Vec<usize>) -> Option<Vec<Piece>> {
    let level = |x: &[Sl]| median(x.iter().map(|s| s.a).collect());
    let stepped = |lo: &[Sl], hi: &[Sl]| level(hi) >= STEP_RATIO * level(lo);
    match ch[..] {
        [c] => {
            let (l, r) = sl.split_at(c);
            let (dim, bright) = if level(l) < level(r) { (l, r) } else { (r, l) };
            if !stepped(dim, bright) {
                return None;
            }
            if gap_before(sl, c) {
                // No slice saw the two together: end to end, each its own
                // streak (A does not run on under B).
                return Some(vec![
                    piece_of(line, &mainland(l)),
                    piece_of(line, &mainland(r)),
                ]);
            }
            Some(vec![piece_of(line, dim), beside(line, dim, bright)?])
        }
        [c1, c2] => {
            let (l, m, r) = (&sl[..c1], &sl[c1..c2], &sl[c2..]);
            if !(stepped(l, m) && stepped(r, m)) {
                return None;
            }
            if one_line(l, r) {
                // Nested: A spans the line, B its bright middle.
                let ends: Vec<Sl> = l.iter().chain(r).copied().collect();
                Some(vec![piece_of(line, &ends), beside(line, &ends, m)?])
            } else {
                // Staggered: each dim end its own streak.
                Some(vec![piece_of(line, l), piece_of(line, r)])
            }
        }
        _ => None,
    }
}

/// The split at a kink of the centres, or `None`.
fn kink_split(line: &PolarLine, sl: &[Sl], min_n: usize) -> Option<Vec<Piece>> {
    let (gain, c) = best_kink(sl, min_n..=sl.len().saturating_sub(min_n))?;
    (gain >= KINK_GAIN).then(|| vec![piece_of(line, &sl[..c]), piece_of(line, &sl[c..])])
}

/// The change point among `at` where two straight lines (one each side)
/// beat one quadratic in λ through all the centres by most, and that gain
/// (weighted squared residuals); `None` when `at` is empty or the
/// quadratic is degenerate.
fn best_kink(sl: &[Sl], at: impl IntoIterator<Item = usize>) -> Option<(f64, usize)> {
    let mut at = at.into_iter().peekable();
    at.peek()?;
    let n = sl.len();
    let p = prefix(sl, |s| (s.w, s.lam, s.e));
    let xy: Vec<(f64, f64)> = sl.iter().map(|s| (s.lam, s.e)).collect();
    let w: Vec<f64> = sl.iter().map(|s| s.w).collect();
    let ssr0 = quadratic_chi2(&xy, &w)?;
    Some(
        at.map(|c| (ssr0 - p[c].ssr() - p[n].minus(&p[c]).ssr(), c))
            .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a }),
    )
}

/// The streaks of a profiled line that is a blend: its pieces, or `None`
/// to keep it as it is.
pub fn split(line: &PolarLine, pts: &[FramePoint], ridges: &[(f64, f64)]) -> Option<Vec<Piece>> {
    let sl = slices_of(line, pts, ridges);
    if sl.len() < 2 * MIN_SLICES || span(&sl) < 2.0 * MIN_PIECE_PX {
        return None;
    }
    // A piece needs MIN_PIECE_PX of the line: about that many slices on
    // an even spacing.
    let min_n = ((MIN_PIECE_PX / span(&sl) * sl.len() as f64) as usize).max(MIN_SLICES);
    let pieces = step_split(line, &sl, min_n).or_else(|| kink_split(line, &sl, min_n))?;
    kept(line, pieces)
}

/// Slices on either side of a gap, fewest, for [`gap_split`] to weigh it.
pub const GAP_SIDE_MIN: usize = 10;

/// The streaks of a profiled line whose slices part at a gap (more than
/// [`ISLAND_GAP_PX`] without one) into runs two lines fit better than one
/// quadratic by [`KINK_GAIN`] (as [`kink_split`] weighs a kink, the
/// change point at the gap): two streaks end to end on nearly one line,
/// which one Hough line took together (one streak hidden over the gap by
/// a neighbour's crossing follows one quadratic across it). Whatever the
/// line's shape: where the two are as bright and as wide, nothing else
/// says so. The pieces as [`split`]'s; `None` to keep the line as it is.
pub fn gap_split(
    line: &PolarLine,
    pts: &[FramePoint],
    ridges: &[(f64, f64)],
) -> Option<Vec<Piece>> {
    let sl = slices_of(line, pts, ridges);
    let n = sl.len();
    if n < 2 * GAP_SIDE_MIN {
        return None;
    }
    // Most lines have no gap: nothing is fitted for them.
    let gaps = (GAP_SIDE_MIN..=n - GAP_SIDE_MIN).filter(|&c| gap_before(&sl, c));
    let (gain, c) = best_kink(&sl, gaps)?;
    if gain < KINK_GAIN {
        return None;
    }
    let (l, r) = sl.split_at(c);
    kept(
        line,
        vec![piece_of(line, &mainland(l)), piece_of(line, &mainland(r))],
    )
}

/// The pieces long enough to be a detectable streak and scattering as
/// one streak's centres do; `None` when none is.
fn kept(line: &PolarLine, pieces: Vec<Piece>) -> Option<Vec<Piece>> {
    let kept: Vec<Piece> = pieces
        .into_iter()
        .filter(|p| p.pts.len() >= MIN_SLICES && piece_span(line, p) >= MIN_PIECE_PX)
        .filter(|p| scatter(line, p) <= MAX_PIECE_SCATTER)
        .collect();
    (!kept.is_empty()).then_some(kept)
}

/// A piece's reduced χ²: its centres' weighted squared residuals about
/// their least-squares quadratic in λ (the profile's own model of a
/// streak bent by gravity), over n − 3. One streak's centres scatter by
/// their own variance, about 1; B taken out of a bright part where the
/// model does not hold (its two ridges not close, a third streak), or a
/// piece of a crossing's fragments, scatters more.
fn scatter(line: &PolarLine, p: &Piece) -> f64 {
    let xy: Vec<(f64, f64)> = p
        .pts
        .iter()
        .map(|q| (line.line.along(q.pos), line.line.distance(q.pos)))
        .collect();
    let w: Vec<f64> = p.pts.iter().map(|q| q.w).collect();
    quadratic_chi2(&xy, &w).map_or(f64::INFINITY, |chi2| {
        chi2 / (xy.len() as f64 - 3.0).max(1.0)
    })
}

fn piece_span(line: &PolarLine, p: &Piece) -> f64 {
    let lam = p.pts.iter().map(|q| line.line.along(q.pos));
    lam.clone().fold(f64::NEG_INFINITY, f64::max) - lam.fold(f64::INFINITY, f64::min)
}

/// The line of a piece and its shape: `None` if its axis is degenerate.
pub fn piece_line(
    piece: &Piece,
    parent: &FittedLine,
    points: &[FramePoint],
) -> Option<(FittedLine, RidgeShape)> {
    let idx: Vec<usize> = (0..piece.pts.len()).collect();
    let Refinement::Refined(line) = principal_axis(&piece.pts, &idx) else {
        return None;
    };
    let lam: Vec<f64> = piece.pts.iter().map(|p| line.line.along(p.pos)).collect();
    let lo = lam.iter().copied().fold(f64::INFINITY, f64::min) - END_TRIM_PX;
    let hi = lam.iter().copied().fold(f64::NEG_INFINITY, f64::max) + END_TRIM_PX;
    let members = parent
        .members
        .iter()
        .copied()
        .filter(|&k| {
            let p = points[k].pos;
            let l = line.line.along(p);
            (lo..=hi).contains(&l) && line.line.distance(p).abs() <= 1.5
        })
        .collect();
    let along = |f: fn(&(f64, f64)) -> f64| -> Vec<(f64, f64)> {
        lam.iter()
            .zip(&piece.ridges)
            .map(|(&l, r)| (l, f(r)))
            .collect()
    };
    let widths = along(|r| r.1);
    let shape = RidgeShape {
        width_px: median(piece.ridges.iter().map(|r| r.1).collect()),
        amplitude_step: amplitude_step(along(|r| r.0)),
        width_trend: width_trend(&widths),
        width_bend: width_bend(&widths),
        beside: None,
    };
    Some((
        FittedLine {
            line,
            members,
            lam_min: lo,
            lam_max: hi,
            rms_px: parent.rms_px,
        },
        shape,
    ))
}

/// A piece this close to another line (median distance of its centres,
/// pixels) is that line's streak, already measured.
pub const DUPLICATE_PX: f64 = 1.0;

/// Does piece `p` lie along segment `s` (another line's streak)?
fn along_segment(p: &Piece, s: &Segment) -> bool {
    let d: Vec<f64> = p
        .pts
        .iter()
        .map(|q| to_segment([q.pos.0.x, q.pos.0.y], s.0, s.1))
        .collect();
    median(d) <= DUPLICATE_PX
}

/// A line as a later stage gives it: its line, its samples and its shape.
pub type LinePiece = (FittedLine, Vec<FramePoint>, RidgeShape);

/// The lines, samples and shapes with each line that has a replacement
/// (`Some`) replaced by its pieces, in its place, and the others as they
/// are.
pub fn replace_lines(
    lines: Vec<FittedLine>,
    samples: Vec<Vec<FramePoint>>,
    shapes: Vec<Option<RidgeShape>>,
    replacements: Vec<Option<Vec<LinePiece>>>,
) -> (
    Vec<FittedLine>,
    Vec<Vec<FramePoint>>,
    Vec<Option<RidgeShape>>,
) {
    let mut out = (Vec::new(), Vec::new(), Vec::new());
    for (((l, s), sh), r) in lines.into_iter().zip(samples).zip(shapes).zip(replacements) {
        match r {
            Some(v) => {
                for (fl, pts, shape) in v {
                    out.0.push(fl);
                    out.1.push(pts);
                    out.2.push(Some(shape));
                }
            }
            None => {
                out.0.push(l);
                out.1.push(s);
                out.2.push(sh);
            }
        }
    }
    out
}

/// Every blend of `lines` split into its streaks, in place of the line.
pub fn split_lines(
    points: &[FramePoint],
    lines: Vec<FittedLine>,
    samples: Vec<Vec<FramePoint>>,
    shapes: Vec<Option<RidgeShape>>,
    ridges: Vec<Vec<(f64, f64)>>,
) -> (
    Vec<FittedLine>,
    Vec<Vec<FramePoint>>,
    Vec<Option<RidgeShape>>,
) {
    let segs: Vec<Segment> = lines.iter().map(segment).collect();
    let replacements = (0..lines.len())
        .map(|i| {
            let (l, s, r) = (&lines[i], &samples[i], &ridges[i]);
            let others = |p: &Piece| {
                !segs
                    .iter()
                    .enumerate()
                    .any(|(j, sg)| j != i && along_segment(p, sg))
            };
            shapes[i]
                .filter(is_parted_blend)
                .and_then(|_| split(&l.line, s, r))
                .or_else(|| gap_split(&l.line, s, r))
                .map(|ps| ps.into_iter().filter(others).collect::<Vec<_>>())
                .map(|ps| {
                    ps.iter()
                        .filter_map(|p| {
                            piece_line(p, l, points).map(|(fl, shape)| (fl, p.pts.clone(), shape))
                        })
                        // A piece that is a blend itself stands for no one
                        // streak (in a crowd most are): it is dropped.
                        .filter(|x| !is_parted_blend(&x.2))
                        .collect::<Vec<_>>()
                })
                .filter(|v| !v.is_empty())
        })
        .collect();
    replace_lines(lines, samples, shapes, replacements)
}

#[cfg(test)]
mod tests {
    //! Literal slices with known answers: centres and amplitudes drawn
    //! from the test's own streaks (no image, no fit), so that each
    //! piece's centres can be checked against the streak it stands for.
    use super::*;

    /// The seed line all slices are given along.
    fn seed() -> PolarLine {
        PolarLine::new(0.3, 50.0)
    }

    /// Slices at λ = 0, 1, …, 399 of `seed`, centre `e(λ)`, amplitude
    /// `a(λ)`, width 1.1 px and a centre sd of 0.05 px.
    fn slices(
        e: impl Fn(f64) -> f64,
        a: impl Fn(f64) -> f64,
    ) -> (Vec<FramePoint>, Vec<(f64, f64)>) {
        slices_of_width(e, a, |_| 1.1)
    }

    /// [`slices`] with a width `s(λ)`.
    fn slices_of_width(
        e: impl Fn(f64) -> f64,
        a: impl Fn(f64) -> f64,
        s: impl Fn(f64) -> f64,
    ) -> (Vec<FramePoint>, Vec<(f64, f64)>) {
        (0..400)
            .map(|k| {
                let lam = k as f64;
                (
                    FramePoint {
                        pos: at(&seed(), lam, e(lam)),
                        w: 400.0,
                        normal: None,
                    },
                    (a(lam), s(lam)),
                )
            })
            .unzip()
    }

    /// A blend of `pts` along the seed, as the profile leaves it.
    fn blend_line() -> FittedLine {
        FittedLine {
            line: seed(),
            members: Vec::new(),
            lam_min: -7.0,
            lam_max: 406.0,
            rms_px: 0.1,
        }
    }

    fn blend_shape() -> RidgeShape {
        RidgeShape {
            width_px: 1.1,
            amplitude_step: 0.2,
            width_trend: 0.0,
            width_bend: 0.0,
            beside: None,
        }
    }

    /// A piece's (λ, e) on the seed, by λ.
    fn le(p: &Piece) -> Vec<(f64, f64)> {
        let l = seed();
        let mut v: Vec<(f64, f64)> = p
            .pts
            .iter()
            .map(|q| (l.line.along(q.pos), l.line.distance(q.pos)))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    }

    #[test]
    fn sums_fit_a_literal_line() {
        let mut s = Sums::default();
        for (w, x) in [(1.0, 0.0), (2.0, 1.0), (1.0, 3.0)] {
            s.add(w, x, 2.0 - 0.5 * x);
        }
        // x̄ = (0 + 2 + 3) / 4 = 1.25, y(x̄) = 1.375, slope −0.5, exact.
        let (xb, p, q) = s.line().unwrap();
        assert!((xb - 1.25).abs() < 1e-12 && (p - 1.375).abs() < 1e-12 && (q + 0.5).abs() < 1e-12);
        assert!(s.ssr() < 1e-12);
        // Sxx = 1·1.5625 + 2·0.0625 + 1·3.0625 = 4.75: var(x = 3) = 1/4 + 1.75²/4.75.
        assert!((s.var_at(3.0) - (0.25 + 1.75f64.powi(2) / 4.75)).abs() < 1e-12);
        // One point off by 1 (weight 2) of three: the residual by hand.
        let mut t = Sums::default();
        for (w, x, y) in [(1.0, 0.0, 0.0), (2.0, 1.0, 1.0), (1.0, 2.0, 0.0)] {
            t.add(w, x, y);
        }
        // Slope 0 by symmetry, mean 0.5: Σ w r² = 0.25 + 2·0.25 + 0.25 = 1.
        assert!((t.ssr() - 1.0).abs() < 1e-12);
    }

    /// Two streaks end to end on nearly one line with 100 px between
    /// them where nothing was sliced but one slice of the bright one, 50
    /// px past its end (a neighbour kept the profile from the rest): the
    /// bright streak B over λ 0–150, the dim A over 250–400, 2.5 px off
    /// B's line and 0.3° across it. No slice saw the two together, so the
    /// pieces are the two runs as they are: B's centres exactly, A's
    /// without B's lone slice (a lever 150 px from A's far end, which the
    /// step's change point had given A), not B taken out of A's
    /// extrapolation.
    #[test]
    fn end_to_end_streaks_across_a_gap_are_their_own_runs() {
        let eb = |l: f64| 0.2 + 0.001 * l;
        let ea = |l: f64| 2.7 + 0.001 * l + 0.3f64.to_radians().tan() * (l - 250.0);
        let (all_pts, all_ridges) = slices(
            |l| if l < 225.0 { eb(l) } else { ea(l) },
            |l| if l < 225.0 { 65.0 } else { 35.0 },
        );
        let keep = |l: f64| !(l > 150.0 && l < 250.0) || l == 200.0;
        let (pts, ridges): (Vec<FramePoint>, Vec<(f64, f64)>) = all_pts
            .into_iter()
            .zip(all_ridges)
            .filter(|(p, _)| keep(seed().line.along(p.pos).round()))
            .unzip();
        let p = split(&seed(), &pts, &ridges).expect("a split");
        assert_eq!(p.len(), 2);
        let (b, a) = {
            let (x, y) = (le(&p[0]), le(&p[1]));
            if x[0].0 < y[0].0 { (x, y) } else { (y, x) }
        };
        assert_eq!(b.len(), 151, "{:?}", (b.first(), b.last()));
        assert!(
            b.iter()
                .all(|&(l, e)| l <= 150.0 + 1e-9 && (e - eb(l)).abs() < 1e-9)
        );
        assert_eq!(a.len(), 150, "{:?}", (a.first(), a.last()));
        assert!(
            a.iter()
                .all(|&(l, e)| l >= 250.0 - 1e-9 && (e - ea(l)).abs() < 1e-9)
        );
    }

    /// Slices 0–399 of `e`, `a` as one streak's (width 1.1) without those
    /// in (`gap.0`, `gap.1`).
    fn with_gap(
        e: impl Fn(f64) -> f64,
        a: impl Fn(f64) -> f64,
        gap: (f64, f64),
    ) -> (Vec<FramePoint>, Vec<(f64, f64)>) {
        let (pts, ridges) = slices(e, a);
        pts.into_iter()
            .zip(ridges)
            .filter(|(p, _)| {
                let l = seed().line.along(p.pos).round();
                l <= gap.0 || l >= gap.1
            })
            .unzip()
    }

    /// Two streaks end to end across 100 px without slices, as bright and
    /// as wide (no step, no trend: no blend flag), B 1 px off A's line and
    /// 0.1° across it at the gap (one Hough band holds both): two lines
    /// beat one quadratic by about 2 700 (0.3 px off, about 150), and
    /// the gap split gives each its own centres. One streak bent by
    /// gravity (0.5 px of sagitta over the line) across the same gap is
    /// one quadratic and is not split, nor is a line without a gap.
    #[test]
    fn a_gap_parts_two_streaks_but_not_one() {
        let ea = |l: f64| 0.1 + 0.001 * l;
        let eb = |l: f64| ea(250.0) + 1.0 + (0.001 + 0.1f64.to_radians()) * (l - 250.0);
        let e = |l: f64| if l < 200.0 { ea(l) } else { eb(l) };
        let (pts, ridges) = with_gap(e, |_| 60.0, (150.0, 250.0));
        let p = gap_split(&seed(), &pts, &ridges).expect("a split");
        assert_eq!(p.len(), 2);
        let (x, y) = (le(&p[0]), le(&p[1]));
        let (a, b) = if x[0].0 < y[0].0 { (x, y) } else { (y, x) };
        assert_eq!((a.len(), b.len()), (151, 150));
        assert!(
            a.iter()
                .all(|&(l, e)| l <= 150.0 + 1e-9 && (e - ea(l)).abs() < 1e-9)
        );
        assert!(
            b.iter()
                .all(|&(l, e)| l >= 250.0 - 1e-9 && (e - eb(l)).abs() < 1e-9)
        );
        let bent = |l: f64| 0.1 + 0.001 * l + 0.5 * (1.0 - ((l - 200.0) / 200.0).powi(2));
        let (pts, ridges) = with_gap(bent, |_| 60.0, (150.0, 250.0));
        assert!(gap_split(&seed(), &pts, &ridges).is_none());
        let (pts, ridges) = slices(e, |_| 60.0);
        assert!(gap_split(&seed(), &pts, &ridges).is_none());
    }

    /// Islands by hand: runs of fewer than [`MIN_ISLAND`] slices beyond a
    /// gap of more than [`ISLAND_GAP_PX`] go, longer runs and shorter
    /// gaps stay.
    #[test]
    fn mainland_drops_only_short_runs_beyond_long_gaps() {
        let sl = |lams: &[f64]| -> Vec<Sl> {
            lams.iter()
                .map(|&lam| Sl {
                    lam,
                    e: 0.0,
                    w: 1.0,
                    a: 1.0,
                    s: 1.0,
                })
                .collect()
        };
        let lam = |v: &[Sl]| v.iter().map(|s| s.lam).collect::<Vec<_>>();
        let body: Vec<f64> = (0..30).map(|k| k as f64).collect();
        // A lone slice 21 px past the body goes; 20 px past, it stays.
        let mut v = body.clone();
        v.push(50.0);
        assert_eq!(lam(&mainland(&sl(&v))), body);
        let mut v = body.clone();
        v.push(49.0);
        assert_eq!(lam(&mainland(&sl(&v))), v);
        // Four slices before a long gap go; five stay.
        let four = [-40.0, -39.0, -38.0, -37.0];
        let v: Vec<f64> = four.iter().copied().chain(body.iter().copied()).collect();
        assert_eq!(lam(&mainland(&sl(&v))), body);
        let v: Vec<f64> = [-41.0]
            .iter()
            .chain(&four)
            .copied()
            .chain(body.iter().copied())
            .collect();
        assert_eq!(lam(&mainland(&sl(&v))), v);
    }

    /// Streak A spans the line; B, 0.5 px off and 0.11° across it, runs
    /// with it over its first 150 px, as bright: the bright slices hold
    /// their amplitude-weighted mean. The split gives A's centres from its
    /// dim slices and B's, recovered from the bright ones, to 1e-9 px.
    #[test]
    fn a_step_gives_both_streaks() {
        let ea = |l: f64| 0.2 + 0.001 * l;
        let eb = |l: f64| -0.3 + 0.003 * l;
        let (aa, ab) = (70.0, 60.0);
        let (pts, ridges) = slices(
            |l| {
                if l < 150.0 {
                    (aa * ea(l) + ab * eb(l)) / (aa + ab)
                } else {
                    ea(l)
                }
            },
            |l| if l < 150.0 { aa + ab } else { aa },
        );
        let p = split(&seed(), &pts, &ridges).expect("a split");
        assert_eq!(p.len(), 2);
        let (a, b) = (le(&p[0]), le(&p[1]));
        assert!(
            a.iter()
                .all(|&(l, e)| l >= 150.0 && (e - ea(l)).abs() < 1e-9)
        );
        assert!(a.len() >= 240, "{}", a.len());
        assert!(
            b.iter()
                .all(|&(l, e)| l < 150.0 && (e - eb(l)).abs() < 1e-9)
        );
        assert!(b.len() >= 140, "{}", b.len());
        // B's centres are less sure than the slices': a_B / a of them.
        assert!(
            p[1].pts
                .iter()
                .all(|q| q.w < 400.0 * (ab / (aa + ab)).powi(2))
        );
        // B's amplitude is what the slice held besides A's.
        assert!(p[1].ridges.iter().all(|r| (r.0 - ab).abs() < 1e-9));
    }

    /// Two streaks staggered along the line: A alone, both, B alone. Not
    /// on one line (0.23° apart), so each dim end is its own streak.
    #[test]
    fn staggered_streaks_give_their_own_ends() {
        let ea = |l: f64| 0.5 + 0.0 * l;
        let eb = |l: f64| -0.5 + 0.004 * l;
        let (pts, ridges) = slices(
            |l| match l {
                l if l < 150.0 => ea(l),
                l if l < 250.0 => 0.5 * (ea(l) + eb(l)),
                l => eb(l),
            },
            |l| {
                if (150.0..250.0).contains(&l) {
                    120.0
                } else {
                    60.0
                }
            },
        );
        let p = split(&seed(), &pts, &ridges).expect("a split");
        assert_eq!(p.len(), 2);
        let (a, b) = (le(&p[0]), le(&p[1]));
        assert!(
            a.iter()
                .all(|&(l, e)| l < 150.0 && (e - ea(l)).abs() < 1e-12)
        );
        assert!(
            b.iter()
                .all(|&(l, e)| l >= 250.0 && (e - eb(l)).abs() < 1e-12)
        );
        assert_eq!((a.len(), b.len()), (150, 150));
    }

    /// A second streak in the middle of one that spans the line: the two
    /// dim ends are on one line, which is A; B is what the middle holds.
    #[test]
    fn a_nested_streak_is_taken_out_of_the_middle() {
        let ea = |l: f64| 0.1 + 0.0005 * l;
        let eb = |l: f64| 0.9 - 0.002 * l;
        let (pts, ridges) = slices(
            |l| {
                if (120.0..280.0).contains(&l) {
                    0.5 * (ea(l) + eb(l))
                } else {
                    ea(l)
                }
            },
            |l| {
                if (120.0..280.0).contains(&l) {
                    100.0
                } else {
                    50.0
                }
            },
        );
        let p = split(&seed(), &pts, &ridges).expect("a split");
        assert_eq!(p.len(), 2);
        let (a, b) = (le(&p[0]), le(&p[1]));
        let middle = |l: f64| (119.5..279.5).contains(&l);
        assert!(
            a.iter()
                .all(|&(l, e)| !middle(l) && (e - ea(l)).abs() < 1e-9)
        );
        assert_eq!(a.len(), 240);
        assert!(
            b.iter()
                .all(|&(l, e)| middle(l) && (e - eb(l)).abs() < 1e-9)
        );
        assert_eq!(b.len(), 160);
    }

    /// Two streaks end to end at 0.57° of one brightness: split at the
    /// kink, each piece its own streak's centres.
    #[test]
    fn a_kink_splits_end_to_end_streaks() {
        let e = |l: f64| if l < 200.0 { 0.0 } else { 0.01 * (l - 200.0) };
        let (pts, ridges) = slices(e, |_| 80.0);
        let p = split(&seed(), &pts, &ridges).expect("a split");
        assert_eq!(p.len(), 2);
        let (a, b) = (le(&p[0]), le(&p[1]));
        // The junction is where the centres bend, to within a few slices.
        let (ea, sb) = (a.last().unwrap().0, b[0].0);
        assert!(
            (ea - 199.0).abs() <= 3.0 && (sb - 200.0).abs() <= 3.0,
            "{ea} {sb}"
        );
        assert!(a.iter().chain(&b).all(|&(l, x)| (x - e(l)).abs() < 1e-12));
    }

    /// One streak, bent by gravity (a quadratic, 0.5 px over the line),
    /// its brightness halving smoothly along it: no split. So is a kink
    /// below the gain (0.02° over 200 px).
    #[test]
    fn one_streak_is_not_split() {
        let bent = |l: f64| 0.5 * (l / 400.0).powi(2) - 0.1;
        let (pts, ridges) = slices(bent, |l| 80.0 * (1.0 - l / 800.0));
        assert!(split(&seed(), &pts, &ridges).is_none());
        let slight = |l: f64| if l < 200.0 { 0.0 } else { 0.0004 * (l - 200.0) };
        let (pts, ridges) = slices(slight, |_| 80.0);
        assert!(split(&seed(), &pts, &ridges).is_none());
    }

    /// The reduced χ² of a piece whose centres alternate ±0.1 px about a
    /// straight line: 1 at a centre sd of 0.1 px (their own variance), 9
    /// at 1/30 px, past the limit.
    #[test]
    fn scatter_is_the_centres_reduced_chi2() {
        let piece = |w: f64| Piece {
            pts: (0..100)
                .map(|k| FramePoint {
                    pos: at(
                        &seed(),
                        k as f64,
                        0.3 + 0.002 * k as f64 + 0.1 * (-1f64).powi(k),
                    ),
                    w,
                    normal: None,
                })
                .collect(),
            ridges: vec![(80.0, 1.1); 100],
        };
        let one = scatter(&seed(), &piece(100.0));
        // The quadratic takes out almost nothing of an alternation: the
        // residual sum is within 1 % of n · 1, over n − 3.
        assert!((one - 100.0 / 97.0).abs() < 0.02, "{one}");
        let nine = scatter(&seed(), &piece(900.0));
        assert!((nine / one - 9.0).abs() < 1e-9, "{nine} {one}");
        assert!(nine > MAX_PIECE_SCATTER && one < MAX_PIECE_SCATTER);
    }

    /// A piece that is a blend itself is dropped: two streaks end to end
    /// (a kink) of which the second widens by 27 % along it (its own width
    /// trend, as two streaks diverging would): only the first is left.
    #[test]
    fn a_piece_that_is_a_blend_is_dropped() {
        let e = |l: f64| if l < 200.0 { 0.0 } else { 0.01 * (l - 200.0) };
        let s = |l: f64| {
            if l < 200.0 {
                1.1
            } else {
                1.0 + 0.3 * (l - 200.0) / 200.0
            }
        };
        let (pts, ridges) = slices_of_width(e, |_| 80.0, s);
        let p = split(&seed(), &pts, &ridges).expect("a split");
        assert_eq!(p.len(), 2);
        let (lines, samples, shapes) = split_lines(
            &[],
            vec![blend_line()],
            vec![pts],
            vec![Some(blend_shape())],
            vec![ridges],
        );
        assert_eq!(lines.len(), 1);
        let l = seed();
        assert!(samples[0].iter().all(|q| l.line.along(q.pos) < 203.0));
        assert!(shapes[0].unwrap().width_trend.abs() < 1e-9);
    }

    /// `split_lines` leaves a line whose shape is no blend's as it is,
    /// however its slices step, and replaces a blend by its pieces.
    #[test]
    fn only_blends_are_split() {
        let (pts, ridges) = slices(|_| 0.0, |l| if l < 150.0 { 130.0 } else { 70.0 });
        let line = FittedLine {
            line: seed(),
            members: Vec::new(),
            lam_min: -7.0,
            lam_max: 406.0,
            rms_px: 0.1,
        };
        let shape = |step| RidgeShape {
            width_px: 1.1,
            amplitude_step: step,
            width_trend: 0.0,
            width_bend: 0.0,
            beside: None,
        };
        let run = |step| {
            split_lines(
                &[],
                vec![line.clone()],
                vec![pts.clone()],
                vec![Some(shape(step))],
                vec![ridges.clone()],
            )
        };
        let (kept, s, _) = run(0.01);
        assert_eq!(kept.len(), 1);
        assert_eq!(kept[0], line);
        assert_eq!(s[0].len(), 400);
        let (two, s, shapes) = run(0.2);
        assert_eq!(two.len(), 2);
        assert_eq!(s[0].len() + s[1].len(), 400);
        // Each piece is one streak: no step left in its brightness.
        assert!(shapes.iter().all(|x| x.unwrap().amplitude_step < 1e-9));
    }
}
