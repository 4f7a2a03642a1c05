//! The vote block of the fast Hough vote: the tests of `LANE_CELLS`
//! neighbouring θ columns for one point, on SSE2 on x86-64 (the only
//! `unsafe` code of the crate, allowed on this module alone) and its scalar
//! twin through the reference cell tests, which other targets run and the
//! proptest below holds equal to the vector version.

use super::{HoughSpace, LANE_CELLS};

impl HoughSpace {
    /// The cell numbers of θ columns `i..i + LANE_CELLS` for the point
    /// `(x, y)` and the bit mask of those whose tests pass (bit `l` for
    /// column `i + l`); `orient` is from [`HoughSpace::orientation_of`].
    /// The tables must hold columns `i..i + LANE_CELLS`.
    #[inline]
    pub(super) fn mark(
        &self,
        x: f32,
        y: f32,
        orient: (f32, f32, f32),
        i: usize,
    ) -> ([u32; LANE_CELLS], u32) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of every x86-64 processor (the target's
        // baseline), so the block's vector instructions always exist.
        let r = unsafe { self.mark_block(x, y, orient, i) };
        #[cfg(not(target_arch = "x86_64"))]
        let r = self.mark_block_scalar(x, y, orient, i);
        r
    }

    /// The cell numbers of θ columns `i..i + LANE_CELLS` for the point and
    /// the bit mask of those whose tests pass (bit `l` for column `i + l`);
    /// the arithmetic is `cell`'s, operation for operation.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "sse2")]
    #[inline]
    fn mark_block(
        &self,
        x: f32,
        y: f32,
        (cb, sb, ct): (f32, f32, f32),
        i: usize,
    ) -> ([u32; LANE_CELLS], u32) {
        use std::arch::x86_64::*;
        let (cos, sin) = (&self.cos[i..i + LANE_CELLS], &self.sin[i..i + LANE_CELLS]);
        let col = &self.col_base[i..i + LANE_CELLS];
        let c = _mm_set_ps(cos[3], cos[2], cos[1], cos[0]);
        let s = _mm_set_ps(sin[3], sin[2], sin[1], sin[0]);
        let (vx, vy) = (_mm_set1_ps(x), _mm_set1_ps(y));
        let rho = _mm_add_ps(_mm_mul_ps(vx, c), _mm_mul_ps(vy, s));
        // −x·s + y·c: the negation is exact and the sum commutes.
        let lam = _mm_sub_ps(_mm_mul_ps(vy, c), _mm_mul_ps(vx, s));
        let (rho_min, rho_max) = (_mm_set1_ps(self.rho_min_f32), _mm_set1_ps(self.rho_max_f32));
        let t = _mm_mul_ps(_mm_sub_ps(rho, rho_min), _mm_set1_ps(self.inv_rho_cell));
        // Clamped, so the truncation is exact where the tests pass.
        let t = _mm_min_ps(
            _mm_max_ps(t, _mm_setzero_ps()),
            _mm_set1_ps(self.n_rho as f32),
        );
        let j = _mm_cvttps_epi32(t);
        let dot = _mm_add_ps(
            _mm_mul_ps(c, _mm_set1_ps(cb)),
            _mm_mul_ps(s, _mm_set1_ps(sb)),
        );
        let abs = _mm_and_ps(dot, _mm_castsi128_ps(_mm_set1_epi32(0x7fff_ffff)));
        let ok = _mm_and_ps(
            _mm_and_ps(
                _mm_cmpgt_ps(lam, _mm_setzero_ps()),
                _mm_and_ps(_mm_cmpge_ps(rho, rho_min), _mm_cmplt_ps(rho, rho_max)),
            ),
            _mm_and_ps(
                _mm_castsi128_ps(_mm_cmplt_epi32(j, _mm_set1_epi32(self.n_rho as i32))),
                _mm_cmpge_ps(abs, _mm_set1_ps(ct)),
            ),
        );
        let base = _mm_set_epi32(col[3] as i32, col[2] as i32, col[1] as i32, col[0] as i32);
        // SAFETY: a vector of four 32-bit integers and `[u32; 4]` have the
        // same size, and every bit pattern is a valid `u32`.
        let cells: [u32; LANE_CELLS] = unsafe { std::mem::transmute(_mm_add_epi32(base, j)) };
        (cells, _mm_movemask_ps(ok) as u32)
    }

    /// The same as the x86-64 version, lane by lane through the reference
    /// tests `cell` and `orientation_ok`: what other targets run, and the
    /// x86-64 version's check. Failing lanes' cell numbers are 0.
    #[cfg_attr(target_arch = "x86_64", allow(dead_code))]
    fn mark_block_scalar(
        &self,
        x: f32,
        y: f32,
        (cb, sb, ct): (f32, f32, f32),
        i: usize,
    ) -> ([u32; LANE_CELLS], u32) {
        let mut cells = [0u32; LANE_CELLS];
        let mut pass = 0u32;
        for (l, cell) in cells.iter_mut().enumerate() {
            if let Some(j) = self.cell(i + l, x, y)
                && self.orientation_ok(i + l, cb, sb, ct)
            {
                *cell = self.col_base[i + l] + j as u32;
                pass |= 1 << l;
            }
        }
        (cells, pass)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitVector2, Vector2};
    use proptest::prelude::*;

    fn unit(angle: f64) -> UnitVector2<f64> {
        UnitVector2::new_normalize(Vector2::new(angle.cos(), angle.sin()))
    }

    #[cfg(target_arch = "x86_64")]
    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        #[test]
        fn vector_block_equals_scalar_block(
            x in -700.0f32..700.0,
            y in -700.0f32..700.0,
            beta in 0.0f64..std::f64::consts::TAU,
            tol_deg in 0.5f64..40.0,
            col in 0usize..720,
        ) {
            let mut h = HoughSpace::new(0.5f64.to_radians(), 60.0, 320.0, 1.5);
            h.set_orientation_tol(Some(tol_deg.to_radians()));
            let orient = h.orientation_of(Some(unit(beta)));
            // SAFETY: SSE2 is part of every x86-64 processor.
            let fast = unsafe { h.mark_block(x, y, orient, col) };
            let slow = h.mark_block_scalar(x, y, orient, col);
            prop_assert_eq!(fast.1, slow.1);
            for l in 0..LANE_CELLS {
                if (fast.1 >> l) & 1 == 1 {
                    prop_assert_eq!(fast.0[l], slow.0[l]);
                }
            }
        }
    }
}
