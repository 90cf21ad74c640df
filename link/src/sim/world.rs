//! The simulated world: the scene's obstacles as parry3d shapes that move with time, and the
//! ground plane. Answers the two questions the simulator asks: where does a ray first hit, and
//! how far is the vehicle's sphere from every surface.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::query::Ray;
use parry3d_f64::shape::{Ball, Cuboid, Cylinder, SharedShape};

use crate::scene::{Motion, Obstacle, ShapeKind};

/// One obstacle, ready for queries at any time.
#[derive(Clone)]
pub struct WorldObstacle {
    shape: SharedShape,
    center0: Vector3<f64>,
    rotation: UnitQuaternion<f64>,
    motion: Motion,
    /// Radius of a sphere around the centre that bounds the shape, for cheap rejection.
    bound_m: f64,
}

impl std::fmt::Debug for WorldObstacle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorldObstacle").field("center0", &self.center0).field("motion", &self.motion).finish()
    }
}

/// A ray's first hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray.
    pub distance_m: f64,
    /// Velocity of the surface hit, world frame.
    pub velocity_mps: Vector3<f64>,
    /// Index of the obstacle, or `None` for the ground.
    pub obstacle: Option<usize>,
}

impl WorldObstacle {
    /// Builds the shape of a scene obstacle.
    pub fn new(o: &Obstacle) -> Self {
        let [sx, sy, sz] = o.size;
        let (shape, bound_m, local_fix) = match o.shape {
            ShapeKind::Box => {
                let half = Vector3::new(sx, sy, sz) / 2.0;
                (SharedShape::new(Cuboid::new(half)), half.norm(), UnitQuaternion::identity())
            }
            ShapeKind::Sphere => (SharedShape::new(Ball::new(sx)), sx, UnitQuaternion::identity()),
            ShapeKind::Cylinder => {
                // parry's cylinder stands on its local y axis; the scene's stands on z.
                let fix = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
                (SharedShape::new(Cylinder::new(sz / 2.0, sx)), (sx * sx + sz * sz / 4.0).sqrt(), fix)
            }
        };
        let [r, p, y] = o.rotation_deg.map(f64::to_radians);
        let rotation = UnitQuaternion::from_euler_angles(r, p, y) * local_fix;
        Self { shape, center0: Vector3::from(o.center), rotation, motion: o.motion, bound_m }
    }

    /// Centre at time `t`.
    pub fn center_at(&self, t_s: f64) -> Vector3<f64> {
        match self.motion {
            Motion::None => self.center0,
            Motion::Linear { velocity } => self.center0 + Vector3::from(velocity) * t_s,
            Motion::Oscillate { axis, amplitude_m, period_s } => {
                let phase = std::f64::consts::TAU * t_s / period_s;
                self.center0 + Vector3::from(axis).normalize() * (amplitude_m * phase.sin())
            }
        }
    }

    /// Velocity at time `t` (the obstacles translate; they do not spin).
    pub fn velocity_at(&self, t_s: f64) -> Vector3<f64> {
        match self.motion {
            Motion::None => Vector3::zeros(),
            Motion::Linear { velocity } => Vector3::from(velocity),
            Motion::Oscillate { axis, amplitude_m, period_s } => {
                let omega = std::f64::consts::TAU / period_s;
                Vector3::from(axis).normalize() * (amplitude_m * omega * (omega * t_s).cos())
            }
        }
    }

    /// `world_from_obstacle` at time `t`.
    pub fn pose_at(&self, t_s: f64) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.center_at(t_s)), self.rotation)
    }

    /// The parry shape, in its own frame.
    pub fn shape(&self) -> &SharedShape {
        &self.shape
    }

    /// Whether the obstacle moves at all.
    pub fn is_moving(&self) -> bool {
        !matches!(self.motion, Motion::None)
    }
}

/// A snapshot of every obstacle's pose at one instant, for many queries at that instant.
pub struct WorldAt<'a> {
    world: &'a World,
    poses: Vec<Isometry3<f64>>,
    velocities: Vec<Vector3<f64>>,
}

/// The obstacles and the ground.
#[derive(Debug, Clone)]
pub struct World {
    /// Obstacles in scene order.
    pub obstacles: Vec<WorldObstacle>,
    /// Whether the plane z = 0 exists.
    pub ground: bool,
}

impl World {
    /// The world of a scene.
    pub fn new(obstacles: &[Obstacle], ground: bool) -> Self {
        Self { obstacles: obstacles.iter().map(WorldObstacle::new).collect(), ground }
    }

    /// Poses of every obstacle at time `t`.
    pub fn at(&self, t_s: f64) -> WorldAt<'_> {
        WorldAt {
            world: self,
            poses: self.obstacles.iter().map(|o| o.pose_at(t_s)).collect(),
            velocities: self.obstacles.iter().map(|o| o.velocity_at(t_s)).collect(),
        }
    }
}

/// Which surface is nearest, and how far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clearance {
    /// Distance from the sphere to the surface, negative when overlapping.
    pub distance_m: f64,
    /// Obstacle index, or `None` for the ground.
    pub obstacle: Option<usize>,
}

impl WorldAt<'_> {
    /// First hit of a ray from `origin` along unit `direction` within `max_m`.
    pub fn cast(&self, origin: &Point3<f64>, direction: &Vector3<f64>, max_m: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut limit = max_m;
        if self.world.ground && direction.z < 0.0 && origin.z > 0.0 {
            let t = -origin.z / direction.z;
            if t <= limit {
                limit = t;
                best = Some(Hit { distance_m: t, velocity_mps: Vector3::zeros(), obstacle: None });
            }
        }
        let ray = Ray::new(*origin, *direction);
        for (i, (o, pose)) in self.world.obstacles.iter().zip(&self.poses).enumerate() {
            // Reject obstacles whose bounding sphere the ray misses or lies beyond the best hit.
            let to_center = pose.translation.vector - origin.coords;
            let along = to_center.dot(direction);
            let miss2 = to_center.norm_squared() - along * along;
            if miss2 > o.bound_m * o.bound_m || along - o.bound_m > limit {
                continue;
            }
            if let Some(t) = o.shape.cast_ray(pose, &ray, limit, true) {
                if t < limit {
                    limit = t;
                    best = Some(Hit { distance_m: t, velocity_mps: self.velocities[i], obstacle: Some(i) });
                }
            }
        }
        best
    }

    /// Distance from a sphere to the nearest surface (0 when touching, negative when
    /// overlapping); the ground counts only when `with_ground`.
    pub fn clearance(&self, center: &Point3<f64>, radius_m: f64, with_ground: bool) -> Option<Clearance> {
        let ground = self.world.ground && with_ground;
        let mut best = ground.then(|| Clearance { distance_m: center.z - radius_m, obstacle: None });
        for (i, (o, pose)) in self.world.obstacles.iter().zip(&self.poses).enumerate() {
            let d = o.shape.distance_to_point(pose, center, true) - radius_m;
            if best.is_none_or(|b| d < b.distance_m) {
                best = Some(Clearance { distance_m: d, obstacle: Some(i) });
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obstacle(shape: ShapeKind, center: [f64; 3], size: [f64; 3], rotation_deg: [f64; 3]) -> Obstacle {
        Obstacle { shape, center, size, rotation_deg, motion: Motion::None }
    }

    #[test]
    fn rays_hit_each_shape_at_its_surface() {
        let world = World::new(
            &[
                obstacle(ShapeKind::Box, [5.0, 0.0, 1.0], [1.0, 2.0, 2.0], [0.0; 3]),
                obstacle(ShapeKind::Sphere, [0.0, 4.0, 1.0], [0.5, 0.0, 0.0], [0.0; 3]),
                obstacle(ShapeKind::Cylinder, [-3.0, 0.0, 1.0], [0.5, 0.0, 4.0], [0.0; 3]),
            ],
            true,
        );
        let at = world.at(0.0);
        let o = Point3::new(0.0, 0.0, 1.0);
        let hit = |d: Vector3<f64>| at.cast(&o, &d, 10.0).map(|h| (h.distance_m, h.obstacle));
        assert_eq!(hit(Vector3::x()).map(|(d, i)| ((d * 1e9).round() / 1e9, i)), Some((4.5, Some(0))));
        assert!((hit(Vector3::y()).unwrap().0 - 3.5).abs() < 1e-9);
        assert!((hit(-Vector3::x()).unwrap().0 - 2.5).abs() < 1e-9);
        assert_eq!(hit(-Vector3::z()), Some((1.0, None)));
        assert_eq!(hit(Vector3::z()), None);
        // The cylinder stands on z: it is 4 m tall, so a ray slightly upward still hits it.
        assert!(hit(Vector3::new(-1.0, 0.0, 0.5).normalize()).is_some_and(|(_, i)| i == Some(2)));
    }

    #[test]
    fn clearance_is_exact_for_rotated_boxes() {
        let world = World::new(&[obstacle(ShapeKind::Box, [3.0, 0.0, 1.0], [0.2, 10.0, 4.0], [0.0, 0.0, 45.0])], false);
        let c = world.at(0.0).clearance(&Point3::new(0.0, 0.0, 1.0), 0.35, true).unwrap();
        let expected = 3.0 / 2f64.sqrt() - 0.1 - 0.35;
        assert!((c.distance_m - expected).abs() < 1e-9, "{c:?}");
    }

    #[test]
    fn moving_obstacles_report_their_velocity() {
        let mut o = obstacle(ShapeKind::Sphere, [2.0, 0.0, 1.0], [0.5, 0.0, 0.0], [0.0; 3]);
        o.motion = Motion::Oscillate { axis: [0.0, 0.0, 2.0], amplitude_m: 1.0, period_s: 4.0 };
        let world = World::new(&[o], false);
        assert!(
            (world.obstacles[0].velocity_at(0.0) - Vector3::new(0.0, 0.0, std::f64::consts::TAU / 4.0)).norm() < 1e-12
        );
        assert!((world.obstacles[0].center_at(1.0).z - 2.0).abs() < 1e-12);
        let hit = world.at(0.0).cast(&Point3::new(0.0, 0.0, 1.0), &Vector3::x(), 5.0).unwrap();
        assert!(hit.velocity_mps.z > 1.0);
    }
}
