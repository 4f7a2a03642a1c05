//! The vote lists' limit against the plain reference's vote count, at
//! several thread counts.

use super::*;

#[test]
fn vote_lists_stop_exactly_past_their_limit_whatever_the_threads() {
    // 5000 points in five chunks or more, without orientation: each
    // votes over its whole ρ window.
    let points: Vec<Vote> = (0..5000)
        .map(|k| {
            let a = k as f64 * 0.0123;
            let r = 150.0 + (k % 97) as f64;
            Vote {
                x: r * a.cos(),
                y: r * a.sin(),
                normal: None,
            }
        })
        .collect();
    let h = HoughSpace::new(0.2_f64.to_radians(), 60.0, 200.0, 1.0);
    // The total by the plain reference: every θ column of every point.
    let mut reference = h.clone();
    for p in &points {
        reference.vote_reference(p);
    }
    let total: usize = reference.acc.iter().map(|&a| a as usize).sum();
    assert!(total > 4 * VOTE_FLUSH, "{total} votes: too few to flush");
    for threads in [1, 2, 4] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut lists = VoteLists::default();
        pool.install(|| {
            assert!(h.cell_lists(&points, &mut lists, total));
            assert_eq!(lists.cells.len(), total, "{threads} threads");
            assert!(!h.cell_lists(&points, &mut lists, total - 1));
            assert!(!h.cell_lists(&points, &mut lists, total / 3));
        });
    }
}
