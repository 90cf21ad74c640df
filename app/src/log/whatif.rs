//! What-if: the flight cycle re-run over a log's inputs and point clouds with changed settings.
//! Each cycle goes through the same [`FlightCycle`] the live loop flew: the clouds are received
//! in the cycles that received them (held in the world and remembered again), and
//! each logged cycle's state and pilot demand (phase, `V_in`, assist on or off) is decided
//! again. With no change the logged reference comes back (to float32 point rounding); with
//! one, the cycles that differ and by how much.
//!
//! The settings start from the log's `/assist/config` (at each change); `KEY=VALUE` overrides
//! use the `[assist]` keys of a scene file, e.g. `safety_distance_m=0.5` or `mode=sepf`.

use anyhow::bail;
use assist::AssistConfig;
use nalgebra::Vector3;
use serde::Serialize;

use super::reader::{Log, LoggedCycle};
use crate::flight::record::{vector, ConfigJson};
use crate::flight::{settings, FlightCycle, PilotDemand};

/// Differences under this (m/s, or angle units) count as equal: float32 points.
pub const SAME: f64 = 1e-3;

/// One cycle of a what-if.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WhatIfCycle {
    /// Log time.
    pub time_s: f64,
    /// The assist's output logged (`V_ref`, or `A_ref` in angle mode).
    pub logged: Vector3<f64>,
    /// The assist's output now.
    pub rerun: Vector3<f64>,
    /// The velocity logged as sent (`V_ref`, or its equivalent in angle mode).
    pub logged_v_ref: Vector3<f64>,
    /// The velocity the cycle sends now.
    pub rerun_v_ref: Vector3<f64>,
}

/// The summary `replay --what-if --json` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WhatIfReport {
    /// The overrides applied.
    pub overrides: Vec<String>,
    /// Cycles re-run.
    pub cycles: usize,
    /// Cycles whose reference differs by more than [`SAME`].
    pub differing_cycles: usize,
    /// The largest difference.
    pub max_difference: f64,
    /// When it happened.
    pub max_difference_at_s: Option<f64>,
}

/// `config` with `overrides` applied; an unknown key or a bad value is an error naming it.
pub fn apply(config: &AssistConfig, overrides: &[(String, String)]) -> anyhow::Result<AssistConfig> {
    let values = overrides.iter().map(|(key, value)| {
        // A TOML value if it parses as one (numbers, booleans), else a string (`mode=sepf`).
        let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.clone()));
        (key.clone(), parsed)
    });
    settings::with_all(config, values).map_err(|e| anyhow::anyhow!("--what-if {e:#}"))
}

/// A flight cycle with the logged settings and the overrides.
pub fn cycle_for(settings: &ConfigJson, overrides: &[(String, String)]) -> anyhow::Result<FlightCycle> {
    let config = apply(&settings.config, overrides)?;
    let radius_m = config.vehicle_radius_m;
    Ok(FlightCycle::new(config, radius_m, settings.angle)?)
}

/// Re-runs the flight cycle over `log` with `overrides`; returns every cycle and the summary.
pub fn run(log: &Log, overrides: &[(String, String)]) -> anyhow::Result<(Vec<WhatIfCycle>, WhatIfReport)> {
    let Some((_, first)) = log.configs.first() else {
        bail!("{}: the log has no /assist/config to start from", log.path.display());
    };
    let mut rerun = Rerun { cycle: cycle_for(first, overrides)?, next_config: 1, next_cycle: 0 };
    let mut out = Vec::with_capacity(log.cycles.len());
    // Cycles before each cloud see the cloud before it; the cloud received in a cycle is in
    // that cycle's view (it was logged in the same cycle, just before it).
    log.for_each_scan(|t, scan| {
        rerun.until(log, overrides, |c| c.state.time_s < t, &mut out)?;
        rerun.cycle.receive(&scan);
        Ok(())
    })?;
    rerun.until(log, overrides, |_| true, &mut out)?;
    let report = summarise(&out, overrides);
    Ok((out, report))
}

/// The re-run's state between clouds.
struct Rerun {
    cycle: FlightCycle,
    next_config: usize,
    next_cycle: usize,
}

impl Rerun {
    /// Re-runs the cycles from the next one while `before` holds.
    fn until(
        &mut self,
        log: &Log,
        overrides: &[(String, String)],
        before: impl Fn(&LoggedCycle) -> bool,
        out: &mut Vec<WhatIfCycle>,
    ) -> anyhow::Result<()> {
        while let Some(c) = log.cycles.get(self.next_cycle).filter(|c| before(c)) {
            let t = c.state.time_s;
            while let Some((_, settings)) = log.configs.get(self.next_config).filter(|(at, _)| *at <= t) {
                self.cycle.reconfigure(apply(&settings.config, overrides)?)?;
                self.next_config += 1;
            }
            let decided =
                self.cycle.decide(&c.state, c.reference.ranges(), &PilotDemand::logged(&c.input, &c.reference));
            out.push(WhatIfCycle {
                time_s: t,
                logged: vector(&c.reference.assist_out),
                rerun: decided.output.reference,
                logged_v_ref: vector(&c.reference.v_ref),
                rerun_v_ref: decided.reference_mps,
            });
            self.next_cycle += 1;
        }
        Ok(())
    }
}

fn summarise(cycles: &[WhatIfCycle], overrides: &[(String, String)]) -> WhatIfReport {
    let mut report = WhatIfReport {
        overrides: overrides.iter().map(|(k, v)| format!("{k}={v}")).collect(),
        cycles: cycles.len(),
        differing_cycles: 0,
        max_difference: 0.0,
        max_difference_at_s: None,
    };
    for c in cycles {
        let d = (c.rerun - c.logged).norm();
        if d > SAME {
            report.differing_cycles += 1;
        }
        if d > report.max_difference {
            report.max_difference = d;
            report.max_difference_at_s = Some(c.time_s);
        }
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_apply_and_refuse_what_they_cannot() {
        let base = AssistConfig::default();
        let changed =
            apply(&base, &[("safety_distance_m".into(), "0.5".into()), ("mode".into(), "sepf".into())]).unwrap();
        assert_eq!(changed.safety_distance_m, 0.5);
        assert_eq!(changed.mode, assist::AssistMode::Sepf);
        let e = apply(&base, &[("no_such_key".into(), "1".into())]).unwrap_err().to_string();
        assert!(e.contains("no_such_key: no such assist setting"), "{e}");
        let e = apply(&base, &[("safety_distance_m".into(), "-1".into())]).unwrap_err().to_string();
        assert!(e.contains("safety_distance_m"), "{e}");
    }
}
