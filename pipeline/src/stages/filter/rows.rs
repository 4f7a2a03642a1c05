//! The row pass of the filter: blocks of `LANES` rows at once, one row per
//! vector lane, the block interleaved in a small per-thread scratch.

use rayon::prelude::*;

use super::kernel::Recursion;
use super::real::{LANES, Real};
use super::{Hole, resize_dirty};

/// Rows per block of the row pass: the recursions of `LANES` neighbouring
/// rows run side by side in the lanes of `[T; LANES]` arrays, which the
/// compiler maps onto vector registers.
type Lanes<T> = [T; LANES];

/// Per-thread scratch of the row pass: a block of `LANES` rows interleaved
/// (`x[u][l]` is pixel `u` of the block's row `l`) and the causal outputs
/// of both kernels in the same layout.
struct RowScratch<T> {
    x: Vec<Lanes<T>>,
    ya: Vec<Lanes<T>>,
    yb: Vec<Lanes<T>>,
}

impl<T: Real> RowScratch<T> {
    fn new(w: usize) -> Self {
        let z = [T::zero(); LANES];
        RowScratch {
            x: vec![z; w],
            ya: vec![z; w],
            yb: vec![z; w],
        }
    }
}

/// The row pass of two recursions `ra`, `rb` over the `nl ≤ LANES` rows
/// of one block starting at row `r0` of `src` (`w` wide), on the column
/// intervals `cols` (each filtered on its own, its ends replicated). The
/// results go to `oa`, `ob` (the block's rows, row-major); columns outside
/// every interval are left as they are. Lanes past `nl` repeat the last
/// row and are discarded. Returns the largest absolute value of the rows.
#[allow(clippy::too_many_arguments)]
fn row_block<T: Real>(
    ra: &Recursion<T>,
    rb: &Recursion<T>,
    src: &[T],
    w: usize,
    r0: usize,
    nl: usize,
    cols: &[(usize, usize)],
    oa: &mut [T],
    ob: &mut [T],
    s: &mut RowScratch<T>,
) -> T {
    let mut level = T::zero();
    let rows: [&[T]; LANES] = std::array::from_fn(|l| {
        let r = r0 + l.min(nl - 1);
        &src[r * w..(r + 1) * w]
    });
    for row in &rows[..nl] {
        level = level.max_of(T::max_abs(row));
    }
    // Interleaved in 8 × 8 tiles, a fixed-size transpose the compiler can
    // turn into shuffles.
    let tiles = w / LANES;
    for (t, tile) in s.x[..tiles * LANES].chunks_exact_mut(LANES).enumerate() {
        let u = t * LANES;
        let block: [[T; LANES]; LANES] = std::array::from_fn(|l| {
            rows[l][u..u + LANES]
                .try_into()
                .unwrap_or([T::zero(); LANES])
        });
        for (k, xu) in tile.iter_mut().enumerate() {
            *xu = std::array::from_fn(|l| block[l][k]);
        }
    }
    for (u, xu) in s.x.iter_mut().enumerate().skip(tiles * LANES) {
        *xu = std::array::from_fn(|l| rows[l][u]);
    }
    // The columns outside every interval (the hole) are set to zero.
    let mut next = 0;
    for &(u0, u1) in cols.iter().chain(std::iter::once(&(w, w))) {
        let (u0, u1) = (u0.min(w), u1.min(w));
        if u0 > next {
            for l in 0..nl {
                oa[l * w + next..l * w + u0].fill(T::zero());
                ob[l * w + next..l * w + u0].fill(T::zero());
            }
        }
        next = next.max(u1);
        if u0 >= u1 {
            continue;
        }
        let x = &s.x[u0..u1];
        let (ya, yb) = (&mut s.ya[u0..u1], &mut s.yb[u0..u1]);
        let (ca, cb) = ([ra.n0, ra.n1, ra.d1, ra.d2], [rb.n0, rb.n1, rb.d1, rb.d2]);
        T::causal_lanes(ya, x, ca, ra.causal_gain);
        T::causal_lanes(yb, x, cb, rb.causal_gain);
        let (ca, cb) = ([ra.m1, ra.m2, ra.d1, ra.d2], [rb.m1, rb.m2, rb.d1, rb.d2]);
        T::anticausal_lanes(ya, x, ca, ra.anticausal_gain);
        T::anticausal_lanes(yb, x, cb, rb.anticausal_gain);
        // Back to the block's rows.
        for l in 0..nl {
            let row_a = &mut oa[l * w + u0..l * w + u1];
            for (o, y) in row_a.iter_mut().zip(ya.iter()) {
                *o = y[l];
            }
            let row_b = &mut ob[l * w + u0..l * w + u1];
            for (o, y) in row_b.iter_mut().zip(yb.iter()) {
                *o = y[l];
            }
        }
    }
    level
}

/// Row pass of two recursions over the whole window, blocks of `LANES`
/// rows in parallel. Pixels inside `hole` (the conservative intervals of
/// [`Hole::intervals`], per block) are left at zero. The outputs go to
/// `a` and `b` (resized to `w × h`); returns the largest absolute value of
/// the window.
#[allow(clippy::too_many_arguments)]
pub(super) fn row_pass<T: Real>(
    ra: &Recursion<T>,
    rb: &Recursion<T>,
    src: &[T],
    w: usize,
    h: usize,
    hole: Option<&Hole>,
    a: &mut Vec<T>,
    b: &mut Vec<T>,
) -> T {
    // Every pixel is written, the hole's with zeros: no zeroing pass.
    resize_dirty(a, w * h);
    resize_dirty(b, w * h);
    if w == 0 || h == 0 {
        return T::zero();
    }
    // The hole with its axes swapped: its "columns" are the window's rows.
    let hole_t = hole.map(|hl| Hole {
        cx: hl.cy,
        cy: hl.cx,
        radius: hl.radius,
    });
    // The input's largest magnitude comes along, from the rows as they are
    // copied (the order of a maximum's operands does not matter).
    a.par_chunks_mut(LANES * w)
        .zip(b.par_chunks_mut(LANES * w))
        .enumerate()
        .map_init(
            || RowScratch::new(w),
            |s, (k, (ca, cb))| {
                let r0 = k * LANES;
                let nl = ca.len() / w;
                let cols = Hole::intervals(hole_t.as_ref(), r0, r0 + nl, w);
                row_block(ra, rb, src, w, r0, nl, &cols, ca, cb, s)
            },
        )
        .reduce(T::zero, T::max_of)
}
