//! The external pose input: a motion-capture system (or anything that knows where the drone is)
//! sends one UDP datagram per pose, and while such poses keep coming they replace dead
//! reckoning for position and attitude.
//!
//! The datagram is ASCII, numbers separated by spaces or commas, in the scene's world frame
//! (x forward at the start, y left, z up; metres):
//! - `x y z qw qx qy qz`: position of the vehicle's centre and the unit quaternion
//!   `world_from_body` (normalised on receipt), or
//! - `x y z yaw`: position and heading (radians, counter-clockwise), level attitude.
//!
//! A leading word `pose` is allowed and ignored. Velocity still comes from the drone's own
//! navdata, turned into the world frame by the external heading.

use nalgebra::{Point3, Quaternion, Rotation3, UnitQuaternion};

use super::session::Reckoned;
use crate::LinkError;

/// Poses older than this no longer replace dead reckoning.
pub const EXTERNAL_POSE_FRESH_S: f64 = 0.2;

/// One external pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExternalPose {
    /// The vehicle's centre, world frame.
    pub position_m: Point3<f64>,
    /// `world_from_body`.
    pub attitude: UnitQuaternion<f64>,
}

/// Parses one datagram.
pub fn parse(bytes: &[u8]) -> Result<ExternalPose, LinkError> {
    let text = std::str::from_utf8(bytes).map_err(|_| LinkError::Pose("not UTF-8 text".into()))?;
    let mut words = text.split(|c: char| c.is_whitespace() || c == ',').filter(|w| !w.is_empty()).peekable();
    if words.peek().is_some_and(|w| w.eq_ignore_ascii_case("pose")) {
        words.next();
    }
    let numbers = words
        .map(|w| {
            w.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| LinkError::Pose(format!("`{w}` is not a finite number")))
        })
        .collect::<Result<Vec<f64>, LinkError>>()?;
    let position_m = |n: &[f64]| Point3::new(n[0], n[1], n[2]);
    match numbers.len() {
        4 => Ok(ExternalPose {
            position_m: position_m(&numbers),
            attitude: UnitQuaternion::from_euler_angles(0.0, 0.0, numbers[3]),
        }),
        7 => {
            let q = Quaternion::new(numbers[3], numbers[4], numbers[5], numbers[6]);
            if q.norm() < 1e-6 {
                return Err(LinkError::Pose("the quaternion has no length".into()));
            }
            Ok(ExternalPose { position_m: position_m(&numbers), attitude: UnitQuaternion::from_quaternion(q) })
        }
        n => Err(LinkError::Pose(format!("{n} numbers; expected 7 (x y z qw qx qy qz) or 4 (x y z yaw)"))),
    }
}

/// The dead-reckoned pose with an external one laid over it: position and attitude from the
/// external pose, the navdata velocity turned by the difference in heading.
pub fn fuse(reckoned: &Reckoned, external: &ExternalPose) -> Reckoned {
    let (roll, pitch, yaw) = external.attitude.euler_angles();
    let turn = Rotation3::from_euler_angles(0.0, 0.0, yaw - reckoned.yaw_rad);
    Reckoned {
        position_m: external.position_m,
        velocity_mps: turn * reckoned.velocity_mps,
        yaw_rad: yaw,
        roll_rad: roll,
        pitch_rad: pitch,
        ..*reckoned
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    proptest::proptest! {
        /// Any datagram: a pose or an error that says what was wrong, never a panic, never a
        /// non-finite pose.
        #[test]
        fn any_datagram_parses_or_says_why(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..200)) {
            match parse(&bytes) {
                Ok(p) => proptest::prop_assert!(p.position_m.coords.iter().all(|v| v.is_finite())),
                Err(e) => proptest::prop_assert!(!e.to_string().is_empty()),
            }
        }

        /// Numbers that look like a pose, some not finite: never a panic.
        #[test]
        fn number_lists_never_panic(numbers in proptest::collection::vec(proptest::prelude::any::<f64>(), 0..9)) {
            let text: Vec<String> = numbers.iter().map(|n| n.to_string()).collect();
            if let Ok(p) = parse(text.join(" ").as_bytes()) {
                proptest::prop_assert!(p.position_m.coords.iter().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn both_forms_parse() {
        let p = parse(b"1.5 -2 0.8 1 0 0 0").unwrap();
        assert_eq!(p.position_m, Point3::new(1.5, -2.0, 0.8));
        assert!(p.attitude.angle() < 1e-12);
        let q = parse(b"pose,0,0,1,1.0").unwrap();
        assert!((q.attitude.euler_angles().2 - 1.0).abs() < 1e-12);
        // An unnormalised quaternion is normalised: 90 degrees about z.
        let r = parse(b"0 0 1 2 0 0 2").unwrap();
        assert!((r.attitude.euler_angles().2 - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    }

    #[test]
    fn bad_datagrams_say_why() {
        for (bytes, why) in [
            (&b"1 2 3"[..], "3 numbers"),
            (b"1 2 3 x", "`x` is not"),
            (b"0 0 0 0 0 0 0", "no length"),
            (b"1 2 3 inf", "`inf` is not"),
            (b"\xff\xfe", "UTF-8"),
        ] {
            let e = parse(bytes).unwrap_err().to_string();
            assert!(e.contains(why), "{e}");
        }
    }

    #[test]
    fn fusing_takes_the_external_pose_and_turns_the_velocity() {
        let reckoned = Reckoned {
            position_m: Point3::new(5.0, 5.0, 1.0),
            velocity_mps: Vector3::new(1.0, 0.0, 0.1),
            yaw_rad: 0.0,
            roll_rad: 0.0,
            pitch_rad: 0.0,
            altitude_m: 1.0,
            battery_percent: 50,
        };
        let external = parse(format!("1 2 1.2 {}", std::f64::consts::FRAC_PI_2).as_bytes()).unwrap();
        let f = fuse(&reckoned, &external);
        assert_eq!(f.position_m, Point3::new(1.0, 2.0, 1.2));
        assert!((f.velocity_mps - Vector3::new(0.0, 1.0, 0.1)).norm() < 1e-6, "{}", f.velocity_mps);
        assert_eq!(f.battery_percent, 50);
    }
}
