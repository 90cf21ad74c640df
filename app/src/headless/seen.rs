//! What the sensor has returned, surface by surface, so that a benchmark can tell a collision
//! with a surface the sensor had seen near the point touched from one with a surface it never
//! saw there (outside its field of view, or between its rays).
//!
//! Each return is kept as a cell of [`CELL_M`] in its surface's own frame, so a moving sphere's
//! returns stay on the sphere as it moves; the ground's cells are in the world frame. A cell
//! keeps the earliest capture time that hit it. Returns that follow each other into one cell
//! cost one comparison, not a lookup. It grows with the surface area seen, so it is for
//! bounded flights (the benchmark's 8 s), not for a console running for hours.

use link::sim::world::{World, WorldAt};
use link::sim::Contact;
use link::Scan;
use nalgebra::Point3;
use rustc_hash::FxHashMap;

/// Edge of a cell, metres.
pub const CELL_M: f64 = 0.1;

/// The surface key of the ground (obstacles are keyed by their index).
const GROUND: u32 = u32::MAX;

/// The cells each surface's returns fell in, with the earliest capture that hit each.
#[derive(Debug, Clone, Default)]
pub struct SeenSurfaces {
    /// Keyed with rustc's hash: a benchmark flight takes about 10k returns a scan, and
    /// SipHash was most of the cost of taking them.
    cells: FxHashMap<(u32, [i32; 3]), f64>,
}

fn cell_of(p: &Point3<f64>) -> [i32; 3] {
    [p.x, p.y, p.z].map(|c| (c / CELL_M).floor() as i32)
}

/// The surface a world point lies on (obstacle `obstacle`, or the ground) and the point in that
/// surface's own frame: the one key both the returns and the contacts are looked up by.
fn on_surface(at: &WorldAt<'_>, obstacle: Option<usize>, p: &Point3<f64>) -> (u32, Point3<f64>) {
    match obstacle {
        Some(i) => (i as u32, at.in_obstacle_frame(i, p)),
        None => (GROUND, *p),
    }
}

impl SeenSurfaces {
    /// Takes one scan's returns; `world` gives each obstacle's pose at the capture.
    pub fn take(&mut self, scan: &Scan, world: &World) {
        let at = world.at(scan.capture_time_s);
        let mut last = None;
        for point in &scan.points {
            let p = scan.world_point(point);
            if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                continue;
            }
            // A source that names no surface (or one the world lacks): the ground's, as the
            // simulator names it.
            let obstacle = point.object_id.map(|i| i as usize).filter(|&i| i < world.obstacles.len());
            let (surface, local) = on_surface(&at, obstacle, &p);
            let key = (surface, cell_of(&local));
            if last == Some(key) {
                continue;
            }
            last = Some(key);
            let first = self.cells.entry(key).or_insert(scan.capture_time_s);
            *first = first.min(scan.capture_time_s);
        }
    }

    /// Cells kept.
    pub fn cells(&self) -> usize {
        self.cells.len()
    }

    /// Each cell of the surface a contact touched that a return captured before it fell in:
    /// its distance from the point touched (to the nearest part of the cell) and when it was
    /// first hit.
    fn cells_before<'a>(&'a self, contact: &Contact, world: &World) -> impl Iterator<Item = (f64, f64)> + 'a {
        let (surface, local) = on_surface(&world.at(contact.time_s), contact.obstacle, &contact.point_m);
        let time_s = contact.time_s;
        self.cells.iter().filter(move |((s, _), &first_s)| *s == surface && first_s < time_s).map(
            move |((_, cell), &first_s)| {
                let gap2: f64 = (0..3)
                    .map(|a| {
                        let lo = f64::from(cell[a]) * CELL_M;
                        let d = (lo - local[a]).max(local[a] - lo - CELL_M).max(0.0);
                        d * d
                    })
                    .sum();
                (gap2.sqrt(), first_s)
            },
        )
    }

    /// How near the point a contact touched the nearest return captured before it fell, on the
    /// surface it touched; `None` when none did.
    pub fn nearest_seen_m(&self, contact: &Contact, world: &World) -> Option<f64> {
        self.cells_before(contact, world).map(|(d, _)| d).min_by(f64::total_cmp)
    }

    /// When the sensor first returned the surface a contact touched within `within_m` of the
    /// point touched (before the contact); `None` when it never did.
    pub fn first_seen_within_s(&self, contact: &Contact, world: &World, within_m: f64) -> Option<f64> {
        self.cells_before(contact, world).filter(|(d, _)| *d < within_m).map(|(_, t)| t).min_by(f64::total_cmp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use link::scene::{Motion, Obstacle, ShapeKind};
    use link::ScanPoint;
    use nalgebra::{UnitQuaternion, Vector3};

    fn sphere_moving_along_x() -> World {
        let sphere = Obstacle {
            shape: ShapeKind::Sphere,
            center: [3.0, 0.0, 1.5],
            size: [0.5, 0.0, 0.0],
            rotation_deg: [0.0; 3],
            motion: Motion::Linear { velocity: [1.0, 0.0, 0.0] },
        };
        World::new(&[sphere], true)
    }

    fn scan_at(t_s: f64, points: &[([f64; 3], Option<u32>)]) -> Scan {
        Scan {
            capture_time_s: t_s,
            world_from_body_position_m: Point3::origin(),
            world_from_body_rotation: UnitQuaternion::identity(),
            points: points
                .iter()
                .map(|(p, id)| ScanPoint {
                    position_body_m: Vector3::from(*p),
                    velocity_world_mps: Vector3::zeros(),
                    object_id: *id,
                })
                .collect(),
        }
    }

    #[test]
    fn a_moving_surface_is_seen_where_its_returns_fell_on_it_and_only_before_the_contact() {
        let world = sphere_moving_along_x();
        let mut seen = SeenSurfaces::default();
        // At t = 0 the sphere's near side is at x = 2.5; one return there, and one on the ground.
        seen.take(&scan_at(0.0, &[([2.5, 0.0, 1.5], Some(0)), ([1.0, 1.0, 0.0], None)]), &world);
        assert_eq!(seen.cells(), 2);
        // At t = 2 the sphere has moved 2 m: the same spot of it is at x = 4.5.
        let touch = |point: [f64; 3], time_s: f64, obstacle| Contact { time_s, obstacle, point_m: Point3::from(point) };
        let near = |contact: Contact| seen.nearest_seen_m(&contact, &world);
        assert_eq!(near(touch([4.5, 0.0, 1.5], 2.0, Some(0))), Some(0.0));
        // Where the world point of the old return lies now is 2 m from it on the sphere's frame
        // (less the cell).
        let moved = near(touch([2.5, 0.0, 1.5], 2.0, Some(0))).unwrap();
        assert!((1.9..=2.05).contains(&moved), "{moved}");
        // Its far side, 1 m from the return.
        let far = near(touch([5.5, 0.0, 1.5], 2.0, Some(0))).unwrap();
        assert!((0.85..=1.0).contains(&far), "{far}");
        // Nothing is seen before it was captured.
        assert_eq!(near(touch([2.5, 0.0, 1.5], 0.0, Some(0))), None);
        // When it was first seen near the point.
        assert_eq!(seen.first_seen_within_s(&touch([4.45, 0.0, 1.5], 2.0, Some(0)), &world, 0.3), Some(0.0));
        assert_eq!(seen.first_seen_within_s(&touch([5.5, 0.0, 1.5], 2.0, Some(0)), &world, 0.3), None);
        // The ground's return counts for the ground only.
        let ground = near(touch([1.25, 1.05, 0.0], 1.0, None)).unwrap();
        assert!((ground - 0.15).abs() < 1e-9, "{ground}");
        let other = near(touch([1.0, 1.0, 0.0], 1.0, Some(0))).unwrap();
        assert!(other > 1.0, "{other}");
    }
}
