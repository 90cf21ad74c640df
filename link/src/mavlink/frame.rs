//! The one place MAVLink's frames meet ours. MAVLink's local frame is NED (x north, y east,
//! z down) and its body frame FRD (x forward, y right, z down); ours are x north, y west, z up
//! in the world and x forward, y left, z up on the body. Both pairs differ by a half turn about
//! x, `F = diag(1, -1, -1)`: a vector maps as `F v`, an attitude as `F R F` (so roll keeps its
//! sign, pitch and yaw change it), a yaw rate changes sign.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// A NED (or FRD) vector in ours, or back: the map is its own inverse.
pub fn flip(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// A NED position or velocity (`LOCAL_POSITION_NED`'s `x, y, z` or `vx, vy, vz`) in our world.
pub fn world_from_ned(ned: [f32; 3]) -> Vector3<f64> {
    flip(&Vector3::new(f64::from(ned[0]), f64::from(ned[1]), f64::from(ned[2])))
}

/// Our world vector as NED, for setpoints (`SET_POSITION_TARGET_LOCAL_NED`).
pub fn ned_from_world(v: &Vector3<f64>) -> [f32; 3] {
    let f = flip(v);
    [f.x as f32, f.y as f32, f.z as f32]
}

const F: Matrix3<f64> = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);

/// `ATTITUDE`'s roll, pitch, yaw (radians, NED from FRD) as our `world_from_body`.
pub fn attitude_from_ned(roll_rad: f32, pitch_rad: f32, yaw_rad: f32) -> UnitQuaternion<f64> {
    let ned_from_frd = Rotation3::from_euler_angles(f64::from(roll_rad), f64::from(pitch_rad), f64::from(yaw_rad));
    let ours = F * ned_from_frd.matrix() * F;
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(ours))
}

/// Our `world_from_body` as MAVLink's roll, pitch, yaw (radians): the inverse of
/// [`attitude_from_ned`].
pub fn attitude_to_ned(world_from_body: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    let ned = F * world_from_body.to_rotation_matrix().matrix() * F;
    Rotation3::from_matrix_unchecked(ned).euler_angles()
}

/// Our yaw rate (counter-clockwise from above) as MAVLink's (clockwise), or back.
pub fn flip_yaw_rate(rate_rps: f64) -> f64 {
    -rate_rps
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn north_east_down_is_north_west_up_flipped_and_back() {
        let ours = world_from_ned([3.0, 2.0, -1.5]);
        assert_eq!(ours, Vector3::new(3.0, -2.0, 1.5), "1.5 m up, 2 m east is 2 m toward -y (west is +y)");
        let back = ned_from_world(&ours);
        assert_eq!(back, [3.0, 2.0, -1.5]);
    }

    #[test]
    fn attitudes_round_trip_and_keep_their_meaning() {
        // Yawed 90 degrees clockwise (MAVLink: to the east): our nose points to -y, yaw -90.
        let east = attitude_from_ned(0.0, 0.0, std::f32::consts::FRAC_PI_2);
        let nose = east * Vector3::x();
        assert!((nose - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-6, "{nose}");
        // Pitched nose up (MAVLink: positive pitch): the nose rises in ours too.
        let up = attitude_from_ned(0.0, 0.3, 0.0) * Vector3::x();
        assert!(up.z > 0.25, "{up}");
        // Rolled right side down (MAVLink: positive roll): our body's left (+y) rises.
        let left = attitude_from_ned(0.3, 0.0, 0.0) * Vector3::y();
        assert!(left.z > 0.25, "{left}");
        for (r, p, y) in [(0.1f32, -0.2f32, 2.5f32), (-0.4, 0.3, -1.0), (0.0, 0.0, 0.0)] {
            let (r2, p2, y2) = attitude_to_ned(&attitude_from_ned(r, p, y));
            assert!((r2 - f64::from(r)).abs() < 1e-6 && (p2 - f64::from(p)).abs() < 1e-6, "{r} {p}");
            assert!((y2 - f64::from(y)).abs() < 1e-6, "{y} vs {y2}");
        }
        assert_eq!(flip_yaw_rate(flip_yaw_rate(0.7)), 0.7);
    }
}
