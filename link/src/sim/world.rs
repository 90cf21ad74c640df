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
    /// For cylinders: radius and half-height (parry's frame: the axis is local y), for the
    /// analytic ray test.
    cylinder: Option<(f64, f64)>,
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
        let cylinder = matches!(o.shape, ShapeKind::Cylinder).then_some((sx, sz / 2.0));
        Self { shape, cylinder, center0: Vector3::from(o.center), rotation, motion: o.motion, bound_m }
    }

    /// First hit of `ray` within `max_m` at `pose` (0 when the ray starts inside). Cylinders
    /// are solved in closed form (parry casts them by GJK, the simulator's cost with many
    /// pillars); boxes and spheres go to parry's own closed forms.
    fn cast(&self, pose: &Isometry3<f64>, ray: &Ray, max_m: f64) -> Option<f64> {
        let Some((radius, half)) = self.cylinder else {
            return self.shape.cast_ray(pose, ray, max_m, true);
        };
        let o = pose.inverse_transform_point(&ray.origin);
        let d = pose.inverse_transform_vector(&ray.dir);
        let inside_radially = |t: f64| {
            let (x, z) = (o.x + t * d.x, o.z + t * d.z);
            x * x + z * z <= radius * radius
        };
        if o.y.abs() <= half && inside_radially(0.0) {
            return Some(0.0);
        }
        let mut best: Option<f64> = None;
        let mut consider = |t: f64| {
            if (0.0..=max_m).contains(&t) && best.is_none_or(|b| t < b) {
                best = Some(t);
            }
        };
        // The side: x^2 + z^2 = r^2 within the height.
        let a = d.x * d.x + d.z * d.z;
        if a > 1e-18 {
            let b = o.x * d.x + o.z * d.z;
            let c = o.x * o.x + o.z * o.z - radius * radius;
            let disc = b * b - a * c;
            if disc >= 0.0 {
                let root = disc.sqrt();
                for t in [(-b - root) / a, (-b + root) / a] {
                    if (o.y + t * d.y).abs() <= half {
                        consider(t);
                    }
                }
            }
        }
        // The caps.
        if d.y.abs() > 1e-18 {
            for y in [-half, half] {
                let t = (y - o.y) / d.y;
                if inside_radially(t) {
                    consider(t);
                }
            }
        }
        best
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
            if let Some(t) = o.cast(pose, &ray, limit) {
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
    fn the_closed_form_cylinder_agrees_with_parry() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut hits = 0;
        for _ in 0..3000 {
            let tilt = [rng.random_range(-60.0..60.0), rng.random_range(-60.0..60.0), rng.random_range(0.0..360.0)];
            let size = [rng.random_range(0.02..1.0), 0.0, rng.random_range(0.1..4.0)];
            let o = WorldObstacle::new(&obstacle(ShapeKind::Cylinder, [1.0, -0.5, 1.5], size, tilt));
            let pose = o.pose_at(0.0);
            let origin =
                Point3::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0), rng.random_range(-1.0..4.0));
            let aim = Point3::new(1.0, -0.5, 1.5)
                + Vector3::new(rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5), rng.random_range(-2.0..2.0));
            let ray = Ray::new(origin, (aim - origin).normalize());
            let ours = o.cast(&pose, &ray, 10.0);
            let parry = o.shape.cast_ray(&pose, &ray, 10.0, true);
            match (ours, parry) {
                (Some(a), Some(b)) => {
                    hits += 1;
                    assert!((a - b).abs() < 1e-6, "{a} vs parry {b}");
                }
                (None, None) => {}
                // A ray grazing the rim may go either way within rounding.
                (a, b) => {
                    let t = a.or(b).unwrap_or_default();
                    let p = pose.inverse_transform_point(&ray.point_at(t));
                    let (r, h) = o.cylinder.unwrap();
                    let rim = ((p.x * p.x + p.z * p.z).sqrt() - r).abs().min((p.y.abs() - h).abs());
                    assert!(rim < 1e-6, "ours {a:?}, parry {b:?} away from the rim ({rim})");
                }
            }
        }
        assert!(hits > 500, "{hits} hits");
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
