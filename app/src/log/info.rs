//! `groundstation log info`: what a log holds: its span, topics and message counts, how often
//! and how long the assist intervened, the failsafe events, the smallest clearance, what the
//! recorder dropped, and what a log cut short lost.

use std::collections::BTreeMap;

use serde::Serialize;

use super::reader::Log;

/// Above this `intervention` a cycle counts as intervened.
pub const INTERVENING: f64 = 0.05;

/// The summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LogInfo {
    /// The file.
    pub path: String,
    /// First and last cycle, seconds.
    pub start_s: f64,
    /// Last cycle.
    pub end_s: f64,
    /// Span.
    pub duration_s: f64,
    /// Messages per topic.
    pub topics: BTreeMap<String, u64>,
    /// Cycles.
    pub cycles: usize,
    /// Cycles in which the assist changed the stick by more than 5 %.
    pub intervening_cycles: usize,
    /// Separate stretches of intervention.
    pub interventions: usize,
    /// Failsafe onsets: (time, `hover` or `land`).
    pub failsafes: Vec<(f64, String)>,
    /// The smallest gap from the vehicle's surface to a sensed point, and when.
    pub min_clearance_m: Option<f64>,
    /// When.
    pub min_clearance_at_s: Option<f64>,
    /// Clouds the recorder dropped (unknown for a log cut short).
    pub dropped_clouds: Option<u64>,
    /// Clouds are fetched through the index.
    pub indexed: bool,
    /// What a log cut short lost.
    pub lost: Option<String>,
}

fn intervening(c: &super::reader::LoggedCycle) -> bool {
    c.reference.assist_enabled && c.reference.intervention > INTERVENING
}

/// When each stretch of intervention began.
pub fn intervention_starts(log: &Log) -> Vec<f64> {
    let mut was = false;
    let mut starts = Vec::new();
    for c in &log.cycles {
        let now = intervening(c);
        if now && !was {
            starts.push(c.state.time_s);
        }
        was = now;
    }
    starts
}

/// When each failsafe began, and which (`hover` or `land`), leaving out the link's wait for
/// its first data.
pub fn failsafe_onsets(statuses: &[(f64, super::record::StatusJson)]) -> Vec<(f64, String)> {
    let none = link::Failsafe::None.label();
    let connecting = link::LinkState::Connecting.label();
    let mut onsets = Vec::new();
    let mut last = none;
    for (t, s) in statuses {
        if s.failsafe != last && s.failsafe != none && s.state != connecting {
            onsets.push((*t, s.failsafe.clone()));
        }
        last = &s.failsafe;
    }
    onsets
}

/// Summarises `log`.
pub fn info(log: &Log) -> LogInfo {
    let (start_s, end_s) = log.span_s();
    let intervening_cycles = log.cycles.iter().filter(|c| intervening(c)).count();
    let interventions = intervention_starts(log).len();
    let mut min: Option<(f64, f64)> = None;
    for c in &log.cycles {
        if let Some(d) = c.reference.nearest_m {
            if min.is_none_or(|(m, _)| d < m) {
                min = Some((d, c.state.time_s));
            }
        }
    }
    let failsafes = failsafe_onsets(&log.statuses);
    LogInfo {
        path: log.path.display().to_string(),
        start_s,
        end_s,
        duration_s: end_s - start_s,
        topics: log.counts.clone(),
        cycles: log.cycles.len(),
        intervening_cycles,
        interventions,
        failsafes,
        min_clearance_m: min.map(|m| m.0),
        min_clearance_at_s: min.map(|m| m.1),
        dropped_clouds: log.metadata.get("dropped_clouds").and_then(|v| v.parse().ok()),
        indexed: log.indexed(),
        lost: log.lost.clone(),
    }
}

/// The summary as text.
pub fn write_text(i: &LogInfo, out: &mut dyn std::io::Write) -> std::io::Result<()> {
    writeln!(out, "log            {}", i.path)?;
    writeln!(
        out,
        "span           {:.2} s to {:.2} s ({:.2} s), {} cycles",
        i.start_s, i.end_s, i.duration_s, i.cycles
    )?;
    writeln!(out, "topics")?;
    for (topic, n) in &i.topics {
        writeln!(out, "  {topic:<18} {n:>8}")?;
    }
    writeln!(
        out,
        "interventions  {} ({} cycles, {:.1} % of the flight)",
        i.interventions,
        i.intervening_cycles,
        100.0 * i.intervening_cycles as f64 / i.cycles.max(1) as f64
    )?;
    match (i.min_clearance_m, i.min_clearance_at_s) {
        (Some(d), Some(t)) => writeln!(out, "min clearance  {d:.3} m at {t:.2} s")?,
        _ => writeln!(out, "min clearance  nothing sensed")?,
    }
    let failsafes: Vec<String> = i.failsafes.iter().map(|(t, f)| format!("{f} at {t:.2} s")).collect();
    writeln!(out, "failsafes      {}", if failsafes.is_empty() { "none".into() } else { failsafes.join(", ") })?;
    match i.dropped_clouds {
        Some(n) => writeln!(out, "dropped clouds {n}")?,
        None => writeln!(out, "dropped clouds unknown (no recorder metadata)")?,
    }
    writeln!(out, "index          {}", if i.indexed { "yes" } else { "no (cut short: read linearly)" })?;
    if let Some(lost) = &i.lost {
        writeln!(out, "CUT SHORT      {lost}; everything before it is whole")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::record::StatusJson;

    #[test]
    fn failsafe_onsets_are_changes_into_a_failsafe_after_connecting() {
        let at = |t: f64, state: &str, failsafe: &str| {
            (t, StatusJson { state: state.into(), failsafe: failsafe.into(), ..Default::default() })
        };
        let statuses = [
            at(0.0, "connecting", "land"),
            at(0.1, "ready", "none"),
            at(0.2, "flying", "none"),
            at(0.3, "LOST", "hover"),
            at(0.4, "LOST", "hover"),
            at(2.1, "LOST", "land"),
            at(2.2, "flying", "none"),
            at(3.0, "LOST", "hover"),
        ];
        let onsets = failsafe_onsets(&statuses);
        assert_eq!(onsets, vec![(0.3, "hover".into()), (2.1, "land".into()), (3.0, "hover".into())]);
    }
}
