//! `groundstation log info`: what a log holds: its span, topics and message counts, how often
//! and how long the assist intervened, the failsafe events, the smallest clearance (the
//! simulator's true one when the log has it, else the nearest sensed point, and it says which),
//! the collisions, what the recorder dropped, and what a log cut short lost. Also the replay
//! timeline's markers, from the same onsets.

use std::collections::BTreeMap;

use serde::Serialize;

use link::{Failsafe, LinkState};

use super::reader::Log;
use crate::flight::record::StatusJson;

/// What a log's clearance figure measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClearanceSource {
    /// The simulator's distance to the nearest obstacle (the ground, which every take-off and
    /// landing touches, left out).
    True,
    /// The nearest sensed point (all a real vehicle's log knows).
    Sensed,
}

/// What a marker on the replay's timeline marks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MarkerKind {
    /// The assist began to intervene.
    Intervention,
    /// A failsafe fired.
    Failsafe,
}

/// A marker on the replay's timeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    /// Log time.
    pub time_s: f64,
    /// What.
    pub kind: MarkerKind,
}

/// The timeline's markers: where interventions began and failsafes fired, in time order.
pub fn markers(log: &Log) -> Vec<Marker> {
    let mut out: Vec<Marker> =
        intervention_starts(log).into_iter().map(|time_s| Marker { time_s, kind: MarkerKind::Intervention }).collect();
    out.extend(
        failsafe_onsets(&log.statuses).into_iter().map(|(time_s, _)| Marker { time_s, kind: MarkerKind::Failsafe }),
    );
    out.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    out
}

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
    pub failsafes: Vec<(f64, Failsafe)>,
    /// The smallest gap from the vehicle's surface to a surface (true) or a sensed point.
    pub min_clearance_m: Option<f64>,
    /// When.
    pub min_clearance_at_s: Option<f64>,
    /// Where the clearance comes from.
    pub clearance: ClearanceSource,
    /// Whether the vehicle collided (`None`: the log has no simulator truth to tell).
    pub collided: Option<bool>,
    /// When it first did.
    pub first_collision_s: Option<f64>,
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
pub fn failsafe_onsets(statuses: &[(f64, StatusJson)]) -> Vec<(f64, Failsafe)> {
    let mut onsets = Vec::new();
    let mut last = Failsafe::None;
    for (t, s) in statuses {
        let (failsafe, state) = (s.status.failsafe, s.status.state);
        if failsafe != last && failsafe != Failsafe::None && state != LinkState::Connecting {
            onsets.push((*t, failsafe));
        }
        last = failsafe;
    }
    onsets
}

/// Summarises `log`.
pub fn info(log: &Log) -> LogInfo {
    let (start_s, end_s) = log.span_s();
    let intervening_cycles = log.cycles.iter().filter(|c| intervening(c)).count();
    let interventions = intervention_starts(log).len();
    // The simulator's truth where the log has it; the nearest sensed point otherwise.
    let has_truth = log.cycles.iter().any(|c| c.reference.truth.is_some());
    let clearance = if has_truth { ClearanceSource::True } else { ClearanceSource::Sensed };
    let mut min: Option<(f64, f64)> = None;
    for c in &log.cycles {
        let d = match clearance {
            ClearanceSource::True => c.reference.truth.and_then(|t| t.obstacle_clearance_m),
            ClearanceSource::Sensed => c.reference.nearest_m,
        };
        if let Some(d) = d {
            if min.is_none_or(|(m, _)| d < m) {
                min = Some((d, c.state.time_s));
            }
        }
    }
    let first_collision_s = log.cycles.iter().rev().find_map(|c| c.reference.truth.and_then(|t| t.first_collision_s));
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
        clearance,
        collided: has_truth.then_some(first_collision_s.is_some()),
        first_collision_s,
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
    let source = match i.clearance {
        ClearanceSource::True => "to an obstacle, true, from the simulator",
        ClearanceSource::Sensed => "sensed: the nearest sensed point; the log has no true clearance",
    };
    match (i.min_clearance_m, i.min_clearance_at_s) {
        (Some(d), Some(t)) => writeln!(out, "min clearance  {d:.3} m at {t:.2} s ({source})")?,
        _ => writeln!(out, "min clearance  nothing sensed")?,
    }
    match (i.collided, i.first_collision_s) {
        (Some(true), Some(t)) => writeln!(out, "collided       yes, first at {t:.2} s")?,
        (Some(_), _) => writeln!(out, "collided       no")?,
        (None, _) => writeln!(out, "collided       unknown (a real vehicle's log has no true clearance)")?,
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
    use link::LinkStatus;

    #[test]
    fn failsafe_onsets_are_changes_into_a_failsafe_after_connecting() {
        use Failsafe::{Hover, Land, None as Clear};
        use LinkState::{Connecting, Flying, Lost, Ready};
        let at = |t: f64, state: LinkState, failsafe: Failsafe| {
            (t, StatusJson { link: "x".into(), status: LinkStatus { state, failsafe, ..LinkStatus::simulated() } })
        };
        let statuses = [
            at(0.0, Connecting, Land),
            at(0.1, Ready, Clear),
            at(0.2, Flying, Clear),
            at(0.3, Lost, Hover),
            at(0.4, Lost, Hover),
            at(2.1, Lost, Land),
            at(2.2, Flying, Clear),
            at(3.0, Lost, Hover),
        ];
        let onsets = failsafe_onsets(&statuses);
        assert_eq!(onsets, vec![(0.3, Hover), (2.1, Land), (3.0, Hover)]);
    }
}
