//! Where an assist step looks: the boxes around its SEPFs' outer shells, the braking guard's
//! path tubes and the ball around the vehicle. A point outside all of them changes nothing:
//! the SEPF ignores points outside its outer shells, and the guard counts only points on a path
//! or inside the stop distance (`brake.rs`). The hazard memory hands out only its chunks that
//! meet the region ([`crate::HazardMemory::points_into`]); [`crate::step_on_memory`] checks
//! after the step that the region covered what the step read, and widens it and steps again if
//! not, so culling never changes the answer.

use nalgebra::{Matrix3, Vector3};
use smallvec::SmallVec;

use crate::{Shell, ShellRole};

/// The box around one SEPF's outer shell, in its local frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ShellBox {
    world_from_local: Matrix3<f64>,
    back_m: f64,
    front_m: f64,
    width_m: f64,
    height_m: f64,
}

/// A path from the vehicle: a unit direction and the tube's radius.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tube {
    direction: Vector3<f64>,
    radius_m: f64,
}

/// A set of places around the vehicle (offsets from it, world axes).
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    everything: bool,
    range_m: f64,
    ball_m: f64,
    /// Inline up to a step's own and a widened pass's, so a cycle's regions allocate nothing.
    shells: SmallVec<[ShellBox; 4]>,
    tubes: SmallVec<[Tube; 2 * crate::brake::MAX_PATHS + 4]>,
}

impl Region {
    /// Everywhere: no culling.
    pub fn everything() -> Self {
        Self { everything: true, range_m: f64::INFINITY, ball_m: 0.0, shells: SmallVec::new(), tubes: SmallVec::new() }
    }

    /// The ball of radius `ball_m` around the vehicle; tubes reach `range_m` (no point lies
    /// farther).
    pub fn ball(ball_m: f64, range_m: f64) -> Self {
        Self { everything: false, range_m, ball_m, shells: SmallVec::new(), tubes: SmallVec::new() }
    }

    /// Whether this is everywhere.
    pub fn is_everything(&self) -> bool {
        self.everything
    }

    /// Adds the box around a static SEPF's outer shell (moving SEPFs read only moving points,
    /// which are never culled).
    pub fn add_shell(&mut self, shell: &Shell) {
        if matches!(shell.role, ShellRole::Moving(_)) {
            return;
        }
        let s = &shell.shape;
        self.shells.push(ShellBox {
            world_from_local: shell.world_from_local,
            back_m: s.outer_back.a_m,
            front_m: s.outer_front.a_m,
            width_m: s.outer_front.b_m.max(s.outer_back.b_m),
            height_m: s.outer_front.c_m.max(s.outer_back.c_m),
        });
    }

    /// Adds the tube of `radius_m` ahead of the vehicle along `direction` (ignored when zero or
    /// not finite).
    pub fn add_tube(&mut self, direction: &Vector3<f64>, radius_m: f64) {
        let n = direction.norm();
        if n > 1e-9 && n.is_finite() {
            self.tubes.push(Tube { direction: direction / n, radius_m });
        }
    }

    /// Whether the ball at `centre` (offset from the vehicle) of `radius_m` may meet the region.
    pub fn meets_ball(&self, centre: &Vector3<f64>, radius_m: f64) -> bool {
        if self.everything {
            return true;
        }
        let d2 = centre.norm_squared();
        let reach = self.ball_m + radius_m;
        if d2 < reach * reach {
            return true;
        }
        for t in &self.tubes {
            let along = centre.dot(&t.direction);
            let r = t.radius_m + radius_m;
            if along > -radius_m && d2 - along * along < r * r {
                return true;
            }
        }
        self.shells.iter().any(|s| {
            let local = s.world_from_local.tr_mul(centre);
            local.x > -s.back_m - radius_m
                && local.x < s.front_m + radius_m
                && local.y.abs() < s.width_m + radius_m
                && local.z.abs() < s.height_m + radius_m
        })
    }

    /// Whether every place in `other` is in this region.
    pub fn covers(&self, other: &Region) -> bool {
        if self.everything {
            return true;
        }
        if other.everything || other.ball_m > self.ball_m {
            return false;
        }
        let shells = other.shells.iter().all(|o| {
            self.shells.iter().any(|s| {
                (s.world_from_local - o.world_from_local).abs().max() < 1e-12
                    && s.back_m >= o.back_m - 1e-12
                    && s.front_m >= o.front_m - 1e-12
                    && s.width_m >= o.width_m - 1e-12
                    && s.height_m >= o.height_m - 1e-12
            })
        });
        // A tube holds another whose direction is within the angle its extra radius allows
        // over the range (or which lies within the ball).
        let range = self.range_m.max(other.range_m);
        let tubes = other.tubes.iter().all(|o| {
            o.radius_m + range <= self.ball_m
                || self.tubes.iter().any(|s| {
                    let cos = s.direction.dot(&o.direction);
                    let sin = (1.0 - cos * cos).max(0.0).sqrt();
                    cos > 0.0 && range * sin + o.radius_m <= s.radius_m + 1e-6
                })
        });
        shells && tubes
    }

    /// Adds the tubes of `other`, `slack_m` wider (its shells and ball are left out: a step's
    /// own come from its input).
    pub fn add_tubes_of(&mut self, other: &Region, slack_m: f64) {
        self.everything |= other.everything;
        self.tubes.extend(other.tubes.iter().map(|t| Tube { radius_m: t.radius_m + slack_m, ..*t }));
    }

    /// Adds every place of `other`.
    pub fn extend(&mut self, other: &Region) {
        self.everything |= other.everything;
        self.ball_m = self.ball_m.max(other.ball_m);
        self.range_m = self.range_m.max(other.range_m);
        self.shells.extend_from_slice(&other.shells);
        self.tubes.extend_from_slice(&other.tubes);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AssistConfig, SepfFrame, SepfShape};

    #[test]
    fn balls_meet_tubes_shells_and_the_ball() {
        let mut r = Region::ball(0.75, 5.0);
        assert!(r.meets_ball(&Vector3::new(0.5, 0.0, 0.0), 0.1));
        assert!(!r.meets_ball(&Vector3::new(3.0, 0.0, 0.0), 0.1));
        r.add_tube(&Vector3::new(2.0, 0.0, 0.0), 0.75);
        assert!(r.meets_ball(&Vector3::new(3.0, 0.5, 0.0), 0.1), "in the tube");
        assert!(!r.meets_ball(&Vector3::new(-3.0, 0.0, 0.0), 0.1), "behind it");
        assert!(!r.meets_ball(&Vector3::new(3.0, 0.0, -1.5), 0.1), "the ground below level flight");
        let shape = SepfShape::static_case(&AssistConfig::default(), 1.0, true);
        let frame = SepfFrame::along(&Vector3::y());
        r.add_shell(&Shell { role: ShellRole::Command, world_from_local: frame.world_from_local(), shape });
        assert!(r.meets_ball(&Vector3::new(1.2, 4.0, 0.0), 0.1), "inside the shell's box");
        assert!(!r.meets_ball(&Vector3::new(1.8, 4.0, 0.0), 0.1), "beside it");
    }

    #[test]
    fn coverage_allows_small_turns_of_a_fatter_tube() {
        let mut wide = Region::ball(0.75, 5.0);
        wide.add_tube(&Vector3::x(), 1.0);
        let mut narrow = Region::ball(0.75, 5.0);
        narrow.add_tube(&Vector3::new(1.0, 0.04, 0.0), 0.75);
        assert!(wide.covers(&narrow), "0.04 rad over 5 m is 0.2 m, within the extra 0.25 m");
        let mut turned = Region::ball(0.75, 5.0);
        turned.add_tube(&Vector3::new(1.0, 0.2, 0.0), 0.75);
        assert!(!wide.covers(&turned));
        assert!(!wide.covers(&Region::everything()));
        wide.extend(&turned);
        assert!(wide.covers(&turned));
    }
}
