//! The column pass of the filter: whole row segments swept at once (one
//! column per lane), in `STRIP`-wide blocks grouped onto threads, written
//! straight into the window's layout (no image-sized transpose).

use rayon::prelude::*;

use super::Hole;
use super::kernel::Recursion;
use super::real::Real;

/// Width of the column strips handed to the threads: wide enough for
/// vectorised inner loops, narrow enough that a strip of every buffer stays
/// in cache during its two sweeps.
const STRIP: usize = 64;

/// One `STRIP`-wide block of columns of the column pass: its columns
/// `j0..j1` relative to its group's first column, and its row intervals
/// (from [`Hole::intervals`] on the block alone, so they do not depend on
/// how the blocks are grouped onto threads).
struct ColumnBlock {
    j0: usize,
    j1: usize,
    rows: Vec<(usize, usize)>,
}

impl ColumnBlock {
    /// The interval holding row `r`, if any.
    #[inline]
    fn interval(&self, r: usize) -> Option<(usize, usize)> {
        self.rows
            .iter()
            .copied()
            .find(|&(r0, r1)| r >= r0 && r < r1)
    }
}

/// A run of adjacent columns of a group that share one row interval at a
/// given row (or that all lie in the hole there): one call of the inner
/// kernels serves them all.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Span {
    j0: usize,
    j1: usize,
    rows: Option<(usize, usize)>,
}

/// For each of the `h` rows, the group's blocks merged into spans (most
/// rows, away from the hole, are a single span).
fn row_spans(blocks: &[ColumnBlock], h: usize) -> Vec<Vec<Span>> {
    (0..h)
        .map(|r| {
            let mut spans: Vec<Span> = Vec::new();
            for b in blocks {
                let rows = b.interval(r);
                match spans.last_mut() {
                    Some(s) if s.rows == rows && s.j1 == b.j0 => s.j1 = b.j1,
                    _ => spans.push(Span {
                        j0: b.j0,
                        j1: b.j1,
                        rows,
                    }),
                }
            }
            spans
        })
        .collect()
}

/// One recursion of the column pass over a group: its coefficients, its
/// source (`w` wide, row-major) and the group's row segments of its output,
/// with its scratch rows.
struct ColumnJob<'a, T> {
    rec: Recursion<T>,
    src: &'a [T],
    out: Vec<&'a mut [T]>,
    init: Vec<T>,
    ym: [Vec<T>; 2],
}

/// The column pass of several recursions over a group of columns starting
/// at column `c0`: `job.out[r]` is row `r`'s segment of a job's output over
/// the group. The sweeps go row by row across the whole group and, within a
/// row, through every job, so memory is read in order, a source row read
/// by two jobs is read from cache the second time, and the inner loops
/// vectorise over long runs. Each span's row interval is filtered on its
/// own, its ends replicated; rows outside every interval are set to zero.
fn column_group<T: Real>(jobs: &mut [ColumnJob<T>], w: usize, c0: usize, spans: &[Vec<Span>]) {
    let h = spans.len();
    for job in jobs.iter_mut() {
        let n = job.out.first().map_or(0, |r| r.len());
        job.init.resize(n, T::zero());
        job.ym[0].resize(n, T::zero());
        job.ym[1].resize(n, T::zero());
    }
    // Causal pass: rows r0−1 and r0−2 of an interval take the steady state
    // of its row r0. Rows outside every interval (the hole) are set to zero.
    for (r, row_spans) in spans.iter().enumerate() {
        for job in jobs.iter_mut() {
            let rec = job.rec;
            let src = job.src;
            let row = |r: usize, s: &Span| &src[r * w + c0 + s.j0..r * w + c0 + s.j1];
            let (done, rest) = job.out.split_at_mut(r);
            let cur = &mut *rest[0];
            for sp in row_spans {
                let Some((r0, _)) = sp.rows else {
                    cur[sp.j0..sp.j1].fill(T::zero());
                    continue;
                };
                let x = row(r, sp);
                let ini = &mut job.init[sp.j0..sp.j1];
                if r == r0 {
                    for (i, v) in ini.iter_mut().zip(x) {
                        *i = rec.causal_gain * *v;
                    }
                }
                let xp = row(if r > r0 { r - 1 } else { r0 }, sp);
                let p1: &[T] = if r > r0 {
                    &done[r - 1][sp.j0..sp.j1]
                } else {
                    ini
                };
                let p2: &[T] = if r > r0 + 1 {
                    &done[r - 2][sp.j0..sp.j1]
                } else {
                    ini
                };
                let c = [rec.n0, rec.n1, rec.d1, rec.d2];
                T::causal_row(&mut cur[sp.j0..sp.j1], x, xp, p1, p2, c);
            }
        }
    }
    // Anticausal pass: rows r1 and r1+1 of an interval replicate its row
    // r1−1. y⁻(r+2) and y⁻(r+1) live in the scratch rows of parities r and
    // r+1; the new y⁻(r) overwrites y⁻(r+2).
    for r in (0..h).rev() {
        for job in jobs.iter_mut() {
            let rec = job.rec;
            let src = job.src;
            let row = |r: usize, s: &Span| &src[r * w + c0 + s.j0..r * w + c0 + s.j1];
            let [ya, yb] = &mut job.ym;
            let (y2, y1) = if r % 2 == 0 { (ya, yb) } else { (yb, ya) };
            let cur = &mut *job.out[r];
            for sp in &spans[r] {
                let Some((_, r1)) = sp.rows else {
                    continue;
                };
                let (z2, z1) = (&mut y2[sp.j0..sp.j1], &mut y1[sp.j0..sp.j1]);
                if r + 1 == r1 {
                    for ((p, q), v) in z1.iter_mut().zip(z2.iter_mut()).zip(row(r, sp)) {
                        *p = rec.anticausal_gain * *v;
                        *q = *p;
                    }
                }
                let x1 = row((r + 1).min(r1 - 1), sp);
                let x2 = row((r + 2).min(r1 - 1), sp);
                let c = [rec.m1, rec.m2, rec.d1, rec.d2];
                T::anticausal_row(&mut cur[sp.j0..sp.j1], z2, z1, x1, x2, c);
            }
        }
    }
}

/// Splits a row-major `w`-wide buffer into per-group lists of row segments
/// (`gw` columns each), so threads own disjoint column groups.
fn group_rows<T>(buf: &mut [T], w: usize, gw: usize) -> Vec<Vec<&mut [T]>> {
    let h = buf.len() / w;
    let mut groups: Vec<Vec<&mut [T]>> =
        (0..w.div_ceil(gw)).map(|_| Vec::with_capacity(h)).collect();
    for row in buf.chunks_mut(w) {
        for (group, seg) in groups.iter_mut().zip(row.chunks_mut(gw)) {
            group.push(seg);
        }
    }
    groups
}

/// The three column passes over a `w × h` window: `smooth = g·gx`,
/// `across_rows = f·gx`, `across_columns = g·fx` (`gx`, `fx`: the row
/// passes of `g` and `f`). One group of whole blocks per thread; every
/// output pixel is written, the hole's with zeros.
#[allow(clippy::too_many_arguments)]
pub(super) fn column_pass<T: Real>(
    g: Recursion<T>,
    f: Recursion<T>,
    gx: &[T],
    fx: &[T],
    w: usize,
    h: usize,
    hole: Option<&Hole>,
    smooth: &mut [T],
    across_columns: &mut [T],
    across_rows: &mut [T],
) {
    let n_blocks = w.div_ceil(STRIP);
    let per = n_blocks.div_ceil(rayon::current_num_threads().max(1));
    let gw = per * STRIP;
    let jobs: Vec<_> = group_rows(smooth, w, gw)
        .into_iter()
        .zip(group_rows(across_columns, w, gw))
        .zip(group_rows(across_rows, w, gw))
        .enumerate()
        .collect();
    jobs.into_par_iter().for_each(|(k, ((sm, cx), ry))| {
        let c0 = k * gw;
        let c1 = (c0 + gw).min(w);
        let blocks: Vec<ColumnBlock> = (c0..c1)
            .step_by(STRIP)
            .map(|b0| {
                let b1 = (b0 + STRIP).min(c1);
                ColumnBlock {
                    j0: b0 - c0,
                    j1: b1 - c0,
                    rows: Hole::intervals(hole, b0, b1, h),
                }
            })
            .collect();
        let spans = row_spans(&blocks, h);
        let job = |rec: Recursion<T>, src, out| ColumnJob {
            rec,
            src,
            out,
            init: Vec::new(),
            ym: [Vec::new(), Vec::new()],
        };
        let mut jobs = [job(g, gx, sm), job(f, gx, ry), job(g, fx, cx)];
        column_group(&mut jobs, w, c0, &spans);
    });
}
