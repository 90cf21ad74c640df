//! A vehicle camera's model: where it sits on the body, which way it looks, and its pinhole
//! intrinsics. One model serves both ends: the emulators render their video from it, and the
//! console projects the assist's shells, arrows and nearest points into the picture with it.
//!
//! Frames: the body is x forward, y left, z up; the camera is x right, y down, z along the
//! optical axis (the computer-vision convention), so a pixel is `(fx x/z + cx, fy y/z + cy)`.
//!
//! The AR.Drone 2.0's front camera ([`CameraModel::ardrone_front`]): Parrot gives a 92-degree
//! diagonal field of view for its wide-angle lens. Over the 640 x 360 picture it streams
//! (diagonal 734.3 px) that is a focal length of 367.2 / tan 46 deg = 354.6 px, 84.1 degrees
//! across and 53.8 degrees up and down, with the principal point at the centre. The lens is at
//! the hull's nose, about 0.2 m ahead of the centre and level with it, looking straight ahead.
//! These are nominal figures, not a calibration: the real lens adds barrel distortion that this
//! model leaves out, so an overlay drifts by a few pixels towards the picture's corners.

use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};

/// A pinhole camera fixed to the body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// Picture width, pixels.
    pub width: u32,
    /// Picture height, pixels.
    pub height: u32,
    /// Focal length, pixels (square pixels).
    pub focal_px: f64,
    /// Where the lens is, body frame, m.
    pub position_body_m: Vector3<f64>,
    /// The optical axis tilted down from the body's x axis, radians (0: straight ahead).
    pub pitch_down_rad: f64,
}

impl CameraModel {
    /// The AR.Drone 2.0's front camera as this module's doc gives it.
    pub fn ardrone_front() -> Self {
        let (width, height) = (640u32, 360u32);
        let half_diagonal_px = f64::from(width).hypot(f64::from(height)) / 2.0;
        Self {
            width,
            height,
            focal_px: half_diagonal_px / 46f64.to_radians().tan(),
            position_body_m: Vector3::new(0.2, 0.0, 0.0),
            pitch_down_rad: 0.0,
        }
    }

    /// The vertical field of view, radians.
    pub fn fov_y_rad(&self) -> f64 {
        2.0 * (f64::from(self.height) / 2.0 / self.focal_px).atan()
    }

    /// The horizontal field of view, radians.
    pub fn fov_x_rad(&self) -> f64 {
        2.0 * (f64::from(self.width) / 2.0 / self.focal_px).atan()
    }

    /// `body_from_camera`: the camera frame (x right, y down, z forward) in the body's.
    pub fn body_from_camera(&self) -> Isometry3<f64> {
        // Columns: the camera's x, y, z axes in body coordinates, before the tilt.
        let level = UnitQuaternion::from_basis_unchecked(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.pitch_down_rad);
        Isometry3::from_parts(Translation3::from(self.position_body_m), tilt * level)
    }

    /// `world_from_camera` for the body at `world_from_body`.
    pub fn world_from_camera(&self, world_from_body: &Isometry3<f64>) -> Isometry3<f64> {
        world_from_body * self.body_from_camera()
    }

    /// The pixel a world point falls on (x right, y down, from the top-left corner), or `None`
    /// when it is behind the lens (closer along the axis than `near_m`). Points outside the
    /// picture are returned too: a line drawn to them is clipped by the painter.
    pub fn project(
        &self,
        world_from_camera: &Isometry3<f64>,
        point_world: &Point3<f64>,
        near_m: f64,
    ) -> Option<Point2<f64>> {
        let p = world_from_camera.inverse_transform_point(point_world);
        if p.z < near_m {
            return None;
        }
        Some(Point2::new(
            self.focal_px * p.x / p.z + f64::from(self.width) / 2.0,
            self.focal_px * p.y / p.z + f64::from(self.height) / 2.0,
        ))
    }
}

/// What renders an emulated camera's pictures (the app gives one built on the renderer, so
/// this crate stays free of the GPU).
pub trait CameraPictures: Send {
    /// The picture the camera of `model` sees with the body at `world_from_body` at the
    /// simulation's `time_s` (moving obstacles move), as `model.width * model.height` RGBA
    /// pixels, top row first; the error says why not.
    fn picture(
        &mut self,
        model: &CameraModel,
        world_from_body: &Isometry3<f64>,
        time_s: f64,
    ) -> Result<Vec<u8>, String>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_front_camera_sees_what_is_ahead_at_the_centre() {
        let camera = CameraModel::ardrone_front();
        assert!((camera.focal_px - 354.6).abs() < 0.1, "{}", camera.focal_px);
        assert!((camera.fov_x_rad().to_degrees() - 84.1).abs() < 0.1);
        assert!((camera.fov_y_rad().to_degrees() - 53.8).abs() < 0.1);
        // Body at (1, 2, 1.5) facing +y (yaw 90 degrees).
        let body = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 1.5),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let camera_pose = camera.world_from_camera(&body);
        let ahead = camera.project(&camera_pose, &Point3::new(1.0, 7.2, 1.5), 0.05).unwrap();
        assert!((ahead - Point2::new(320.0, 180.0)).norm() < 1e-9, "{ahead}");
        // Left of the body (world -x when facing +y) is left in the picture; up is up.
        let left = camera.project(&camera_pose, &Point3::new(0.0, 7.2, 1.5), 0.05).unwrap();
        assert!(left.x < 320.0 && (left.y - 180.0).abs() < 1e-9);
        let up = camera.project(&camera_pose, &Point3::new(1.0, 7.2, 2.5), 0.05).unwrap();
        assert!(up.y < 180.0);
        assert!(camera.project(&camera_pose, &Point3::new(1.0, 0.0, 1.5), 0.05).is_none(), "behind");
        // A point at the edge of the horizontal field lands on the picture's edge.
        let half = camera.fov_x_rad() / 2.0;
        let edge = camera.project(&Isometry3::identity(), &Point3::new(half.tan() * 5.0, 0.0, 5.0), 0.05).unwrap();
        assert!((edge.x - 640.0).abs() < 1e-6);
    }

    #[test]
    fn tilting_down_moves_what_is_ahead_up_the_picture() {
        let camera = CameraModel { pitch_down_rad: 0.2, ..CameraModel::ardrone_front() };
        let pose = camera.world_from_camera(&Isometry3::identity());
        let ahead = camera.project(&pose, &Point3::new(10.0, 0.0, 0.0), 0.05).unwrap();
        assert!(ahead.y < 180.0 - 50.0, "{ahead}");
    }
}
