//! `OBSTACLE_DISTANCE` (MAVLink message 330) as sectors and sensor points.
//!
//! The message holds up to 72 distances in centimetres, element `i` looking
//! `angle_offset + i * increment` degrees clockwise from north (`MAV_FRAME_GLOBAL`,
//! `MAV_FRAME_LOCAL_NED`) or from the vehicle's nose (`MAV_FRAME_BODY_FRD`); `increment_f`, when
//! non-zero, replaces the whole-degree `increment` (negative: counter-clockwise). A value of
//! `max_distance + 1` (or anything above `max_distance`) means nothing there, `UINT16_MAX` means
//! unknown or unused, and values at or below `min_distance` are inside the sensor's blind zone
//! (PX4's collision prevention ignores them; they are kept apart here so the link can choose).
//! Bearings here are ours: radians counter-clockwise seen from above.

use nalgebra::Vector3;

use crate::sim::quadrotor::wrap_angle;

/// The bins' reference direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinFrame {
    /// Clockwise from north (`MAV_FRAME_GLOBAL`, `MAV_FRAME_LOCAL_NED`; the default).
    North,
    /// Clockwise from the vehicle's nose (`MAV_FRAME_BODY_FRD`).
    Body,
}

/// The message's fields, as received.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleDistance {
    /// `distances`, cm.
    pub distances_cm: [u16; 72],
    /// `min_distance`, cm.
    pub min_distance_cm: u16,
    /// `max_distance`, cm.
    pub max_distance_cm: u16,
    /// `increment`, whole degrees.
    pub increment_deg: u8,
    /// `increment_f`, degrees (0: use `increment`).
    pub increment_f_deg: f32,
    /// `angle_offset`, degrees clockwise.
    pub angle_offset_deg: f32,
    /// `frame`.
    pub frame: BinFrame,
}

/// What one element says.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum Reading {
    /// Something at this range, metres.
    Obstacle(f64),
    /// Nothing up to the sensor's maximum range, metres.
    Free(f64),
    /// Closer than the sensor can measure (at or below `min_distance`).
    BlindZone,
    /// Unknown, or an element the sensor does not use.
    Unknown,
}

/// One element as a sector of the horizontal plane.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "json-schema", derive(schemars::JsonSchema))]
pub struct Sector {
    /// Centre bearing in the vehicle's body frame, counter-clockwise from the nose, radians.
    pub bearing_rad: f64,
    /// Angular width, radians.
    pub width_rad: f64,
    /// What it says.
    pub reading: Reading,
}

/// How many points an obstacle sector becomes, spread across its width, so a wide bin is not
/// one thin ray to the assist.
pub const POINTS_PER_SECTOR: usize = 3;

impl ObstacleDistance {
    /// The element width in degrees, signed (positive clockwise), or why there is none.
    pub fn increment(&self) -> Result<f64, String> {
        let inc =
            if self.increment_f_deg != 0.0 { f64::from(self.increment_f_deg) } else { f64::from(self.increment_deg) };
        if !inc.is_finite() || inc == 0.0 {
            return Err(format!(
                "OBSTACLE_DISTANCE: increment {inc} degrees (increment and increment_f are both zero)"
            ));
        }
        if inc.abs() > 90.0 {
            return Err(format!("OBSTACLE_DISTANCE: increment {inc} degrees is wider than 90"));
        }
        Ok(inc)
    }

    /// What element `cm` says.
    pub fn reading(&self, cm: u16) -> Reading {
        if cm == u16::MAX {
            Reading::Unknown
        } else if cm > self.max_distance_cm {
            Reading::Free(f64::from(self.max_distance_cm) / 100.0)
        } else if cm <= self.min_distance_cm {
            Reading::BlindZone
        } else {
            Reading::Obstacle(f64::from(cm) / 100.0)
        }
    }

    /// Every used element as a sector in the body frame, for a vehicle heading `yaw_rad` (ours:
    /// counter-clockwise from north, which is our world x). Elements past a full turn are not
    /// used; they, and unknown ones, are `Unknown`.
    pub fn sectors(&self, yaw_rad: f64) -> Result<Vec<Sector>, String> {
        let inc = self.increment()?;
        if self.max_distance_cm <= self.min_distance_cm {
            return Err(format!(
                "OBSTACLE_DISTANCE: max_distance {} cm is not above min_distance {} cm",
                self.max_distance_cm, self.min_distance_cm
            ));
        }
        let used = ((360.0 / inc.abs()).round() as usize).min(72);
        let reference = match self.frame {
            BinFrame::Body => 0.0,
            // North is our world x; in the body frame it lies at -yaw.
            BinFrame::North => -yaw_rad,
        };
        Ok(self
            .distances_cm
            .iter()
            .take(used)
            .enumerate()
            .map(|(i, &cm)| {
                let clockwise = f64::from(self.angle_offset_deg) + inc * i as f64;
                Sector {
                    bearing_rad: wrap_angle(reference - clockwise.to_radians()),
                    width_rad: inc.abs().to_radians(),
                    reading: self.reading(cm),
                }
            })
            .collect())
    }
}

/// The obstacle sectors as points in the body frame (x forward, y left, z up), at the sensor's
/// height, [`POINTS_PER_SECTOR`] across each sector's width.
pub fn body_points(sectors: &[Sector]) -> Vec<Vector3<f64>> {
    let mut points = Vec::new();
    for s in sectors {
        let Reading::Obstacle(range) = s.reading else { continue };
        for k in 0..POINTS_PER_SECTOR {
            let across = (k as f64 + 0.5) / POINTS_PER_SECTOR as f64 - 0.5;
            let bearing = s.bearing_rad + across * s.width_rad;
            points.push(Vector3::new(range * bearing.cos(), range * bearing.sin(), 0.0));
        }
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(frame: BinFrame) -> ObstacleDistance {
        ObstacleDistance {
            distances_cm: [u16::MAX; 72],
            min_distance_cm: 20,
            max_distance_cm: 1000,
            increment_deg: 5,
            increment_f_deg: 0.0,
            angle_offset_deg: 0.0,
            frame,
        }
    }

    #[test]
    fn readings_follow_the_messages_conventions() {
        let m = message(BinFrame::Body);
        assert_eq!(m.reading(u16::MAX), Reading::Unknown);
        assert_eq!(m.reading(1001), Reading::Free(10.0));
        assert_eq!(m.reading(20), Reading::BlindZone);
        assert_eq!(m.reading(250), Reading::Obstacle(2.5));
    }

    #[test]
    fn a_body_frame_wall_ahead_and_to_the_right_lands_there() {
        let mut m = message(BinFrame::Body);
        m.distances_cm[0] = 200; // dead ahead
        m.distances_cm[18] = 300; // 90 degrees clockwise: to the right
        let sectors = m.sectors(1.0).unwrap();
        assert_eq!(sectors.len(), 72);
        let points = body_points(&sectors);
        assert_eq!(points.len(), 2 * POINTS_PER_SECTOR);
        let ahead = points[POINTS_PER_SECTOR / 2];
        assert!((ahead - Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-9, "{ahead}");
        let right = points[POINTS_PER_SECTOR + POINTS_PER_SECTOR / 2];
        assert!((right - Vector3::new(0.0, -3.0, 0.0)).norm() < 1e-9, "{right}");
        // The three points of a sector span its width.
        assert!(points[0].y < 0.0 && points[2].y > 0.0);
    }

    #[test]
    fn north_aligned_bins_turn_with_the_vehicle_and_offsets_and_float_increments_apply() {
        let mut m = message(BinFrame::North);
        m.distances_cm[0] = 200; // north
                                 // Facing west (yaw +90 degrees, ours), north is on the vehicle's right.
        let sectors = m.sectors(std::f64::consts::FRAC_PI_2).unwrap();
        let p = body_points(&sectors)[POINTS_PER_SECTOR / 2];
        assert!((p - Vector3::new(0.0, -2.0, 0.0)).norm() < 1e-9, "{p}");
        // A 90-degree camera as 18 bins of 5 degrees starting 45 degrees left of the nose.
        let mut camera = message(BinFrame::Body);
        camera.angle_offset_deg = -45.0;
        camera.increment_f_deg = 2.5;
        camera.distances_cm[18] = 150; // -45 + 18 x 2.5 = 0: ahead
        let s = camera.sectors(0.0).unwrap();
        assert_eq!(s.len(), 72, "144 elements would make a turn; only 72 exist");
        assert!(s[18].bearing_rad.abs() < 1e-9 && s[18].reading == Reading::Obstacle(1.5));
        assert!((s[0].bearing_rad - 45f64.to_radians()).abs() < 1e-9, "element 0 is 45 degrees left");
    }

    #[test]
    fn bad_messages_are_refused_with_the_reason() {
        let mut m = message(BinFrame::Body);
        m.increment_deg = 0;
        assert!(m.sectors(0.0).unwrap_err().contains("both zero"));
        let mut m = message(BinFrame::Body);
        m.max_distance_cm = 10;
        assert!(m.sectors(0.0).unwrap_err().contains("not above min_distance"));
    }
}
