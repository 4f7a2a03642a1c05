//! One simulated granule: its truth and its whole path, on the vane and in
//! flight, evaluated at any time for the renderer.

use model::flight::{FlightPath, Landing};
use nalgebra::{Point3, Vector3};

use super::pose::DiscPose;
use super::vane::VanePath;
use super::{GranuleTruth, TimeWindow};

/// One simulated granule with its truth and path.
#[derive(Debug, Clone, PartialEq)]
pub struct Granule {
    /// Drop ordinal: in [`simulate`], counted from the oldest drop kept
    /// (so increasing in drop order, with gaps where drops were irrelevant
    /// or stuck); in [`simulate_count`], the drop number 0..count.
    pub index: usize,
    /// Index of the vane that threw it.
    pub vane: usize,
    pub diameter_m: f64,
    pub reflectance: f64,
    /// Time it fell onto the disc, s.
    pub t_drop_s: f64,
    /// Time a vane picked it up, s.
    pub t_pickup_s: f64,
    /// Time it left the tip, s.
    pub t_out_s: f64,
    /// Per-granule friction coefficients (vane, disc).
    pub friction_vane: f64,
    pub friction_disc: f64,
    pub truth: GranuleTruth,
    /// Where the granule lands, tractor frame (only with a `[field]`;
    /// docs/model.md §14); its `t_s` is the flight time from `t_out_s`.
    pub landing: Option<Landing>,
    /// Outlet velocity, world frame.
    pub(super) velocity_out: Vector3<f64>,
    pub(super) pose: DiscPose,
    pub(super) vane_path: VanePath,
    /// World frame (already mirrored for a cw disc).
    pub(super) flight: FlightPath,
}

impl Granule {
    /// World position at `t_s`; `None` outside `[t_pickup_s, t_end_s]`.
    pub fn position_at(&self, t_s: f64) -> Option<Point3<f64>> {
        if t_s < self.t_out_s {
            let (s, sdot) = self.vane_path.state_at(t_s - self.t_pickup_s)?;
            let (p, _) = self.pose.state(t_s, s, sdot);
            Some(self.pose.world_point(p))
        } else {
            self.flight.position_at(t_s)
        }
    }

    /// World velocity at `t_s`; `None` outside `[t_pickup_s, t_end_s]`.
    pub fn velocity_at(&self, t_s: f64) -> Option<Vector3<f64>> {
        if t_s < self.t_out_s {
            let (s, sdot) = self.vane_path.state_at(t_s - self.t_pickup_s)?;
            let (_, v) = self.pose.state(t_s, s, sdot);
            Some(self.pose.world_vector(v))
        } else {
            self.flight.velocity_at(t_s)
        }
    }

    /// End of the followed flight, s.
    pub fn t_end_s(&self) -> f64 {
        self.flight.t_end_s()
    }

    /// The outlet velocity, world frame (the flight's initial velocity).
    pub fn outlet_velocity(&self) -> Vector3<f64> {
        self.velocity_out
    }

    /// The flight part of the path (world frame).
    pub fn flight(&self) -> &FlightPath {
        &self.flight
    }

    /// The slide along the vane (disc frame, times from pickup).
    pub fn vane_path(&self) -> &VanePath {
        &self.vane_path
    }

    /// Bytes the granule holds, its paths' nodes included (for the
    /// simulation's memory cap).
    pub fn bytes(&self) -> usize {
        std::mem::size_of::<Granule>()
            + self.vane_path.node_count() * super::vane::NODE_BYTES
            // A flight node holds t, p, v and a: ten f64.
            + self.flight.node_count() * 80
    }

    /// Whether the granule is on a vane or in flight at some time in `w`.
    pub fn overlaps(&self, w: &TimeWindow) -> bool {
        self.t_pickup_s <= w.end_s && self.t_end_s() >= w.start_s
    }
}
