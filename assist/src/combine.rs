//! Combining many per-point vectors into one (section 3.3.2).
//!
//! `MaxMin` keeps, per axis, the largest positive and the most negative component and adds
//! them, so the tangential parts of a symmetric cloud cancel while the normal part keeps the
//! strongest point's magnitude. `Sum` and `Mean` are the two alternatives the thesis rejects,
//! kept for comparison.

use nalgebra::Vector3;

use crate::Combine;

/// Accumulates vectors under one [`Combine`] rule.
#[derive(Debug, Clone, Copy)]
pub struct Combiner {
    rule: Combine,
    max_positive: Vector3<f64>,
    min_negative: Vector3<f64>,
    sum: Vector3<f64>,
    count: usize,
}

impl Combiner {
    /// An empty accumulator.
    pub fn new(rule: Combine) -> Self {
        Self { rule, max_positive: Vector3::zeros(), min_negative: Vector3::zeros(), sum: Vector3::zeros(), count: 0 }
    }

    /// Adds one vector.
    #[inline(always)]
    pub fn add(&mut self, v: &Vector3<f64>) {
        match self.rule {
            Combine::MaxMin => {
                // Per component by hand: nalgebra's generic `sup`/`inf` cost several times more.
                let (hi, lo) = (&mut self.max_positive, &mut self.min_negative);
                hi.x = if v.x > hi.x { v.x } else { hi.x };
                hi.y = if v.y > hi.y { v.y } else { hi.y };
                hi.z = if v.z > hi.z { v.z } else { hi.z };
                lo.x = if v.x < lo.x { v.x } else { lo.x };
                lo.y = if v.y < lo.y { v.y } else { lo.y };
                lo.z = if v.z < lo.z { v.z } else { lo.z };
            }
            Combine::Sum | Combine::Mean => self.sum += v,
        }
        self.count += 1;
    }

    /// How many vectors were added.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The combined vector; zero when nothing was added.
    pub fn finish(&self) -> Vector3<f64> {
        match self.rule {
            Combine::MaxMin => self.max_positive + self.min_negative,
            Combine::Sum => self.sum,
            Combine::Mean if self.count > 0 => self.sum / self.count as f64,
            Combine::Mean => Vector3::zeros(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn combine(rule: Combine, vs: &[Vector3<f64>]) -> Vector3<f64> {
        let mut c = Combiner::new(rule);
        vs.iter().for_each(|v| c.add(v));
        c.finish()
    }

    #[test]
    fn max_min_takes_extremes_per_axis() {
        let vs = [Vector3::new(1.0, 2.0, -1.0), Vector3::new(3.0, -2.0, -0.5), Vector3::new(-0.5, 1.0, 0.0)];
        assert_eq!(combine(Combine::MaxMin, &vs), Vector3::new(3.0 - 0.5, 2.0 - 2.0, -1.0));
        assert_eq!(combine(Combine::Sum, &vs), Vector3::new(3.5, 1.0, -1.5));
        assert_eq!(combine(Combine::Mean, &vs), Vector3::new(3.5, 1.0, -1.5) / 3.0);
    }

    #[test]
    fn empty_is_zero() {
        for rule in [Combine::MaxMin, Combine::Sum, Combine::Mean] {
            assert_eq!(combine(rule, &[]), Vector3::zeros());
        }
    }
}
