//! Unit conversions at the edges of the code: files speak rpm and degrees,
//! the code speaks rad/s and radians.

use std::f64::consts::TAU;

/// Revolutions per minute to radians per second.
pub fn rad_per_s_from_rpm(rpm: f64) -> f64 {
    rpm * TAU / 60.0
}

/// Radians per second to revolutions per minute.
pub fn rpm_from_rad_per_s(omega: f64) -> f64 {
    omega * 60.0 / TAU
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_revolution_per_second() {
        assert!((rad_per_s_from_rpm(60.0) - TAU).abs() < 1e-15);
        assert!((rpm_from_rad_per_s(rad_per_s_from_rpm(800.0)) - 800.0).abs() < 1e-12);
    }
}
