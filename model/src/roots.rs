//! A bracketed root finder for the integrators' stop events.

/// Finds where `f` changes sign inside `[a, b]`, given `f(a) = fa` and
/// `f(b) = fb` of opposite signs, by the Illinois-modified regula falsi:
/// bracketing, so it never leaves the interval, and superlinear on the
/// smooth one-step maps of the integrators. Returns the end of the final
/// bracket that has `fb`'s sign, so a step of that length reaches the event
/// and never stops short of it by more than `tol`.
pub fn bracketed_root(
    f: impl Fn(f64) -> f64,
    (mut a, mut fa): (f64, f64),
    (mut b, mut fb): (f64, f64),
    tol: f64,
) -> f64 {
    if fb == 0.0 {
        return b;
    }
    let positive_end = fb > 0.0;
    let mut side = 0i8;
    for _ in 0..100 {
        let c = (a * fb - b * fa) / (fb - fa);
        let c = if c.is_finite() && c > a && c < b {
            c
        } else {
            0.5 * (a + b)
        };
        let fc = f(c);
        if fc == 0.0 {
            return c;
        }
        if (fc > 0.0) == positive_end {
            b = c;
            fb = fc;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        } else {
            a = c;
            fa = fc;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        }
        if b - a <= tol || fb.abs() < 1e-15 {
            break;
        }
    }
    b
}
