//! Statistics of a flight: the one percentile rule (nearest rank: the smallest sample with at
//! least a fraction `q` of the samples at or below it), over a sorted slice or over the control
//! loop's period histogram, which keeps p50 and p99 for a flight of any length at no cost.

/// The 1-based nearest rank of quantile `q` among `n` samples (at least 1).
pub fn rank(n: usize, q: f64) -> usize {
    ((n as f64 * q).ceil() as usize).clamp(1, n.max(1))
}

/// The `q` quantile of `sorted` (ascending) by nearest rank; NaN when empty.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[rank(sorted.len(), q) - 1]
}

/// The `q` quantile of samples in any order (sorted in a copy); 0 when there are none, for
/// reports that print numbers.
pub fn percentile_of(samples: &[f64], q: f64) -> f64 {
    let mut sorted = samples.to_vec();
    sorted.sort_by(f64::total_cmp);
    if sorted.is_empty() {
        0.0
    } else {
        percentile(&sorted, q)
    }
}

/// Mean and 99th percentile of a set of samples (sorted in place); zeros when empty.
pub fn mean_and_p99(samples: &mut [f64]) -> (f64, f64) {
    if samples.is_empty() {
        return (0.0, 0.0);
    }
    let mean = samples.iter().sum::<f64>() / samples.len() as f64;
    samples.sort_by(f64::total_cmp);
    (mean, percentile(samples, 0.99))
}

/// Width of one histogram bin.
const BIN_S: f64 = 1e-5;
/// Bins: up to 50 ms; longer periods land in the last one.
const BINS: usize = 5000;

/// The histogram.
#[derive(Debug, Clone)]
pub struct PeriodStats {
    bins: Vec<u32>,
    count: u64,
    max_s: f64,
    overruns: u64,
}

/// A summary for display and the exit report.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct PeriodSummary {
    /// Periods measured.
    pub cycles: u64,
    /// Median period, milliseconds.
    pub p50_ms: f64,
    /// 99th percentile, milliseconds.
    pub p99_ms: f64,
    /// Longest, milliseconds.
    pub max_ms: f64,
    /// Cycles that started late by more than a period.
    pub overruns: u64,
}

impl Default for PeriodStats {
    fn default() -> Self {
        Self { bins: vec![0; BINS], count: 0, max_s: 0.0, overruns: 0 }
    }
}

impl PeriodStats {
    /// Records one period.
    pub fn record(&mut self, period_s: f64) {
        let bin = ((period_s / BIN_S) as usize).min(BINS - 1);
        self.bins[bin] += 1;
        self.count += 1;
        self.max_s = self.max_s.max(period_s);
    }

    /// Counts a cycle that missed its slot.
    pub fn overrun(&mut self) {
        self.overruns += 1;
    }

    fn percentile_s(&self, q: f64) -> f64 {
        if self.count == 0 {
            return f64::NAN;
        }
        let rank = rank(self.count as usize, q) as u64;
        let mut seen = 0u64;
        for (i, n) in self.bins.iter().enumerate() {
            seen += u64::from(*n);
            if seen >= rank {
                return (i as f64 + 0.5) * BIN_S;
            }
        }
        self.max_s
    }

    /// p50, p99 and the rest.
    pub fn summary(&self) -> PeriodSummary {
        PeriodSummary {
            cycles: self.count,
            p50_ms: self.percentile_s(0.5) * 1e3,
            p99_ms: self.percentile_s(0.99) * 1e3,
            max_ms: self.max_s * 1e3,
            overruns: self.overruns,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p99_is_the_sample_below_which_99_percent_lie() {
        let mut v: Vec<f64> = (1..=200).map(f64::from).rev().collect();
        let (mean, p99) = mean_and_p99(&mut v);
        assert_eq!(mean, 100.5);
        assert_eq!(p99, 198.0);
        assert_eq!(percentile(&v, 0.5), 100.0);
        assert_eq!(percentile(&v, 0.0), 1.0, "the smallest");
        assert_eq!(mean_and_p99(&mut []), (0.0, 0.0));
        assert!(percentile(&[], 0.5).is_nan());
    }

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut s = PeriodStats::default();
        for i in 0..1000 {
            s.record(if i < 990 { 0.010 } else { 0.012 + i as f64 * 1e-6 });
        }
        let m = s.summary();
        assert_eq!(m.cycles, 1000);
        assert!((m.p50_ms - 10.005).abs() < 0.01, "{m:?}");
        assert!((m.p99_ms - 10.005).abs() < 0.01, "990 of 1000 at 10 ms: {m:?}");
        assert!((m.max_ms - 12.999).abs() < 1e-9);
        s.record(1.0);
        assert!((s.summary().max_ms - 1000.0).abs() < 1e-9, "long periods saturate the bins, not the max");
        assert!(PeriodStats::default().summary().p50_ms.is_nan());
    }
}
