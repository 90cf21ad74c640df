//! Stick shaping: a radial deadzone, then expo, applied to a stick's two axes together so the
//! direction of a push is kept and diagonals are not boxed in.
//!
//! With `r = |(x, y)|` (clamped to 1): inside the deadzone the stick reads zero; beyond it the
//! remaining travel is rescaled to `[0, 1]` (`(r - d) / (1 - d)`), so the output starts from
//! zero at the deadzone's edge instead of jumping, and then the expo curve
//! `e r^3 + (1 - e) r` softens the centre while keeping full deflection at full deflection.

use serde::{Deserialize, Serialize};

/// Deadzone and expo of one stick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StickShape {
    /// Radial deadzone as a fraction of full deflection, `[0, 0.9]`.
    pub deadzone: f32,
    /// Expo, `[0, 1]`: 0 is linear, 1 is cubic.
    pub expo: f32,
}

impl Default for StickShape {
    fn default() -> Self {
        Self { deadzone: 0.12, expo: 0.3 }
    }
}

impl StickShape {
    /// Clamps the parameters into their ranges.
    pub fn clamped(self) -> Self {
        Self { deadzone: self.deadzone.clamp(0.0, 0.9), expo: self.expo.clamp(0.0, 1.0) }
    }

    /// Whether a raw stick position is inside the deadzone (used for the re-centre rule).
    pub fn is_centred(&self, x: f32, y: f32) -> bool {
        let r = (x * x + y * y).sqrt();
        !r.is_finite() || r <= self.clamped().deadzone
    }

    /// The shaped stick for a raw position; non-finite input reads as centred.
    pub fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        let s = self.clamped();
        let r = (x * x + y * y).sqrt();
        if !r.is_finite() || r <= s.deadzone {
            return (0.0, 0.0);
        }
        let travel = ((r.min(1.0) - s.deadzone) / (1.0 - s.deadzone)).clamp(0.0, 1.0);
        let shaped = s.expo * travel.powi(3) + (1.0 - s.expo) * travel;
        (x / r * shaped, y / r * shaped)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_the_deadzone_is_zero_and_its_edge_is_continuous() {
        let s = StickShape { deadzone: 0.2, expo: 0.0 };
        assert_eq!(s.apply(0.1, 0.1), (0.0, 0.0));
        let (x, _) = s.apply(0.2001, 0.0);
        assert!(x > 0.0 && x < 0.001, "{x}");
        assert_eq!(s.apply(f32::NAN, 0.0), (0.0, 0.0));
    }

    #[test]
    fn full_deflection_stays_full_and_direction_is_kept() {
        for expo in [0.0, 0.5, 1.0] {
            let s = StickShape { deadzone: 0.1, expo };
            let (x, y) = s.apply(0.6, 0.8);
            assert!(((x * x + y * y).sqrt() - 1.0).abs() < 1e-6, "expo {expo}");
            assert!((y / x - 0.8 / 0.6).abs() < 1e-5);
            // Beyond the unit circle (square gates) clamps to full.
            let (x, y) = s.apply(1.0, 1.0);
            assert!(((x * x + y * y).sqrt() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn expo_softens_the_centre_monotonically() {
        let linear = StickShape { deadzone: 0.0, expo: 0.0 };
        let soft = StickShape { deadzone: 0.0, expo: 0.6 };
        assert!(soft.apply(0.3, 0.0).0 < linear.apply(0.3, 0.0).0);
        let mut last = 0.0;
        for i in 0..=100 {
            let v = soft.apply(i as f32 / 100.0, 0.0).0;
            assert!(v >= last, "monotone");
            last = v;
        }
    }
}
