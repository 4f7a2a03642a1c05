//! Resource limits of a scenario: the bounds that keep every command on an
//! accepted scenario within 2 GB of memory and 60 s on a 2-core machine.
//!
//! Two kinds of bound work together:
//! - up front, in [`Scenario::validate`]: quantities a user writes whose
//!   product sizes an allocation or a loop (drops in the exposure window,
//!   flight steps per granule, pixels of the camera), each refused with an
//!   error naming the fields, their value and the limit;
//! - while simulating (`crate::physics`): the granules kept, the bytes of
//!   their paths and the integration steps done, counted as they are made,
//!   so a scenario whose granules fly unusually long is refused before it
//!   exhausts the memory, not after.
//!
//! The figures behind the values (release build, 2 cores) are in README's
//! limits table.

use model::limits::Limit;

use super::Scenario;
use crate::error::Error;

/// Most granule drops falling during the exposure window (mass flow ×
/// duration / mean granule mass, the simulation's own slotting). Rendering
/// costs about half a millisecond per granule.
pub const MAX_WINDOW_DROPS: f64 = 50_000.0;
/// Most RK4 steps of one granule's flight (`flight.max_time_s` /
/// `flight.step_ms`): a path holds 80 bytes per step.
pub const MAX_FLIGHT_STEPS: f64 = 200_000.0;
/// Most camera pixels (width × height). A render holds up to 85 f32 layers
/// of the padded frame (1.05 GB at this size) (the footprint layers of `render::accumulate`, up to
/// σ = 6.5 px, and the static scene) besides its f64 buffers.
pub const MAX_CAMERA_PIXELS: f64 = 3_000_000.0;
/// Most drops one simulation follows (each costs tens of microseconds).
pub const MAX_DROPS: usize = 1_000_000;
/// Most granules one simulation keeps (the render's cost is per granule);
/// also the most `impact_screen.granules`.
pub const MAX_KEPT: usize = 60_000;
/// Most bytes of granule paths one simulation keeps.
pub const MAX_KEPT_BYTES: usize = 512 << 20;
/// Most RK4 steps (on the vanes and in flight) one simulation does.
pub const MAX_STEPS: u64 = 500_000_000;

impl Scenario {
    /// Granule drops falling during the exposure window.
    pub fn window_drops(&self) -> f64 {
        self.exposure.duration()
            / (self.granules.resolve().mean_mass_kg() / self.feed.mass_flow_kg_per_s)
    }

    /// The up-front resource bounds (called by `validate` once every field
    /// is within its own range).
    pub(super) fn validate_budget(&self) -> Result<(), Error> {
        let drops = self.window_drops();
        if !Limit::closed(0.0, MAX_WINDOW_DROPS).contains(drops) {
            return Err(Error::invalid(
                "feed.mass_flow_kg_per_s",
                self.feed.mass_flow_kg_per_s,
                format!(
                    "a flow dropping at most {MAX_WINDOW_DROPS} granules in exposure.duration_ms = {} \
                     (it drops {drops:.0} of mean mass {:.3e} kg)",
                    self.exposure.duration_ms,
                    self.granules.resolve().mean_mass_kg()
                ),
            ));
        }
        let f = &self.flight;
        let steps = f.max_time_s / (f.step_ms * 1e-3);
        if !Limit::closed(0.0, MAX_FLIGHT_STEPS).contains(steps) {
            return Err(Error::invalid(
                "flight.max_time_s",
                f.max_time_s,
                format!(
                    "at most {MAX_FLIGHT_STEPS} steps of flight.step_ms = {} per granule (it asks {steps:.0})",
                    f.step_ms
                ),
            ));
        }
        let c = &self.camera;
        let pixels = c.width_px as f64 * c.height_px as f64;
        if pixels > MAX_CAMERA_PIXELS {
            return Err(Error::invalid(
                "camera.width_px",
                c.width_px,
                format!(
                    "camera.width_px × camera.height_px ≤ {MAX_CAMERA_PIXELS} pixels \
                     (camera.height_px = {}: {pixels} pixels)",
                    c.height_px
                ),
            ));
        }
        Ok(())
    }
}
