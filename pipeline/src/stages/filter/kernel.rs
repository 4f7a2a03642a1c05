//! The filter's kernels (docs/model.md §8): the paper's closed-form
//! constants ([`KernelCoefficients`]), the sampled kernels, their
//! second-order recursions ([`Recursion`], with the steady states used at
//! the borders) and the one-dimensional filter [`filter_1d`]; the tests
//! hold the recursion equal to direct convolution, the plain reference.

use super::real::Real;

/// The paper's constants for given α and ω.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KernelCoefficients {
    pub alpha: f64,
    pub omega: f64,
    /// Detection kernel `f(n) = (a sin ω|n| + b cos ω|n|) e^{−α|n|}`.
    pub a: f64,
    pub b: f64,
    /// Smoothing kernel `g(n) = (A sin ω|n| + B cos ω|n|) e^{−α|n|}`.
    pub big_a: f64,
    pub big_b: f64,
}

impl KernelCoefficients {
    /// The closed forms of docs/model.md §8 (eqs. 8–9).
    pub fn new(alpha: f64, omega: f64) -> Self {
        let e1 = (-alpha).exp();
        let e2 = (-2.0 * alpha).exp();
        let (s, co) = omega.sin_cos();
        let q = alpha * alpha + omega * omega;
        let c = (1.0 - 2.0 * e1 * co + e2) * q * q
            / (8.0 * alpha * omega * e2 * s * s + 2.0 * alpha * omega * (e2 - 1.0).powi(2));
        let a = c * (e2 - 1.0);
        let b = 2.0 * c * e1 * s;
        let aw = alpha * alpha - omega * omega;
        let big_a = -(a * aw - 2.0 * alpha * omega * b) / (q * q);
        let big_b = -(b * aw + 2.0 * alpha * omega * a) / (q * q);
        KernelCoefficients {
            alpha,
            omega,
            a,
            b,
            big_a,
            big_b,
        }
    }

    /// The sampled detection kernel `f(n)` (the tests' reference).
    #[cfg(test)]
    pub fn f(&self, n: i64) -> f64 {
        let m = n.unsigned_abs() as f64;
        (self.a * (self.omega * m).sin() + self.b * (self.omega * m).cos())
            * (-self.alpha * m).exp()
    }

    /// The sampled smoothing kernel `g(n)` (the tests' reference).
    #[cfg(test)]
    pub fn g(&self, n: i64) -> f64 {
        let m = n.unsigned_abs() as f64;
        (self.big_a * (self.omega * m).sin() + self.big_b * (self.omega * m).cos())
            * (-self.alpha * m).exp()
    }
}

/// Recursion coefficients of one symmetric kernel
/// `h(n) = (P sin ω|n| + Q cos ω|n|) e^{−α|n|}`:
///
/// causal `y⁺(n) = n0 x(n) + n1 x(n−1) + d1 y⁺(n−1) + d2 y⁺(n−2)` (taps `n ≥ 0`),
/// anticausal `y⁻(n) = m1 x(n+1) + m2 x(n+2) + d1 y⁻(n+1) + d2 y⁻(n+2)` (taps `n ≥ 1`),
/// output `y⁺ + y⁻`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recursion<T> {
    pub n0: T,
    pub n1: T,
    pub m1: T,
    pub m2: T,
    pub d1: T,
    pub d2: T,
    /// Sum of the causal taps: the causal output for a constant unit input.
    pub causal_gain: T,
    /// Sum of the anticausal taps.
    pub anticausal_gain: T,
}

impl Recursion<f64> {
    /// From the kernel's sine and cosine weights `P, Q` and `α, ω`.
    pub fn new(p: f64, q: f64, alpha: f64, omega: f64) -> Self {
        let e1 = (-alpha).exp();
        let e2 = (-2.0 * alpha).exp();
        let (s, co) = omega.sin_cos();
        let n0 = q;
        let n1 = e1 * (p * s - q * co);
        let m1 = e1 * (p * s + q * co);
        let m2 = -q * e2;
        let d1 = 2.0 * e1 * co;
        let d2 = -e2;
        let den = 1.0 - d1 - d2;
        Recursion {
            n0,
            n1,
            m1,
            m2,
            d1,
            d2,
            causal_gain: (n0 + n1) / den,
            anticausal_gain: (m1 + m2) / den,
        }
    }

    /// The same coefficients in another scalar type.
    pub fn cast<T: Real>(&self) -> Recursion<T> {
        Recursion {
            n0: T::from_f64(self.n0),
            n1: T::from_f64(self.n1),
            m1: T::from_f64(self.m1),
            m2: T::from_f64(self.m2),
            d1: T::from_f64(self.d1),
            d2: T::from_f64(self.d2),
            causal_gain: T::from_f64(self.causal_gain),
            anticausal_gain: T::from_f64(self.anticausal_gain),
        }
    }
}

/// Filters one signal: `out = h * x` with the edges replicated (the
/// one-dimensional recursion the 2-D passes run lane by lane, checked
/// against direct convolution in the tests).
#[cfg(test)]
pub fn filter_1d<T: Real>(r: &Recursion<T>, x: &[T], out: &mut [T]) {
    let n = x.len();
    assert_eq!(out.len(), n, "filter_1d: output length");
    if n == 0 {
        return;
    }
    // Causal pass, started from the steady state of a constant x[0].
    let mut xp = x[0];
    let mut y1 = r.causal_gain * x[0];
    let mut y2 = y1;
    for i in 0..n {
        let y = r.n0 * x[i] + r.n1 * xp + r.d1 * y1 + r.d2 * y2;
        out[i] = y;
        xp = x[i];
        y2 = y1;
        y1 = y;
    }
    // Anticausal pass, started from the steady state of a constant x[n−1].
    let last = x[n - 1];
    let (mut x1, mut x2) = (last, last);
    let mut y1 = r.anticausal_gain * last;
    let mut y2 = y1;
    for i in (0..n).rev() {
        let y = r.m1 * x1 + r.m2 * x2 + r.d1 * y1 + r.d2 * y2;
        out[i] = out[i] + y;
        x2 = x1;
        x1 = x[i];
        y2 = y1;
        y1 = y;
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
pub(crate) mod tests {
    use super::*;
    use crate::stages::filter::ZiouFilter;

    pub(crate) fn paper() -> ZiouFilter {
        ZiouFilter::new(0.75, 0.01)
    }

    /// Direct convolution with the sampled kernel over a long support, the
    /// signal extended by replicating its ends.
    fn direct(kernel: impl Fn(i64) -> f64, x: &[f64], half: i64) -> Vec<f64> {
        let n = x.len() as i64;
        (0..n)
            .map(|i| {
                (-half..=half)
                    .map(|k| kernel(k) * x[(i - k).clamp(0, n - 1) as usize])
                    .sum()
            })
            .collect()
    }

    pub(crate) fn signal(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|i| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let noise = (s >> 11) as f64 / (1u64 << 53) as f64;
                10.0 * noise + if i % 37 < 3 { 50.0 } else { 0.0 } + 0.1 * i as f64
            })
            .collect()
    }

    #[test]
    fn kernel_sums_are_zero_and_one() {
        let k = paper().coefficients;
        let sf: f64 = (-2000..=2000).map(|n| k.f(n)).sum();
        let sg: f64 = (-2000..=2000).map(|n| k.g(n)).sum();
        assert!(sf.abs() < 1e-12, "Σf = {sf:e}");
        assert!((sg - 1.0).abs() < 1e-12, "Σg = {sg}");
        // A bright line gives a positive ridge with negative side lobes.
        assert!(k.f(0) > 0.0 && k.f(3) < 0.0 && k.g(0) > 0.0);
    }

    #[test]
    fn recursion_reproduces_the_sampled_kernels_exactly() {
        let filt = paper();
        let k = filt.coefficients;
        // The impulse response of the recursion is the sampled kernel.
        let n = 201;
        let mut imp = vec![0.0; n];
        imp[100] = 1.0;
        let mut out = vec![0.0; n];
        filter_1d(&filt.f, &imp, &mut out);
        for i in 0..n {
            let want = k.f(i as i64 - 100);
            assert!(
                (out[i] - want).abs() <= 1e-12 * k.f(0),
                "f({}) {} vs {want}",
                i as i64 - 100,
                out[i]
            );
        }
        filter_1d(&filt.g, &imp, &mut out);
        for i in 0..n {
            assert!((out[i] - k.g(i as i64 - 100)).abs() <= 1e-12 * k.g(0));
        }
    }

    #[test]
    fn recursion_equals_direct_convolution_with_replicated_borders() {
        let filt = paper();
        let k = filt.coefficients;
        for (len, seed) in [(300usize, 1u64), (17, 2), (1, 3), (2, 4)] {
            let x = signal(len, seed);
            for (rec, kernel) in [
                (filt.f, Box::new(|n| k.f(n)) as Box<dyn Fn(i64) -> f64>),
                (filt.g, Box::new(|n| k.g(n))),
            ] {
                let want = direct(&kernel, &x, 200);
                let mut got = vec![0.0; len];
                filter_1d(&rec, &x, &mut got);
                // Relative to the largest output the kernel could give on this
                // signal (a constant signal gives f * x ≈ 0 exactly).
                let l1: f64 = (-200..=200).map(|n| kernel(n).abs()).sum();
                let scale = l1 * x.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                for i in 0..len {
                    let err = (got[i] - want[i]).abs() / scale;
                    assert!(
                        err < 1e-9,
                        "len {len} i {i}: {} vs {} (rel {err:e})",
                        got[i],
                        want[i]
                    );
                }
            }
        }
    }
}
