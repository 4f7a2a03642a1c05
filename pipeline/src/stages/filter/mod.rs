//! Ziou's recursive line filter (docs/model.md §8).
//!
//! Two sampled kernels, `f` (line detection) and `g` (smoothing), both of
//! the form `h(n) = (P sin ω|n| + Q cos ω|n|) e^{−α|n|}`, are applied as the
//! sum of a causal part (`n ≥ 0`) and an anticausal part (`n ≥ 1` mirrored),
//! each a second-order recursion with the denominator
//! `1 − 2e^{−α}cos ω z⁻¹ + e^{−2α} z⁻²`. Main types:
//! - [`KernelCoefficients`]: the continuous-form constants `a, b, A, B` of
//!   the paper for given `α, ω`, and the sampled kernels ([`kernel`], with
//!   the direct-convolution reference in its tests);
//! - [`Recursion`]: the recursion coefficients of one kernel, with the
//!   steady states used at the borders;
//! - [`ZiouFilter`]: both kernels, ready to run on `f32` images;
//! - [`Responses`]: the 2-D outputs (smoothed image, responses across
//!   columns and across rows) over a rectangular window;
//! - [`FilterScratch`]: the image-sized buffers of one run, owned by the
//!   caller and reused from one measurement to the next.
//!
//! Borders are handled by replicating the edge sample to infinity: the
//! recursions start from their exact steady state for a constant input, so
//! the result equals direct convolution of the replicate-extended signal.
//!
//! Layout for speed: the row passes ([`rows`]) run on blocks of `LANES`
//! rows at once (one row per vector lane, the block interleaved in a small
//! scratch), the column passes ([`columns`]) sweep whole row segments (one
//! column per lane), so no image-sized transpose is made. The image-sized
//! buffers live in a [`FilterScratch`]: fresh pages fault on first touch,
//! which costs as much as the filter itself.

mod columns;
pub mod kernel;
pub mod real;
mod rows;

pub use kernel::{KernelCoefficients, Recursion};
pub use real::Real;

/// Both kernels of the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZiouFilter {
    pub coefficients: KernelCoefficients,
    /// Detection kernel `f`.
    pub f: Recursion<f64>,
    /// Smoothing kernel `g`.
    pub g: Recursion<f64>,
}

impl ZiouFilter {
    /// The filter for given α and ω (the paper: 0.75 and 0.01).
    pub fn new(alpha: f64, omega: f64) -> Self {
        let k = KernelCoefficients::new(alpha, omega);
        ZiouFilter {
            coefficients: k,
            f: Recursion::new(k.a, k.b, alpha, omega),
            g: Recursion::new(k.big_a, k.big_b, alpha, omega),
        }
    }
}

/// The filter's outputs over a `w × h` window, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Responses<T> {
    pub w: usize,
    pub h: usize,
    /// `g` along rows × `g` along columns: the smoothed image.
    pub smooth: Vec<T>,
    /// `f` along rows × `g` along columns: the response across columns
    /// (large on the axis of a bright, roughly vertical line).
    pub across_columns: Vec<T>,
    /// `g` along rows × `f` along columns: the response across rows.
    pub across_rows: Vec<T>,
    /// The largest absolute value of the filtered window (the magnitude of
    /// the image's values, for noise floors).
    pub input_max_abs: T,
}

/// A disc of the window that need not be filtered (the inside of the
/// ring, less a margin): centre and radius in window pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hole {
    pub cx: f64,
    pub cy: f64,
    pub radius: f64,
}

impl Hole {
    /// Row intervals of the columns `c0..c1` (length `n`) outside the hole.
    fn intervals(hole: Option<&Hole>, c0: usize, c1: usize, n: usize) -> Vec<(usize, usize)> {
        let Some(hl) = hole else {
            return vec![(0, n)];
        };
        // The strip column farthest from the centre bounds the hole's extent.
        let far = ((c0 as f64 - hl.cx).abs()).max((c1 as f64 - 1.0 - hl.cx).abs());
        let half2 = hl.radius * hl.radius - far * far;
        if half2 <= 0.0 {
            return vec![(0, n)];
        }
        let half = half2.sqrt();
        let top = (hl.cy - half).ceil().max(0.0) as usize;
        let bot = ((hl.cy + half).floor() + 1.0).max(0.0) as usize;
        if bot <= top + 1 || top >= n {
            return vec![(0, n)];
        }
        let mut v = Vec::new();
        if top > 0 {
            v.push((0, top.min(n)));
        }
        if bot < n {
            v.push((bot, n));
        }
        v
    }
}

/// Resizes `v` to `len` values for a caller that overwrites every one of
/// them: old values are left in place (no zeroing pass), new ones are 0.
/// No result depends on what the buffer held.
pub(crate) fn resize_dirty<T: Copy + Default>(v: &mut Vec<T>, len: usize) {
    if v.capacity() < len {
        // A new buffer of zeros comes from the allocator already zeroed
        // (calloc: fresh pages), without a pass that writes them; growing
        // the old one in place would write every new value.
        *v = vec![T::default(); len];
        return;
    }
    v.truncate(len);
    v.resize(len, T::default());
}

/// The image-sized buffers of one run of the filter: the two row passes
/// and the [`Responses`] (which the caller reads after
/// [`FilterScratch::run`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FilterScratch<T> {
    /// `g` and `f` along the rows.
    gx: Vec<T>,
    fx: Vec<T>,
    /// The outputs of the last run.
    pub responses: Responses<T>,
}

impl<T: Real> FilterScratch<T> {
    /// Runs the separable 2-D filter on a row-major `w × h` window into
    /// [`FilterScratch::responses`]: the row passes of `g` and `f` in
    /// blocks of rows (lanes across rows), then the three column passes on
    /// whole row segments (lanes across columns), each written straight
    /// into the window's layout. Pixels inside `hole` are skipped where
    /// whole blocks allow (zero there; elsewhere inside it they are
    /// meaningless); outside it, the results equal those without a hole up
    /// to the replicated-border transient, which has decayed by
    /// e^{−α·margin} at a distance `margin` from the hole. Every output
    /// value is computed by the same operations whatever the rayon thread
    /// count, and whatever the buffers held before.
    pub fn run(
        &mut self,
        filter: &ZiouFilter,
        src: &[T],
        w: usize,
        h: usize,
        hole: Option<Hole>,
    ) -> &Responses<T> {
        assert_eq!(src.len(), w * h, "responses: window size");
        let f: Recursion<T> = filter.f.cast();
        let g: Recursion<T> = filter.g.cast();
        let hole = hole.as_ref();
        let input_max_abs = rows::row_pass(&g, &f, src, w, h, hole, &mut self.gx, &mut self.fx);
        let r = &mut self.responses;
        // Every pixel is written, the hole's with zeros.
        resize_dirty(&mut r.smooth, w * h);
        resize_dirty(&mut r.across_columns, w * h);
        resize_dirty(&mut r.across_rows, w * h);
        if w > 0 && h > 0 {
            columns::column_pass(
                g,
                f,
                &self.gx,
                &self.fx,
                w,
                h,
                hole,
                &mut r.smooth,
                &mut r.across_columns,
                &mut r.across_rows,
            );
        }
        (r.w, r.h, r.input_max_abs) = (w, h, input_max_abs);
        r
    }
}

/// The responses of the filter on a window, in fresh buffers (for tests
/// and one-off uses; a measurement reuses a [`FilterScratch`]).
#[cfg(test)]
pub fn responses<T: Real>(
    filter: &ZiouFilter,
    src: &[T],
    w: usize,
    h: usize,
    hole: Option<Hole>,
) -> Responses<T> {
    let mut s = FilterScratch::default();
    s.run(filter, src, w, h, hole);
    s.responses
}

#[cfg(test)]
mod tests {
    use super::kernel::tests::{paper, signal};
    use super::*;

    #[test]
    fn a_hole_changes_nothing_outside_its_margin() {
        let filt = paper();
        let (w, h) = (400usize, 380usize);
        let img: Vec<f32> = signal(w * h, 5).iter().map(|v| *v as f32).collect();
        let full = responses(&filt, &img, w, h, None);
        let (cx, cy, rad) = (200.0, 190.0, 150.0);
        let hole = Hole {
            cx,
            cy,
            radius: rad,
        };
        let holed = responses(&filt, &img, w, h, Some(hole));
        let mut skipped = 0;
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let d = (x as f64 - cx).hypot(y as f64 - cy);
                if d < rad && holed.smooth[i] == 0.0 {
                    skipped += 1;
                }
                if d > rad + 24.0 {
                    for (a, b) in [
                        (full.smooth[i], holed.smooth[i]),
                        (full.across_columns[i], holed.across_columns[i]),
                        (full.across_rows[i], holed.across_rows[i]),
                    ] {
                        assert!(
                            (a - b).abs() <= 1e-4 * full.smooth[i].abs().max(1.0),
                            "({x},{y}): {a} vs {b}"
                        );
                    }
                }
            }
        }
        assert!(skipped > 2000, "only {skipped} pixels skipped");
    }

    #[test]
    fn reused_scratch_does_not_change_the_results() {
        let filt = paper();
        let (w, h) = (150usize, 130usize);
        let hole = Some(Hole {
            cx: 70.0,
            cy: 60.0,
            radius: 40.0,
        });
        let a: Vec<f32> = signal(w * h, 11).iter().map(|v| *v as f32).collect();
        let b: Vec<f32> = signal(w * h, 12).iter().map(|v| 3.0 * *v as f32).collect();
        let big: Vec<f32> = signal((w + 10) * (h - 5), 13)
            .iter()
            .map(|v| *v as f32)
            .collect();
        let fresh = responses(&filt, &b, w, h, hole);
        // Buffers that held another image's responses, and a larger one's.
        let mut s = FilterScratch::default();
        for _ in 0..3 {
            s.run(&filt, &a, w, h, hole);
            s.run(&filt, &big, w + 10, h - 5, None);
            assert_eq!(s.run(&filt, &b, w, h, hole), &fresh);
        }
    }

    #[test]
    fn two_d_responses_equal_separable_direct_convolution() {
        let filt = paper();
        let k = filt.coefficients;
        let (w, h) = (70usize, 45usize);
        let img = signal(w * h, 9);
        let r = responses(&filt, &img, w, h, None);
        // Reference: direct 2-D convolution with the product kernels.
        let at = |x: i64, y: i64| {
            img[(y.clamp(0, h as i64 - 1) * w as i64 + x.clamp(0, w as i64 - 1)) as usize]
        };
        let half = 60i64;
        for &(x, y) in &[(0i64, 0i64), (35, 20), (69, 44), (3, 40), (50, 1)] {
            let mut want = [0.0f64; 3];
            for dy in -half..=half {
                for dx in -half..=half {
                    let v = at(x - dx, y - dy);
                    want[0] += k.g(dx) * k.g(dy) * v;
                    want[1] += k.f(dx) * k.g(dy) * v;
                    want[2] += k.g(dx) * k.f(dy) * v;
                }
            }
            let i = y as usize * w + x as usize;
            let got = [r.smooth[i], r.across_columns[i], r.across_rows[i]];
            for c in 0..3 {
                let err = (got[c] - want[c]).abs() / want[0].abs().max(1.0);
                assert!(
                    err < 1e-9,
                    "({x},{y}) output {c}: {} vs {}",
                    got[c],
                    want[c]
                );
            }
        }
    }
}
