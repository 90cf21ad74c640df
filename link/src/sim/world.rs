//! The simulated world: the scene's obstacles as parry3d shapes that move with time, and the
//! ground plane. Answers the two questions the simulator asks: where does a ray first hit, and
//! how far is the vehicle's sphere from every surface.

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::query::Ray;
use parry3d_f64::shape::{Ball, Cuboid, Cylinder, SharedShape};

use crate::scene::{Motion, Obstacle, ShapeKind};

/// One obstacle, ready for queries at any time.
#[derive(Clone)]
pub struct WorldObstacle {
    shape: SharedShape,
    /// The shape's dimensions for the closed-form ray tests.
    form: Form,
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

/// A shape's dimensions in its own frame, for the closed-form ray tests.
#[derive(Debug, Clone, Copy)]
enum Form {
    /// Half extents along the local axes.
    Box {
        half: Vector3<f64>,
    },
    Sphere {
        radius: f64,
    },
    /// Radius and half-height; the axis is local y (parry's frame).
    Cylinder {
        radius: f64,
        half: f64,
    },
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
        let form = match o.shape {
            ShapeKind::Box => Form::Box { half: Vector3::new(sx, sy, sz) / 2.0 },
            ShapeKind::Sphere => Form::Sphere { radius: sx },
            ShapeKind::Cylinder => Form::Cylinder { radius: sx, half: sz / 2.0 },
        };
        Self { shape, form, center0: Vector3::from(o.center), rotation, motion: o.motion, bound_m }
    }

    /// First hit within `max_m` of the ray from `origin` along `direction`, both in the
    /// obstacle's own frame (0 when the ray starts inside). Each shape is solved in closed form:
    /// the slab test for boxes, the quadratic for spheres and for a cylinder's side with its two
    /// caps (parry casts through a shape trait object, and cylinders by GJK, which was the
    /// simulator's cost with many pillars; `the_closed_forms_agree_with_parry` holds them to it).
    fn local_cast(&self, o: &Point3<f64>, d: &Vector3<f64>, max_m: f64) -> Option<f64> {
        match self.form {
            Form::Box { half } => {
                // The box relative to the ray's origin.
                let lo = std::array::from_fn(|a| -half[a] - o[a]);
                let hi = std::array::from_fn(|a| half[a] - o[a]);
                assist::slab::ray_box_entry(&[d.x, d.y, d.z], &lo, &hi, max_m, 1e-15)
            }
            Form::Sphere { radius } => {
                let c = o.coords.norm_squared() - radius * radius;
                if c <= 0.0 {
                    return Some(0.0);
                }
                let b = o.coords.dot(d);
                let disc = b * b - c;
                if b > 0.0 || disc < 0.0 {
                    return None;
                }
                let t = -b - disc.sqrt();
                (t <= max_m).then_some(t)
            }
            Form::Cylinder { radius, half } => {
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
        }
    }

    /// First hit of `ray` (world frame) within `max_m` with the obstacle at `pose` (0 when the
    /// ray starts inside).
    pub fn cast(&self, pose: &Isometry3<f64>, ray: &Ray, max_m: f64) -> Option<f64> {
        let o = pose.inverse_transform_point(&ray.origin);
        let d = pose.inverse_transform_vector(&ray.dir);
        self.local_cast(&o, &d, max_m)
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
    /// `obstacle_from_world` rotations, as matrices for the rays' hot loop.
    obstacle_from_world: Vec<Matrix3<f64>>,
    velocities: Vec<Vector3<f64>>,
}

/// One obstacle seen from a scan's origin.
#[derive(Debug, Clone, Copy)]
struct Seen {
    index: usize,
    /// Origin to centre, world axes.
    to_centre: Vector3<f64>,
    distance2: f64,
    /// The origin in the obstacle's frame.
    local_origin: Point3<f64>,
}

/// Many rays from one origin at one instant (a scan): each obstacle's offset and the origin in
/// its frame are computed once, obstacles wholly beyond the range are left out, and each ray
/// tries first the obstacle the previous ray hit (neighbouring rays mostly hit the same one), so
/// the others' bounding spheres usually lie beyond that hit and cost one dot product.
pub struct RaysFrom<'w> {
    at: &'w WorldAt<'w>,
    origin: Point3<f64>,
    max_m: f64,
    seen: Vec<Seen>,
    /// Position in `seen` of the obstacle the last ray hit.
    last: Option<usize>,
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
            obstacle_from_world: self
                .obstacles
                .iter()
                .map(|o| o.rotation.inverse().to_rotation_matrix().into_inner())
                .collect(),
            velocities: self.obstacles.iter().map(|o| o.velocity_at(t_s)).collect(),
        }
    }
}

impl RaysFrom<'_> {
    /// First hit along unit `direction` (world frame).
    pub fn cast(&mut self, direction: &Vector3<f64>) -> Option<Hit> {
        let at = self.at;
        let (mut best, mut limit) = at.ground_hit(&self.origin, direction, self.max_m);
        let mut best_seen = None;
        let first = self.last.into_iter();
        let rest = (0..self.seen.len()).filter(|&k| Some(k) != self.last);
        for k in first.chain(rest) {
            let s = &self.seen[k];
            let o = &at.world.obstacles[s.index];
            let along = s.to_centre.dot(direction);
            if along - o.bound_m > limit || along < -o.bound_m || s.distance2 - along * along > o.bound_m * o.bound_m {
                continue;
            }
            let d = at.obstacle_from_world[s.index] * direction;
            if let Some(t) = o.local_cast(&s.local_origin, &d, limit) {
                if t < limit {
                    limit = t;
                    best_seen = Some(k);
                    best = Some(Hit { distance_m: t, velocity_mps: at.velocities[s.index], obstacle: Some(s.index) });
                }
            }
        }
        if best_seen.is_some() {
            self.last = best_seen;
        }
        best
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
        self.rays_from(origin, max_m).cast(direction)
    }

    /// The ground's hit within `max_m`, and the limit left for the obstacles.
    fn ground_hit(&self, origin: &Point3<f64>, direction: &Vector3<f64>, max_m: f64) -> (Option<Hit>, f64) {
        if self.world.ground && direction.z < 0.0 && origin.z > 0.0 {
            let t = -origin.z / direction.z;
            if t <= max_m {
                return (Some(Hit { distance_m: t, velocity_mps: Vector3::zeros(), obstacle: None }), t);
            }
        }
        (None, max_m)
    }

    /// Prepares rays from `origin` reaching `max_m` (see [`RaysFrom`]).
    pub fn rays_from(&self, origin: &Point3<f64>, max_m: f64) -> RaysFrom<'_> {
        let seen = self
            .world
            .obstacles
            .iter()
            .zip(&self.poses)
            .enumerate()
            .filter_map(|(index, (o, pose))| {
                let to_centre = pose.translation.vector - origin.coords;
                let distance2 = to_centre.norm_squared();
                (distance2.sqrt() - o.bound_m <= max_m).then(|| Seen {
                    index,
                    to_centre,
                    distance2,
                    local_origin: Point3::from(self.obstacle_from_world[index] * -to_centre),
                })
            })
            .collect();
        RaysFrom { at: self, origin: *origin, max_m, seen, last: None }
    }

    /// The point of obstacle `index` nearest `point` (itself when inside), world frame.
    pub fn nearest_point(&self, index: usize, point: &Point3<f64>) -> Point3<f64> {
        self.world.obstacles[index].shape.project_point(&self.poses[index], point, true).point
    }

    /// Where `point` (world frame) lies in obstacle `index`'s own frame at this instant: a
    /// moving obstacle's surface keeps its coordinates there.
    pub fn in_obstacle_frame(&self, index: usize, point: &Point3<f64>) -> Point3<f64> {
        self.poses[index].inverse_transform_point(point)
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

    /// Distance from `p` (obstacle frame) to the surface of `form`, for rays that graze an
    /// edge, where ours and parry's may differ within rounding.
    fn off_edge(form: Form, p: &Point3<f64>) -> f64 {
        match form {
            Form::Box { half } => (0..3).map(|a| (p[a].abs() - half[a]).abs()).fold(f64::INFINITY, f64::min),
            Form::Sphere { radius } => (p.coords.norm() - radius).abs(),
            Form::Cylinder { radius, half } => {
                ((p.x * p.x + p.z * p.z).sqrt() - radius).abs().min((p.y.abs() - half).abs())
            }
        }
    }

    #[test]
    fn the_closed_forms_agree_with_parry() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for shape in [ShapeKind::Box, ShapeKind::Sphere, ShapeKind::Cylinder] {
            let (mut hits, mut inside) = (0, 0);
            for _ in 0..3000 {
                let tilt = [rng.random_range(-60.0..60.0), rng.random_range(-60.0..60.0), rng.random_range(0.0..360.0)];
                let size = [rng.random_range(0.02..1.0), rng.random_range(0.02..3.0), rng.random_range(0.1..4.0)];
                let o = WorldObstacle::new(&obstacle(shape, [1.0, -0.5, 1.5], size, tilt));
                let pose = o.pose_at(0.0);
                let origin =
                    Point3::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0), rng.random_range(-1.0..4.0));
                let aim = Point3::new(1.0, -0.5, 1.5)
                    + Vector3::new(
                        rng.random_range(-1.5..1.5),
                        rng.random_range(-1.5..1.5),
                        rng.random_range(-2.0..2.0),
                    );
                let ray = Ray::new(origin, (aim - origin).normalize());
                let ours = o.cast(&pose, &ray, 10.0);
                let parry = o.shape.cast_ray(&pose, &ray, 10.0, true);
                match (ours, parry) {
                    (Some(a), Some(b)) => {
                        hits += 1;
                        inside += usize::from(a == 0.0);
                        assert!((a - b).abs() < 1e-6, "{shape}: {a} vs parry {b}");
                    }
                    (None, None) => {}
                    (a, b) => {
                        let t = a.or(b).unwrap_or_default();
                        let edge = off_edge(o.form, &pose.inverse_transform_point(&ray.point_at(t)));
                        assert!(edge < 1e-6, "{shape}: ours {a:?}, parry {b:?} away from an edge ({edge})");
                    }
                }
            }
            assert!(hits > 300 && inside > 10, "{shape}: {hits} hits, {inside} from inside");
        }
    }

    #[test]
    fn a_scan_s_rays_find_what_single_rays_find() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let shapes = [ShapeKind::Box, ShapeKind::Sphere, ShapeKind::Cylinder];
        let obstacles: Vec<Obstacle> = (0..40)
            .map(|i| {
                let centre = [rng.random_range(-8.0..8.0), rng.random_range(-8.0..8.0), rng.random_range(0.0..3.0)];
                let size = [rng.random_range(0.05..1.0), rng.random_range(0.05..2.0), rng.random_range(0.2..3.0)];
                obstacle(shapes[i % 3], centre, size, [0.0, 0.0, rng.random_range(0.0..90.0)])
            })
            .collect();
        let world = World::new(&obstacles, true);
        let at = world.at(0.0);
        let origin = Point3::new(0.3, -0.2, 1.2);
        let mut rays = at.rays_from(&origin, 6.0);
        let (mut hits, mut obstacle_hits) = (0, 0);
        for i in 0..4000 {
            // A lidar-like sweep, so neighbouring rays are neighbours, as in a scan.
            let (azimuth, elevation) = (i as f64 * 0.0157, ((i % 40) as f64 - 20.0) * 0.04);
            let d = Vector3::new(azimuth.cos() * elevation.cos(), azimuth.sin() * elevation.cos(), elevation.sin());
            // Every obstacle and the ground tried, nothing culled.
            let ray = Ray::new(origin, d);
            let ground = (d.z < 0.0).then(|| -origin.z / d.z).filter(|&t| t <= 6.0);
            let every = world
                .obstacles
                .iter()
                .zip(&at.poses)
                .filter_map(|(o, pose)| o.cast(pose, &ray, 6.0))
                .chain(ground)
                .min_by(f64::total_cmp);
            let (a, b) = (rays.cast(&d), every);
            match (a.map(|h| h.distance_m), b) {
                (Some(a), Some(b)) => assert!((a - b).abs() < 1e-9, "ray {i}: {a} vs {b}"),
                (a, b) => assert_eq!(a, b, "ray {i}"),
            }
            hits += usize::from(a.is_some());
            obstacle_hits += usize::from(a.is_some_and(|h| h.obstacle.is_some()));
        }
        assert!(hits > 1000 && obstacle_hits > 500, "{hits} hits, {obstacle_hits} on obstacles");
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
