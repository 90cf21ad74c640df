//! The orthonormal frame an SEPF is expressed in (`spec/sepf.md`, "One SEPF"): x along the
//! SEPF's direction, z as close to world-up as possible, `y = z x x`.

use nalgebra::{Matrix3, Vector3};

/// Rotation from the SEPF's local frame to the world-aligned frame, stored as its three axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SepfFrame {
    /// Local x in world axes: the SEPF's direction.
    pub x: Vector3<f64>,
    /// Local y in world axes.
    pub y: Vector3<f64>,
    /// Local z in world axes: world-up with the x part removed.
    pub z: Vector3<f64>,
}

impl SepfFrame {
    /// The frame for a direction; `direction` need not be unit but must be non-zero and finite.
    pub fn along(direction: &Vector3<f64>) -> Self {
        let x = direction.normalize();
        let up = Vector3::z();
        let mut z = up - x * x.dot(&up);
        if z.norm_squared() < 1e-12 {
            // Straight up or down: any horizontal axis keeps the frame right-handed.
            z = Vector3::x() - x * x.dot(&Vector3::x());
        }
        let z = z.normalize();
        let y = z.cross(&x);
        Self { x, y, z }
    }

    /// A vector in world axes expressed in the local frame.
    #[inline(always)]
    pub fn to_local(&self, v: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(self.x.dot(v), self.y.dot(v), self.z.dot(v))
    }

    /// The rotation `world_from_local` as a matrix whose columns are the local axes.
    pub fn world_from_local(&self) -> Matrix3<f64> {
        Matrix3::from_columns(&[self.x, self.y, self.z])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal_and_right_handed() {
        for d in [Vector3::new(1.0, 2.0, 0.5), Vector3::z(), -Vector3::z(), Vector3::new(0.0, -1.0, 0.0)] {
            let f = SepfFrame::along(&d);
            let m = f.world_from_local();
            assert!((m.transpose() * m - Matrix3::identity()).norm() < 1e-12);
            assert!((m.determinant() - 1.0).abs() < 1e-12);
            assert!((f.x - d.normalize()).norm() < 1e-12);
            assert!(f.z.z >= 0.0);
        }
    }

    #[test]
    fn horizontal_direction_keeps_z_up() {
        let f = SepfFrame::along(&Vector3::new(0.0, 3.0, 0.0));
        assert!((f.z - Vector3::z()).norm() < 1e-12);
        assert!((f.y - -Vector3::x()).norm() < 1e-12);
    }
}
