//! The assist's `use_map`: an occupancy octree fed every scan, whose occupied voxels within the
//! sensor range join the latest scan's points as static obstacles. The voxel centres are
//! gathered once per scan (a tree walk) and turned into offsets every control cycle.

use assist::octree::{OccupancyOctree, OccupancyParams};
use assist::ObstaclePoint;
use link::Scan;
use nalgebra::{Point3, Vector3};

/// Voxel edge of the assist's map: the console's and `groundstation map`'s default.
pub const RESOLUTION_M: f64 = 0.1;

/// The map and the voxels near the vehicle.
#[derive(Debug, Clone)]
pub struct MapPoints {
    map: OccupancyOctree,
    range_m: f64,
    near: Vec<Point3<f64>>,
}

impl MapPoints {
    /// An empty map; voxels within `range_m` of the vehicle count.
    pub fn new(range_m: f64) -> Self {
        Self { map: OccupancyOctree::new(OccupancyParams::new(RESOLUTION_M)), range_m, near: Vec::new() }
    }

    /// Adds a scan and gathers the occupied voxels within range of where it was taken.
    pub fn scan(&mut self, scan: &Scan) {
        crate::runner::insert_scan(&mut self.map, scan);
        let o = scan.world_from_body_position_m;
        self.near = self.map.occupied_within([o.x, o.y, o.z], self.range_m).into_iter().map(Point3::from).collect();
    }

    /// Appends the gathered voxels as static points relative to `vehicle_m`.
    pub fn append_offsets(&self, vehicle_m: &Point3<f64>, out: &mut Vec<ObstaclePoint>) {
        out.extend(self.near.iter().map(|p| ObstaclePoint {
            offset_m: p - vehicle_m,
            velocity_mps: Some(Vector3::zeros()),
            object_id: None,
        }));
    }

    /// The map.
    pub fn map(&self) -> &OccupancyOctree {
        &self.map
    }
}
