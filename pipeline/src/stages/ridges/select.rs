//! The selection steps of the ridge stage that need no image: the radix
//! median of the strength sample, and hysteresis on sparse candidate rows
//! (disjoint sets), each beside its plain reference in the tests.

/// Median of a sample of non-negative values: the element of rank
/// `len / 2`, as `select_nth_unstable` would give. Found by a radix select
/// on the bit patterns, which for non-negative floats order as the values
/// do: two passes of a 16-bit histogram instead of a comparison sort's
/// many.
pub(super) fn median(v: &[f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    debug_assert!(v.iter().all(|x| *x >= 0.0));
    // Without the sign bit, so that −0 counts as the 0 it equals.
    let key = |x: f32| x.to_bits() & 0x7fff_ffff;
    let k = v.len() / 2;
    let mut hist = vec![0u32; 1 << 16];
    for x in v.iter() {
        hist[(key(*x) >> 16) as usize] += 1;
    }
    // The high half of the median's bits, and its rank among those values.
    let (mut hi, mut rank) = (0usize, k);
    while rank >= hist[hi] as usize {
        rank -= hist[hi] as usize;
        hi += 1;
    }
    hist.fill(0);
    for x in v.iter().filter(|x| (key(**x) >> 16) as usize == hi) {
        hist[(key(*x) & 0xffff) as usize] += 1;
    }
    let mut lo = 0usize;
    while rank >= hist[lo] as usize {
        rank -= hist[lo] as usize;
        lo += 1;
    }
    f32::from_bits(((hi as u32) << 16) | lo as u32)
}

/// Disjoint sets over candidate numbers, with path halving; the smaller
/// root joins the larger, so the result does not depend on visiting order.
struct Sets(Vec<u32>);

impl Sets {
    fn find(&mut self, mut a: u32) -> u32 {
        while self.0[a as usize] != a {
            let up = self.0[self.0[a as usize] as usize];
            self.0[a as usize] = up;
            a = up;
        }
        a
    }

    fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            self.0[lo as usize] = hi;
        }
    }
}

/// Hysteresis on sparse candidates: `rows[y]` lists row `y`'s candidates in
/// increasing column, `mark(c)` gives a candidate's `(column, strong)`, and
/// the result says, in the same order (rows concatenated), which candidates
/// are 8-connected through other candidates to a strong one. Connected
/// components are found by joining each candidate to its left neighbour and
/// to its neighbours in the row above (a two-pointer walk over the two
/// sorted rows), without an image-sized buffer.
pub(super) fn hysteresis<C>(rows: &[Vec<C>], mark: impl Fn(&C) -> (usize, bool)) -> Vec<bool> {
    let n: usize = rows.iter().map(Vec::len).sum();
    let mut sets = Sets((0..n as u32).collect());
    let mut first = 0usize;
    let mut prev: (usize, &[C]) = (0, &[]);
    for row in rows {
        let mut j = 0usize;
        for (i, c) in row.iter().enumerate() {
            let x = mark(c).0;
            let me = (first + i) as u32;
            if i > 0 && mark(&row[i - 1]).0 + 1 == x {
                sets.union(me, me - 1);
            }
            // The row above: candidates at x − 1, x, x + 1.
            let (p0, above) = prev;
            while j < above.len() && mark(&above[j]).0 + 1 < x {
                j += 1;
            }
            let mut t = j;
            while t < above.len() && mark(&above[t]).0 <= x + 1 {
                sets.union(me, (p0 + t) as u32);
                t += 1;
            }
        }
        prev = (first, row);
        first += row.len();
    }
    let mut strong = vec![false; n];
    let mut k = 0u32;
    for row in rows {
        for c in row {
            if mark(c).1 {
                let r = sets.find(k);
                strong[r as usize] = true;
            }
            k += 1;
        }
    }
    (0..n as u32)
        .map(|k| strong[sets.find(k) as usize])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::seed::SplitMix;

    /// The plain references: a comparison sort's median, and hysteresis by
    /// flood fill on a dense grid.
    fn median_by_sorting(v: &[f32]) -> f32 {
        let mut s = v.to_vec();
        s.sort_by(f32::total_cmp);
        s.get(s.len() / 2).copied().unwrap_or(0.0)
    }

    fn hysteresis_by_flood_fill(w: usize, h: usize, cells: &[(usize, usize, bool)]) -> Vec<bool> {
        let mut id = vec![usize::MAX; w * h];
        for (k, &(x, y, _)) in cells.iter().enumerate() {
            id[y * w + x] = k;
        }
        let mut keep = vec![false; cells.len()];
        for (k, &(_, _, strong)) in cells.iter().enumerate() {
            if !strong || keep[k] {
                continue;
            }
            keep[k] = true;
            let mut stack = vec![k];
            while let Some(j) = stack.pop() {
                let (x, y, _) = cells[j];
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                            continue;
                        }
                        let n = id[ny as usize * w + nx as usize];
                        if n != usize::MAX && !keep[n] {
                            keep[n] = true;
                            stack.push(n);
                        }
                    }
                }
            }
        }
        keep
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        #[test]
        fn radix_median_equals_sorting(
            v in proptest::collection::vec(
                proptest::prop_oneof![0.0f32..1e-3, 0.0f32..10.0, 1e3f32..1e6, proptest::strategy::Just(0.0f32)],
                0..3000,
            ),
        ) {
            let want = median_by_sorting(&v);
            proptest::prop_assert_eq!(median(&v), want);
        }

        #[test]
        fn sparse_hysteresis_equals_flood_fill(
            w in 1usize..40,
            h in 1usize..40,
            density in 0.05f64..0.9,
            strong_share in 0.0f64..0.3,
            seed in 0u64..1_000_000,
        ) {
            // A random sparse candidate map, rows in increasing column.
            let mut rng = SplitMix(seed);
            let mut rows: Vec<Vec<(usize, bool)>> = vec![Vec::new(); h];
            let mut cells = Vec::new();
            for (y, row) in rows.iter_mut().enumerate() {
                for x in 0..w {
                    if rng.uniform() < density {
                        let strong = rng.uniform() < strong_share;
                        row.push((x, strong));
                        cells.push((x, y, strong));
                    }
                }
            }
            let fast = hysteresis(&rows, |c| *c);
            proptest::prop_assert_eq!(fast, hysteresis_by_flood_fill(w, h, &cells));
        }
    }
}
