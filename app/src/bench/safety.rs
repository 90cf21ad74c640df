//! The safety benchmark: `flights` generated flights (`generate.rs`) under every requested mode,
//! in parallel over `jobs` threads, summarised per mode. Deterministic per seed: the flights
//! and the simulator are seeded; only the timing figures vary between runs.

use std::path::Path;

use anyhow::Context;

use assist::AssistMode;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;

use crate::bench::generate::{flight, FLIGHT_S};
use crate::bench::metrics::{measure, FlightMetrics};
use crate::flight::stats::percentile;
use crate::headless::{fly, RunOptions};

/// One mode's summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeSummary {
    /// The mode.
    pub mode: String,
    /// Flights flown.
    pub flights: usize,
    /// Flights with a collision.
    pub collisions: usize,
    /// Their share, percent.
    pub collision_percent: f64,
    /// 1st percentile of the flights' smallest clearance.
    pub clearance_p1_m: f64,
    /// Median of the flights' smallest clearance.
    pub clearance_p50_m: f64,
    /// Cycles inside the safety distance, all flights.
    pub cycles_inside_safety: u64,
    /// Flights that got more than 5 cm inside the safety distance.
    pub flights_deeper_than_5cm: usize,
    /// Mean progress along the stick.
    pub progress_mean: f64,
    /// The same over the flights without a collision (a vehicle that goes through a wall makes
    /// progress too).
    pub progress_safe_mean: f64,
    /// Mean free-space tracking error over flights that had free space.
    pub free_tracking_error_mps: f64,
    /// Mean time stuck per flight.
    pub stuck_mean_s: f64,
    /// Cycles, all flights, with nothing but the ground within the sensor range in which `V_ref`
    /// differed from `V_in`.
    pub free_reference_changed: u64,
    /// Such cycles in all, changed or not.
    pub free_cycles: u64,
    /// Median of the flights' peak jerk (outside the second after each stick step).
    pub peak_jerk_p50_mps3: f64,
    /// Mean assist step.
    pub assist_mean_us: f64,
    /// The worst flights by clearance (scene names, to replay).
    pub worst: Vec<(String, f64)>,
    /// Collisions by geometry kind (`corridor`, `poles`, ...).
    pub collisions_by_kind: std::collections::BTreeMap<String, usize>,
}

fn summarise(mode: AssistMode, flights: &[(String, FlightMetrics)]) -> ModeSummary {
    let n = flights.len().max(1) as f64;
    let mut clearances: Vec<f64> = flights.iter().map(|(_, m)| m.min_clearance_m).collect();
    clearances.sort_by(f64::total_cmp);
    let mut jerks: Vec<f64> = flights.iter().map(|(_, m)| m.peak_jerk_mps3).collect();
    jerks.sort_by(f64::total_cmp);
    let free: Vec<f64> = flights.iter().map(|(_, m)| m.free_tracking_error_mps).filter(|e| e.is_finite()).collect();
    let collisions = flights.iter().filter(|(_, m)| m.collided).count();
    let mut worst: Vec<(String, f64)> = flights.iter().map(|(name, m)| (name.clone(), m.min_clearance_m)).collect();
    worst.sort_by(|a, b| a.1.total_cmp(&b.1));
    worst.truncate(5);
    let mut collisions_by_kind = std::collections::BTreeMap::new();
    for (name, m) in flights.iter().filter(|(_, m)| m.collided) {
        // Names are `bench-SEED-INDEX-KIND-PILOT`; the kind is the part after the index.
        let kind = name.splitn(4, '-').nth(3).map_or(name.as_str(), |rest| rest);
        let kind = crate::bench::generate::kind_of(kind);
        *collisions_by_kind.entry(kind.to_owned()).or_insert(0) += usize::from(m.collided);
    }
    ModeSummary {
        mode: mode.name().into(),
        flights: flights.len(),
        collisions,
        collision_percent: 100.0 * collisions as f64 / n,
        clearance_p1_m: percentile(&clearances, 0.01),
        clearance_p50_m: percentile(&clearances, 0.5),
        cycles_inside_safety: flights.iter().map(|(_, m)| m.cycles_inside_safety).sum(),
        flights_deeper_than_5cm: flights.iter().filter(|(_, m)| m.deepest_inside_safety_m > 0.05).count(),
        progress_mean: flights.iter().map(|(_, m)| m.progress).sum::<f64>() / n,
        progress_safe_mean: {
            let safe: Vec<f64> = flights.iter().filter(|(_, m)| !m.collided).map(|(_, m)| m.progress).collect();
            if safe.is_empty() {
                f64::NAN
            } else {
                safe.iter().sum::<f64>() / safe.len() as f64
            }
        },
        free_tracking_error_mps: if free.is_empty() { f64::NAN } else { free.iter().sum::<f64>() / free.len() as f64 },
        stuck_mean_s: flights.iter().map(|(_, m)| m.stuck_s).sum::<f64>() / n,
        free_reference_changed: flights.iter().map(|(_, m)| m.free_reference_changed).sum(),
        free_cycles: flights.iter().map(|(_, m)| m.free_cycles).sum(),
        peak_jerk_p50_mps3: percentile(&jerks, 0.5),
        assist_mean_us: flights.iter().map(|(_, m)| m.assist_mean_us).sum::<f64>() / n,
        worst,
        collisions_by_kind,
    }
}

/// Flies `flights` generated flights under each of `modes` and summarises each mode.
pub fn run(flights: u64, seed: u64, modes: &[AssistMode], jobs: usize) -> anyhow::Result<Vec<ModeSummary>> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs.max(1)).build()?;
    let progress = ProgressBar::new(flights * modes.len() as u64);
    progress.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} flights {elapsed} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut summaries = Vec::new();
    for &mode in modes {
        let results: anyhow::Result<Vec<(String, FlightMetrics)>> = pool.install(|| {
            (0..flights)
                .into_par_iter()
                .map(|i| {
                    let (scene, _label) = flight(seed, i);
                    let path = Path::new(&scene.name);
                    let options = RunOptions { mode: Some(mode), ..Default::default() };
                    let flown = fly(&scene, path, &options, FLIGHT_S)?;
                    progress.inc(1);
                    let safety_m = scene.assist_config(path)?.safety_distance_m;
                    let m = measure(&flown, scene.vehicle.radius_m, safety_m, scene.sensor.range_m);
                    Ok((scene.name.clone(), m))
                })
                .collect()
        });
        summaries.push(summarise(mode, &results?));
    }
    progress.finish_and_clear();
    Ok(summaries)
}

/// Writes each mode's worst flights as scene files `DIR/NAME.toml`, to replay with
/// `groundstation sim` or keep as regression scenes. Returns the files written.
pub fn export_worst(summaries: &[ModeSummary], seed: u64, dir: &Path) -> anyhow::Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: creating the folder", dir.display()))?;
    let mut written = Vec::new();
    for (name, _) in summaries.iter().flat_map(|s| &s.worst) {
        // `bench-SEED-INDEX-...`: the index regenerates the flight.
        let index: u64 = name
            .split('-')
            .nth(2)
            .and_then(|i| i.parse().ok())
            .with_context(|| format!("{name}: not a benchmark flight name"))?;
        let (scene, _) = flight(seed, index);
        let path = dir.join(format!("{name}.toml"));
        if !written.contains(&path) {
            std::fs::write(&path, scene.to_toml()?)
                .with_context(|| format!("{}: writing the scene", path.display()))?;
            written.push(path);
        }
    }
    Ok(written)
}

/// The summaries as markdown: the main table, then each mode's collisions by geometry kind.
pub fn markdown(summaries: &[ModeSummary]) -> String {
    let mut out = String::from(
        "| mode | flights | collisions | % | clearance p1 | p50 | cycles inside d_s | >5 cm inside | progress | progress, no collision | open-space error | free cycles with V_ref != V_in | stuck | peak jerk p50 | step |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for s in summaries {
        out.push_str(&format!(
            "| {} | {} | {} | {:.2} | {:.3} m | {:.3} m | {} | {} | {:.2} | {:.2} | {:.3} m/s | {} / {} | {:.2} s | {:.1} m/s³ | {:.0} us |\n",
            s.mode,
            s.flights,
            s.collisions,
            s.collision_percent,
            s.clearance_p1_m,
            s.clearance_p50_m,
            s.cycles_inside_safety,
            s.flights_deeper_than_5cm,
            s.progress_mean,
            s.progress_safe_mean,
            s.free_tracking_error_mps,
            s.free_reference_changed,
            s.free_cycles,
            s.stuck_mean_s,
            s.peak_jerk_p50_mps3,
            s.assist_mean_us
        ));
    }
    let kinds = crate::bench::generate::KINDS;
    out.push_str(&format!(
        "\nCollisions by geometry kind:\n\n| mode | {} |\n|{}\n",
        kinds.join(" | "),
        " --- |".repeat(kinds.len() + 1)
    ));
    for s in summaries {
        let cells: Vec<String> =
            kinds.iter().map(|k| s.collisions_by_kind.get(*k).copied().unwrap_or(0).to_string()).collect();
        out.push_str(&format!("| {} | {} |\n", s.mode, cells.join(" | ")));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_benchmark_is_deterministic_and_separates_the_modes() {
        let modes = [AssistMode::None, AssistMode::SepfGuard];
        let a = run(12, 3, &modes, 2).unwrap();
        let b = run(12, 3, &modes, 1).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.collisions, y.collisions);
            assert_eq!(x.clearance_p50_m, y.clearance_p50_m);
            assert_eq!(x.worst, y.worst);
        }
        assert!(a[0].collisions > a[1].collisions, "the stick alone crashes more than the guarded assist");
        assert_eq!(a[0].free_reference_changed, 0, "mode none passes the stick through");
        let table = markdown(&a);
        assert_eq!(table.lines().count(), 4 + 5 + a.len(), "{table}");
        // The per-kind rows add up to each mode's collisions.
        for (s, line) in a.iter().zip(table.lines().skip(9)) {
            let sum: usize = line.split('|').skip(2).filter_map(|c| c.trim().parse::<usize>().ok()).sum();
            assert_eq!(sum, s.collisions, "{line}");
        }
    }
}
