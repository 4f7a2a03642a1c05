//! The one range check of the workspace, and the limits that the scenario
//! and the rig share. A quantity that both files hold (disc speed, vane
//! radius, pitch, cone angle) is checked against the same [`Limit`] in both,
//! so a scenario that validates always yields a rig that validates.

use crate::error::Error;

/// Whether an end of an interval belongs to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    Closed,
    Open,
}

/// An interval of allowed values, finite values only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    pub lo: f64,
    pub hi: f64,
    pub lo_end: End,
    pub hi_end: End,
}

impl Limit {
    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64) -> Limit {
        Limit {
            lo,
            hi,
            lo_end: End::Closed,
            hi_end: End::Closed,
        }
    }
    /// `(lo, hi]`.
    pub const fn left_open(lo: f64, hi: f64) -> Limit {
        Limit {
            lo,
            hi,
            lo_end: End::Open,
            hi_end: End::Closed,
        }
    }
    /// `[lo, hi)`.
    pub const fn right_open(lo: f64, hi: f64) -> Limit {
        Limit {
            lo,
            hi,
            lo_end: End::Closed,
            hi_end: End::Open,
        }
    }
    /// `(lo, hi)`.
    pub const fn open(lo: f64, hi: f64) -> Limit {
        Limit {
            lo,
            hi,
            lo_end: End::Open,
            hi_end: End::Open,
        }
    }

    /// True for a finite value inside the interval.
    pub fn contains(&self, value: f64) -> bool {
        let above = match self.lo_end {
            End::Closed => value >= self.lo,
            End::Open => value > self.lo,
        };
        let below = match self.hi_end {
            End::Closed => value <= self.hi,
            End::Open => value < self.hi,
        };
        value.is_finite() && above && below
    }

    /// `Ok` inside the interval, else an error naming `field`, the value and
    /// the interval.
    pub fn check(&self, field: &str, value: f64) -> Result<(), Error> {
        if self.contains(value) {
            Ok(())
        } else {
            Err(Error::invalid(field, value, self.to_string()))
        }
    }
}

impl std::fmt::Display for Limit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let open = if self.lo_end == End::Closed { '[' } else { '(' };
        let close = if self.hi_end == End::Closed { ']' } else { ')' };
        write!(f, "{open}{}, {}{close}", self.lo, self.hi)
    }
}

/// `lo <= value <= hi`.
pub fn check_closed(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), Error> {
    Limit::closed(lo, hi).check(field, value)
}

/// `lo < value <= hi`.
pub fn check_left_open(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), Error> {
    Limit::left_open(lo, hi).check(field, value)
}

/// `lo <= value < hi`.
pub fn check_right_open(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), Error> {
    Limit::right_open(lo, hi).check(field, value)
}

/// `lo < value < hi`.
pub fn check_open(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), Error> {
    Limit::open(lo, hi).check(field, value)
}

/// Disc speed, rpm.
pub const SPEED_RPM: Limit = Limit::left_open(0.0, 20_000.0);
/// Horizontal vane tip radius, m.
pub const VANE_RADIUS_M: Limit = Limit::left_open(0.0, 5.0);
/// Horizontal vane pitch α at the tip, degrees.
pub const VANE_PITCH_DEG: Limit = Limit::closed(-60.0, 60.0);
/// Cone angle Ω, degrees (0 = flat disc).
pub const CONE_ANGLE_DEG: Limit = Limit::right_open(0.0, 45.0);
/// Image width and height, pixels.
pub const IMAGE_SIDE_PX: Limit = Limit::closed(16.0, 65_536.0);
/// Pixels of one image (width × height), 2^24 (16.8 Mpx, e.g. 4096 ×
/// 4096): a measurement whose ring covers the whole frame holds about
/// 80 bytes a pixel (2.67 GB measured at 2^25), so 1.3 GB at the limit.
pub const IMAGE_PIXELS: u64 = 1 << 24;
/// Focal length over pixel pitch, pixels.
pub const FOCAL_PX: Limit = Limit::closed(1.0, 1e6);
/// Each OpenCV distortion coefficient.
pub const DISTORTION_COEFFICIENT: Limit = Limit::closed(-10.0, 10.0);
/// Pixel pitch, m.
pub const PIXEL_PITCH_M: Limit = Limit::closed(1e-7, 1e-3);
/// Focal length, m.
pub const FOCAL_LENGTH_M: Limit = Limit::closed(1e-4, 1.0);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_are_honoured() {
        assert!(Limit::closed(0.0, 1.0).contains(0.0));
        assert!(Limit::closed(0.0, 1.0).contains(1.0));
        assert!(!Limit::left_open(0.0, 1.0).contains(0.0));
        assert!(Limit::left_open(0.0, 1.0).contains(1.0));
        assert!(!Limit::right_open(0.0, 1.0).contains(1.0));
        assert!(!Limit::open(0.0, 1.0).contains(0.0));
        assert!(!Limit::closed(0.0, 1.0).contains(f64::NAN));
        assert!(!Limit::closed(f64::NEG_INFINITY, f64::INFINITY).contains(f64::INFINITY));
    }

    #[test]
    fn error_names_field_value_and_interval() {
        let e = SPEED_RPM.check("disc.speed_rpm", -3.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "disc.speed_rpm = -3 is out of range: allowed (0, 20000]"
        );
    }
}
