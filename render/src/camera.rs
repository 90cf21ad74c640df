//! Cameras: orbit around a point, follow behind the vehicle (heading-locked), top-down, and
//! first-person; perspective with reverse-free depth in [0, 1]; and the pick ray through a pixel.

use nalgebra::{Matrix4, Perspective3, Point3, Vector3};

/// How the camera is placed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraMode {
    /// Around `target` at `distance_m`, `yaw_rad` about z from +x, `pitch_rad` above the horizon.
    Orbit {
        /// The point looked at.
        target: Point3<f64>,
        /// Heading of the eye as seen from the target.
        yaw_rad: f64,
        /// Elevation of the eye.
        pitch_rad: f64,
        /// Eye distance.
        distance_m: f64,
    },
    /// Behind and above the vehicle, turning with its heading.
    Follow {
        /// Distance behind.
        behind_m: f64,
        /// Height above.
        above_m: f64,
    },
    /// Straight down from `height_m` above the vehicle, heading up the image.
    Top {
        /// Height above the vehicle.
        height_m: f64,
    },
    /// From the vehicle's centre along its heading.
    FirstPerson,
}

/// A camera ready to draw: eye, target, up and the lens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: Point3<f64>,
    /// Point looked at.
    pub target: Point3<f64>,
    /// Up direction.
    pub up: Vector3<f64>,
    /// Vertical field of view.
    pub fov_y_rad: f64,
    /// Near plane.
    pub near_m: f64,
    /// Far plane.
    pub far_m: f64,
}

impl Camera {
    /// Places a camera for `mode` given the vehicle's position and heading.
    pub fn place(mode: CameraMode, vehicle: Point3<f64>, yaw_rad: f64) -> Self {
        let heading = Vector3::new(yaw_rad.cos(), yaw_rad.sin(), 0.0);
        let (eye, target, up) = match mode {
            CameraMode::Orbit { target, yaw_rad, pitch_rad, distance_m } => {
                let dir =
                    Vector3::new(pitch_rad.cos() * yaw_rad.cos(), pitch_rad.cos() * yaw_rad.sin(), pitch_rad.sin());
                (target + dir * distance_m, target, Vector3::z())
            }
            CameraMode::Follow { behind_m, above_m } => {
                (vehicle - heading * behind_m + Vector3::z() * above_m, vehicle + heading * 2.0, Vector3::z())
            }
            CameraMode::Top { height_m } => (vehicle + Vector3::z() * height_m, vehicle, heading),
            CameraMode::FirstPerson => (vehicle, vehicle + heading, Vector3::z()),
        };
        Self { eye, target, up, fov_y_rad: 60f64.to_radians(), near_m: 0.05, far_m: 500.0 }
    }

    /// `clip_from_world` for a viewport of `aspect` = width / height, depth in [0, 1].
    pub fn clip_from_world(&self, aspect: f64) -> Matrix4<f64> {
        let view = Matrix4::look_at_rh(&self.eye, &self.target, &self.safe_up());
        let gl = Perspective3::new(aspect.max(1e-6), self.fov_y_rad, self.near_m, self.far_m).to_homogeneous();
        // OpenGL's z in [-1, 1] to wgpu's [0, 1].
        let to_zero_one = Matrix4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0, 0.0, 1.0);
        to_zero_one * gl * view
    }

    /// An up vector not parallel to the viewing direction.
    fn safe_up(&self) -> Vector3<f64> {
        let forward = (self.target - self.eye).normalize();
        if forward.cross(&self.up).norm() < 1e-6 {
            Vector3::x()
        } else {
            self.up
        }
    }

    /// The world-space ray through pixel `(x, y)` (origin top-left) of a `width` x `height`
    /// viewport: origin at the eye, unit direction.
    pub fn pick_ray(&self, x: f64, y: f64, width: f64, height: f64) -> (Point3<f64>, Vector3<f64>) {
        let clip_from_world = self.clip_from_world(width / height.max(1.0));
        let world_from_clip = clip_from_world.try_inverse().unwrap_or_else(Matrix4::identity);
        let ndc_x = 2.0 * (x + 0.5) / width.max(1.0) - 1.0;
        let ndc_y = 1.0 - 2.0 * (y + 0.5) / height.max(1.0);
        let far = world_from_clip.transform_point(&Point3::new(ndc_x, ndc_y, 1.0));
        let near = world_from_clip.transform_point(&Point3::new(ndc_x, ndc_y, 0.0));
        (self.eye, (far - near).normalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_projects_to_the_centre_and_depth_is_in_zero_one() {
        let cam = Camera::place(
            CameraMode::Orbit { target: Point3::new(1.0, 2.0, 0.5), yaw_rad: 0.7, pitch_rad: 0.4, distance_m: 6.0 },
            Point3::origin(),
            0.0,
        );
        let p = cam.clip_from_world(16.0 / 9.0).transform_point(&cam.target);
        assert!(p.x.abs() < 1e-9 && p.y.abs() < 1e-9, "{p}");
        assert!(p.z > 0.0 && p.z < 1.0);
    }

    #[test]
    fn the_pick_ray_through_the_centre_hits_the_target() {
        let cam = Camera::place(CameraMode::Follow { behind_m: 4.0, above_m: 2.0 }, Point3::new(3.0, 1.0, 1.5), 0.5);
        let (o, d) = cam.pick_ray(399.5, 299.5, 800.0, 600.0);
        let to_target = (cam.target - o).normalize();
        assert!((d - to_target).norm() < 1e-6, "{d} vs {to_target}");
    }

    #[test]
    fn top_down_looks_straight_down_with_heading_up() {
        let cam =
            Camera::place(CameraMode::Top { height_m: 20.0 }, Point3::new(0.0, 0.0, 1.0), std::f64::consts::FRAC_PI_2);
        let m = cam.clip_from_world(1.0);
        let ahead = m.transform_point(&Point3::new(0.0, 3.0, 1.0));
        assert!(ahead.y > 0.1 && ahead.x.abs() < 1e-9, "heading is up the image: {ahead}");
    }
}
