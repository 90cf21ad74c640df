//! The safety benchmark: `flights` generated flights (`generate.rs`) under every requested
//! setting (a mode and any parameter overrides), in parallel over `jobs` threads, summarised per
//! setting. Deterministic per seed: the flights and the simulator are seeded; only the timing
//! figures vary between runs.
//!
//! A run may be split into shards (`Shard`: flight `i` belongs to shard `i mod N + 1`), each
//! flown anywhere and written as a [`Part`] with every flight's numbers; [`merge`] joins the
//! parts of one run and [`summarise`] gives exactly the summary one unsharded run gives (the
//! timing column aside), because every figure is computed from the per-flight numbers in flight
//! order.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{bail, Context};

use assist::AssistMode;
use indicatif::{ProgressBar, ProgressStyle};
use link::Scene;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::bench::generate::{flight, SensorClass, FLIGHT_S};
use crate::bench::metrics::{measure, Braking, FirstContact, FlightMetrics, Surface};
use crate::flight::stats::percentile;
use crate::headless::{fly, RunOptions, SeenSurfaces};

/// A mode, the assist parameters it flies with beyond the scene's (`[assist]` keys), the sensor
/// class and whether the hazard memory is on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Setting {
    /// The mode.
    pub mode: AssistMode,
    /// `[assist]` keys and values set on every flight.
    #[serde(default)]
    pub overrides: BTreeMap<String, f64>,
    /// The sensor every flight carries.
    #[serde(default)]
    pub sensor: SensorClass,
    /// Fly on the hazard memory (off: the latest scan only, the thesis's way).
    #[serde(default = "switched_on")]
    pub memory: bool,
    /// Keep a floor at the downward rangefinder's reading (`ground_floor`; off: the ground is
    /// only what the obstacle sensor sees of it). Part files written before the floor existed
    /// flew without it, so its absence reads as off.
    #[serde(default)]
    pub ground_floor: bool,
    /// The vehicle carries a 6 m upward rangefinder ([`UPWARD_RANGEFINDER_M`]), which the
    /// guards keep a ceiling at (`overhead_ceiling`); off, none, as before it existed.
    #[serde(default)]
    pub upward_rangefinder: bool,
}

/// The range of the upward rangefinder a flight with [`Setting::upward_rangefinder`] carries,
/// the downward one's.
pub const UPWARD_RANGEFINDER_M: f64 = 6.0;

fn switched_on() -> bool {
    true
}

impl Setting {
    /// A mode with the defaults: the interleaved lidar, the memory on.
    pub fn of(mode: AssistMode) -> Self {
        Self {
            mode,
            overrides: BTreeMap::new(),
            sensor: SensorClass::default(),
            memory: true,
            ground_floor: true,
            upward_rangefinder: false,
        }
    }

    /// Changes a generated flight's scene as this setting flies it (all but the mode, which
    /// the run's options set): the `[assist]` overrides, the memory, the floor, the upward
    /// rangefinder.
    pub fn apply(&self, scene: &mut Scene) {
        for (key, value) in &self.overrides {
            scene.assist.0.insert(key.clone(), toml::Value::Float(*value));
        }
        if !self.memory {
            scene.assist.0.insert("hazard_memory".into(), toml::Value::Boolean(false));
        }
        if !self.ground_floor {
            scene.assist.0.insert("ground_floor".into(), toml::Value::Boolean(false));
        }
        if self.upward_rangefinder {
            scene.vehicle.upward_rangefinder_m = UPWARD_RANGEFINDER_M;
        }
    }

    /// What [`Setting::apply`] changes, for a file name: empty for the defaults, else each
    /// change after a `-` (`-latest-scan`, `-no-floor`, `-upward-rangefinder`, `-KEY-VALUE`).
    fn scene_suffix(&self) -> String {
        let mut suffix = String::new();
        for (key, value) in &self.overrides {
            suffix.push_str(&format!("-{key}-{value}"));
        }
        for (changed, name) in [
            (!self.memory, "latest-scan"),
            (!self.ground_floor, "no-floor"),
            (self.upward_rangefinder, "upward-rangefinder"),
        ] {
            if changed {
                suffix.push('-');
                suffix.push_str(name);
            }
        }
        suffix
    }

    /// `mode` or `mode key=value ...`, then ` latest-scan` without the memory, as tables show it.
    pub fn label(&self) -> String {
        let mut label = self.mode.name().to_owned();
        for (key, value) in &self.overrides {
            label.push_str(&format!(" {key}={value}"));
        }
        if !self.memory {
            label.push_str(" latest-scan");
        }
        if !self.ground_floor {
            label.push_str(" no-floor");
        }
        if self.upward_rangefinder {
            label.push_str(" upward-rangefinder");
        }
        label
    }
}

/// The `index`-th of `count` disjoint slices of a run's flights (1-based, `K/N` on the command
/// line).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which slice, 1 to `count`.
    pub index: u64,
    /// Slices in all.
    pub count: u64,
}

impl Shard {
    /// The whole run.
    pub const ALL: Self = Self { index: 1, count: 1 };

    /// Whether flight `i` belongs to this slice.
    pub fn contains(&self, i: u64) -> bool {
        i % self.count == self.index - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (k, n) = text.split_once('/').ok_or_else(|| format!("`{text}` is not K/N (for example 2/8)"))?;
        let index: u64 = k.trim().parse().map_err(|_| format!("`{k}` in `{text}` is not a whole number"))?;
        let count: u64 = n.trim().parse().map_err(|_| format!("`{n}` in `{text}` is not a whole number"))?;
        if count == 0 || index == 0 || index > count {
            return Err(format!("`{text}`: K must lie in 1..=N and N must be at least 1"));
        }
        Ok(Self { index, count })
    }
}

/// One flight's numbers, with its index in the run and its scene's name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightResult {
    /// Index in the run (regenerates the flight with the seed).
    pub index: u64,
    /// `bench-SEED-INDEX-KIND-PILOT`.
    pub name: String,
    /// What it did.
    pub metrics: FlightMetrics,
}

/// One setting's flights in a part, in flight order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SettingFlights {
    /// The setting.
    pub setting: Setting,
    /// Its flights.
    pub flights: Vec<FlightResult>,
}

/// What one shard flew: the run it belongs to and every flight's numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// Generator seed.
    pub seed: u64,
    /// Flights per setting in the whole run.
    pub flights: u64,
    /// Which slice this is.
    pub shard: Shard,
    /// Per setting.
    pub settings: Vec<SettingFlights>,
}

/// One mode's summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeSummary {
    /// The mode and its parameters beyond the defaults.
    #[serde(flatten)]
    pub setting: Setting,
    /// Flights flown.
    pub flights: usize,
    /// Flights with a collision.
    pub collisions: usize,
    /// Their share, percent.
    pub collision_percent: f64,
    /// Collisions with a surface the sensor had returned nearer the point touched than `d_s`
    /// early enough to stop for ([`FirstContact::in_time`]): the assist's to prevent.
    pub collisions_seen_in_time: usize,
    /// Collisions with a surface the sensor returned there too late to stop for (a thin pole
    /// between rays until close).
    pub collisions_seen_late: usize,
    /// Collisions with a surface the sensor had not returned there: outside its field of
    /// view, or between its rays.
    pub collisions_unseen: usize,
    /// Collisions whose first contact was the ground (seen or not).
    pub collisions_ground: usize,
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
    pub progress_safe_mean: Option<f64>,
    /// Mean free-space tracking error over flights that had free space.
    pub free_tracking_error_mps: Option<f64>,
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

fn summarise_setting(setting: &Setting, results: &[FlightResult]) -> ModeSummary {
    let flights: Vec<(&str, &FlightMetrics)> = results.iter().map(|r| (r.name.as_str(), &r.metrics)).collect();
    let n = flights.len().max(1) as f64;
    let mut clearances: Vec<f64> = flights.iter().map(|(_, m)| m.min_clearance_m).collect();
    clearances.sort_by(f64::total_cmp);
    let mut jerks: Vec<f64> = flights.iter().map(|(_, m)| m.peak_jerk_mps3).collect();
    jerks.sort_by(f64::total_cmp);
    let free: Vec<f64> = flights.iter().filter_map(|(_, m)| m.free_tracking_error_mps).collect();
    let collisions = flights.iter().filter(|(_, m)| m.collided).count();
    let contacts: Vec<FirstContact> = flights.iter().filter_map(|(_, m)| m.first_contact).collect();
    let mut worst: Vec<(String, f64)> =
        flights.iter().map(|(name, m)| ((*name).to_owned(), m.min_clearance_m)).collect();
    worst.sort_by(|a, b| a.1.total_cmp(&b.1));
    worst.truncate(5);
    let mut collisions_by_kind = std::collections::BTreeMap::new();
    for (name, m) in flights.iter().filter(|(_, m)| m.collided) {
        // Names are `bench-SEED-INDEX-KIND-PILOT`; the kind is the part after the index.
        let kind = name.splitn(4, '-').nth(3).unwrap_or(name);
        let kind = crate::bench::generate::kind_of(kind);
        *collisions_by_kind.entry(kind.to_owned()).or_insert(0) += usize::from(m.collided);
    }
    ModeSummary {
        setting: setting.clone(),
        flights: flights.len(),
        collisions,
        collision_percent: 100.0 * collisions as f64 / n,
        collisions_seen_in_time: contacts.iter().filter(|c| c.seen && c.in_time).count(),
        collisions_seen_late: contacts.iter().filter(|c| c.seen && !c.in_time).count(),
        collisions_unseen: contacts.iter().filter(|c| !c.seen).count(),
        collisions_ground: contacts.iter().filter(|c| c.surface == Surface::Ground).count(),
        clearance_p1_m: percentile(&clearances, 0.01),
        clearance_p50_m: percentile(&clearances, 0.5),
        cycles_inside_safety: flights.iter().map(|(_, m)| m.cycles_inside_safety).sum(),
        flights_deeper_than_5cm: flights.iter().filter(|(_, m)| m.deepest_inside_safety_m > 0.05).count(),
        progress_mean: flights.iter().map(|(_, m)| m.progress).sum::<f64>() / n,
        progress_safe_mean: {
            let safe: Vec<f64> = flights.iter().filter(|(_, m)| !m.collided).map(|(_, m)| m.progress).collect();
            (!safe.is_empty()).then(|| safe.iter().sum::<f64>() / safe.len() as f64)
        },
        free_tracking_error_mps: (!free.is_empty()).then(|| free.iter().sum::<f64>() / free.len() as f64),
        stuck_mean_s: flights.iter().map(|(_, m)| m.stuck_s).sum::<f64>() / n,
        free_reference_changed: flights.iter().map(|(_, m)| m.free_reference_changed).sum(),
        free_cycles: flights.iter().map(|(_, m)| m.free_cycles).sum(),
        peak_jerk_p50_mps3: percentile(&jerks, 0.5),
        assist_mean_us: flights.iter().map(|(_, m)| m.assist_mean_us).sum::<f64>() / n,
        worst,
        collisions_by_kind,
    }
}

/// Each setting's summary of a whole run (one part of shard 1/1, or [`merge`]d parts).
pub fn summarise(part: &Part) -> anyhow::Result<Vec<ModeSummary>> {
    if part.shard != Shard::ALL {
        bail!(
            "shard {} of seed {} is a slice of a run: merge all {} parts first",
            part.shard,
            part.seed,
            part.shard.count
        );
    }
    Ok(part.settings.iter().map(|s| summarise_setting(&s.setting, &s.flights)).collect())
}

/// Flies this shard's flights of a run of `flights` per setting.
pub fn fly_part(flights: u64, seed: u64, settings: &[Setting], jobs: usize, shard: Shard) -> anyhow::Result<Part> {
    let indices: Vec<u64> = (0..flights).filter(|&i| shard.contains(i)).collect();
    Ok(Part { seed, flights, shard, settings: fly_indices(seed, &indices, settings, jobs)? })
}

/// Flies the flights of seed `seed` with these indices (a run's flight `i` is the same flight
/// whatever the run's length) under each setting and summarises each: to fly every mode on a
/// flight a run reported, without flying the run again.
pub fn run_flights(seed: u64, indices: &[u64], settings: &[Setting], jobs: usize) -> anyhow::Result<Vec<ModeSummary>> {
    let mut indices = indices.to_vec();
    indices.sort_unstable();
    indices.dedup();
    let flown = fly_indices(seed, &indices, settings, jobs)?;
    Ok(flown.iter().map(|s| summarise_setting(&s.setting, &s.flights)).collect())
}

/// Flies the flights `indices` of seed `seed` under each setting, in index order.
fn fly_indices(seed: u64, indices: &[u64], settings: &[Setting], jobs: usize) -> anyhow::Result<Vec<SettingFlights>> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs.max(1)).build()?;
    let progress = ProgressBar::new(indices.len() as u64 * settings.len() as u64);
    progress.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} flights {elapsed} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut out = Vec::new();
    for setting in settings {
        let results: anyhow::Result<Vec<FlightResult>> = pool.install(|| {
            indices
                .par_iter()
                .map(|&index| {
                    let (mut scene, _label) = flight(seed, index, setting.sensor);
                    setting.apply(&mut scene);
                    let path = Path::new(&scene.name);
                    let fly_keeping = |track_seen| {
                        let options = RunOptions { mode: Some(setting.mode), track_seen, ..Default::default() };
                        fly(&scene, path, &options, FLIGHT_S)
                            .with_context(|| format!("flight {index} in {}", setting.label()))
                    };
                    // What the sensor returned matters only to a collision's class, and keeping
                    // it cost a bench flight about 7 % of its time (perf): a flight is flown without it,
                    // and one that collides is flown again keeping it (the same flight: every
                    // flight is seeded).
                    let mut flown = fly_keeping(false)?;
                    if let Some(contact) = flown.sim.contacts().first_contact {
                        flown = fly_keeping(true)?;
                        let again = flown.sim.contacts().first_contact;
                        if again != Some(contact) {
                            bail!(
                                "flight {index} in {}: flown again, its first contact was {again:?}, \
                                 not {contact:?}: the flight does not repeat",
                                setting.label()
                            );
                        }
                    }
                    progress.inc(1);
                    let config = scene.assist_config(path)?;
                    let braking = Braking {
                        safety_m: config.safety_distance_m,
                        delay_s: config.guard_delay_s,
                        max_decel_mps2: config.max_decel_mps2,
                    };
                    let none_kept = SeenSurfaces::default();
                    let seen = flown.seen.as_ref().unwrap_or(&none_kept);
                    let metrics = measure(&flown, seen, &braking, scene.vehicle.radius_m, scene.sensor.range_m);
                    Ok(FlightResult { index, name: scene.name.clone(), metrics })
                })
                .collect()
        });
        out.push(SettingFlights { setting: setting.clone(), flights: results? });
    }
    progress.finish_and_clear();
    Ok(out)
}

/// Flies `flights` generated flights under each setting and summarises each.
pub fn run(flights: u64, seed: u64, settings: &[Setting], jobs: usize) -> anyhow::Result<Vec<ModeSummary>> {
    summarise(&fly_part(flights, seed, settings, jobs, Shard::ALL)?)
}

/// Joins the parts of one run into the whole (shard 1/1): the same seed, flight count and
/// settings in each, every shard of the split exactly once. `names` label the parts in errors.
pub fn merge(parts: &[(String, Part)]) -> anyhow::Result<Part> {
    let Some((first_name, first)) = parts.first() else { bail!("no parts to merge") };
    let count = first.shard.count;
    let mut seen = vec![None::<&str>; count as usize];
    for (name, part) in parts {
        if (part.seed, part.flights) != (first.seed, first.flights) {
            bail!(
                "{name}: seed {} with {} flights, but {first_name} is seed {} with {}",
                part.seed,
                part.flights,
                first.seed,
                first.flights
            );
        }
        let settings: Vec<&Setting> = part.settings.iter().map(|s| &s.setting).collect();
        let expected: Vec<&Setting> = first.settings.iter().map(|s| &s.setting).collect();
        if settings != expected {
            bail!("{name}: its settings differ from {first_name}'s");
        }
        if part.shard.count != count {
            bail!("{name}: shard {}, but {first_name} splits the run in {count}", part.shard);
        }
        let slot = &mut seen[(part.shard.index - 1) as usize];
        if let Some(other) = slot {
            bail!("{name}: shard {} is also in {other}", part.shard);
        }
        *slot = Some(name);
    }
    if let Some(missing) = seen.iter().position(Option::is_none) {
        bail!("shard {}/{count} is missing", missing + 1);
    }
    let mut settings = Vec::new();
    for (k, s) in first.settings.iter().enumerate() {
        let mut flights: Vec<FlightResult> = parts.iter().flat_map(|(_, p)| p.settings[k].flights.clone()).collect();
        flights.sort_by_key(|f| f.index);
        if flights.len() as u64 != first.flights || flights.iter().enumerate().any(|(i, f)| f.index != i as u64) {
            bail!("{}: the parts do not hold flights 0..{} once each", s.setting.label(), first.flights);
        }
        settings.push(SettingFlights { setting: s.setting.clone(), flights });
    }
    Ok(Part { seed: first.seed, flights: first.flights, shard: Shard::ALL, settings })
}

/// Writes each mode's worst flights as scene files `DIR/NAME.toml` (`NAME-SENSOR.toml` for a
/// sensor but the interleaved lidar, and the setting's [`Setting::scene_suffix`] before the
/// `.toml`), each as its setting flew it but for the mode, to replay with `groundstation sim`
/// or keep as regression scenes. Returns the files written.
pub fn export_worst(summaries: &[ModeSummary], seed: u64, dir: &Path) -> anyhow::Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: creating the folder", dir.display()))?;
    let mut written = Vec::new();
    for (setting, name) in summaries.iter().flat_map(|s| s.worst.iter().map(|(name, _)| (&s.setting, name))) {
        // `bench-SEED-INDEX-...`: the index regenerates the flight.
        let index: u64 = name
            .split('-')
            .nth(2)
            .and_then(|i| i.parse().ok())
            .with_context(|| format!("{name}: not a benchmark flight name"))?;
        let (mut scene, _) = flight(seed, index, setting.sensor);
        setting.apply(&mut scene);
        let suffix = setting.scene_suffix();
        let path = match setting.sensor {
            SensorClass::Interleaved => dir.join(format!("{name}{suffix}.toml")),
            other => dir.join(format!("{name}-{other}{suffix}.toml")),
        };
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
        "| sensor | mode | flights | collisions | % | seen in time / late / never / ground | clearance p1 | p50 | cycles inside d_s | >5 cm inside | progress | progress, no collision | open-space error | free cycles with V_ref != V_in | stuck | peak jerk p50 | step |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for s in summaries {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {} / {} / {} / {} | {:.3} m | {:.3} m | {} | {} | {:.2} | {} | {} | {} / {} | {:.2} s | {:.1} m/s³ | {:.0} us |\n",
            s.setting.sensor,
            s.setting.label(),
            s.flights,
            s.collisions,
            s.collision_percent,
            s.collisions_seen_in_time,
            s.collisions_seen_late,
            s.collisions_unseen,
            s.collisions_ground,
            s.clearance_p1_m,
            s.clearance_p50_m,
            s.cycles_inside_safety,
            s.flights_deeper_than_5cm,
            s.progress_mean,
            s.progress_safe_mean.map_or("-".to_owned(), |p| format!("{p:.2}")),
            s.free_tracking_error_mps.map_or("-".to_owned(), |e| format!("{e:.3} m/s")),
            s.free_reference_changed,
            s.free_cycles,
            s.stuck_mean_s,
            s.peak_jerk_p50_mps3,
            s.assist_mean_us
        ));
    }
    let kinds = crate::bench::generate::KINDS;
    out.push_str(&format!(
        "\nCollisions by geometry kind:\n\n| sensor | mode | {} |\n|{}\n",
        kinds.join(" | "),
        " --- |".repeat(kinds.len() + 2)
    ));
    for s in summaries {
        let cells: Vec<String> =
            kinds.iter().map(|k| s.collisions_by_kind.get(*k).copied().unwrap_or(0).to_string()).collect();
        out.push_str(&format!("| {} | {} | {} |\n", s.setting.sensor, s.setting.label(), cells.join(" | ")));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_setting_changes_the_scene_it_flies_and_names_the_change() {
        let plain = Setting::of(AssistMode::SepfGuard);
        let (generated, _) = flight(1, 16, SensorClass::Ring72);
        let mut scene = generated.clone();
        plain.apply(&mut scene);
        assert_eq!(scene.to_toml().unwrap(), generated.to_toml().unwrap(), "the defaults change nothing");
        assert_eq!(plain.scene_suffix(), "");
        let changed = Setting {
            overrides: [("safety_distance_m".to_owned(), 0.4)].into_iter().collect(),
            memory: false,
            ground_floor: false,
            upward_rangefinder: true,
            ..plain
        };
        let mut scene = generated.clone();
        changed.apply(&mut scene);
        assert_eq!(scene.vehicle.upward_rangefinder_m, UPWARD_RANGEFINDER_M);
        assert_eq!(scene.assist.0.get("safety_distance_m"), Some(&toml::Value::Float(0.4)));
        assert_eq!(scene.assist.0.get("hazard_memory"), Some(&toml::Value::Boolean(false)));
        assert_eq!(scene.assist.0.get("ground_floor"), Some(&toml::Value::Boolean(false)));
        assert_eq!(changed.scene_suffix(), "-safety_distance_m-0.4-latest-scan-no-floor-upward-rangefinder");
    }

    #[test]
    fn a_small_benchmark_is_deterministic_and_separates_the_modes() {
        let modes = [Setting::of(AssistMode::None), Setting::of(AssistMode::SepfGuard)];
        let a = run(12, 3, &modes, 2).unwrap();
        let b = run(12, 3, &modes, 1).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.collisions, y.collisions);
            let classed = x.collisions_seen_in_time + x.collisions_seen_late + x.collisions_unseen;
            assert_eq!(classed, x.collisions, "every collision is classed once");
            assert_eq!(x.collisions_seen_in_time, y.collisions_seen_in_time);
            assert_eq!(x.clearance_p50_m, y.clearance_p50_m);
            assert_eq!(x.worst, y.worst);
        }
        assert!(a[0].collisions > a[1].collisions, "the stick alone crashes more than the guarded assist");
        // The stick alone flies into what the sensor sees: what it returned is kept for the
        // flights that collide (they are flown again keeping it).
        assert!(a[0].collisions_seen_in_time > 0, "{:?}", a[0]);
        assert_eq!(a[0].free_reference_changed, 0, "mode none passes the stick through");
        let table = markdown(&a);
        assert_eq!(table.lines().count(), 4 + 5 + a.len(), "{table}");
        // The per-kind rows add up to each mode's collisions.
        for (s, line) in a.iter().zip(table.lines().skip(9)) {
            let sum: usize = line.split('|').skip(3).filter_map(|c| c.trim().parse::<usize>().ok()).sum();
            assert_eq!(sum, s.collisions, "{line}");
        }
    }

    /// The summary with its timing figure, the one thing that differs between runs, cleared.
    fn untimed(mut s: ModeSummary) -> ModeSummary {
        s.assist_mean_us = 0.0;
        s
    }

    #[test]
    fn merged_shards_give_the_summary_of_one_run() {
        let settings = [
            Setting::of(AssistMode::SepfGuard),
            Setting {
                overrides: BTreeMap::from([("cbf_gamma_per_s".to_owned(), 2.0)]),
                sensor: SensorClass::DepthCamera,
                memory: false,
                ..Setting::of(AssistMode::Cbf)
            },
        ];
        let whole: Vec<ModeSummary> = run(9, 5, &settings, 2).unwrap().into_iter().map(untimed).collect();
        // Three shards, written as JSON and read back as `bench merge` does, in any order.
        let parts: Vec<(String, Part)> = [3, 1, 2]
            .into_iter()
            .map(|k| {
                let part = fly_part(9, 5, &settings, 1, Shard { index: k, count: 3 }).unwrap();
                assert_eq!(part.settings[0].flights.len(), 3);
                let text = serde_json::to_string(&part).unwrap();
                (format!("part{k}.json"), serde_json::from_str(&text).unwrap())
            })
            .collect();
        assert!(summarise(&parts[0].1).is_err(), "a slice is not a run");
        let merged: Vec<ModeSummary> = summarise(&merge(&parts).unwrap()).unwrap().into_iter().map(untimed).collect();
        assert_eq!(merged, whole);
        assert_eq!(whole[1].setting.label(), "cbf cbf_gamma_per_s=2 latest-scan");
        // A missing or doubled shard, or another run's part, is refused with the file named.
        let missing = merge(&parts[..2]).unwrap_err().to_string();
        assert!(missing.contains("shard 2/3 is missing"), "{missing}");
        let doubled = vec![parts[0].clone(), parts[1].clone(), parts[0].clone()];
        let message = merge(&doubled).unwrap_err().to_string();
        assert!(message.contains("also in part3.json"), "{message}");
        let mut other = parts.clone();
        other[2].1.seed = 6;
        let message = merge(&other).unwrap_err().to_string();
        assert!(message.contains("part2.json: seed 6"), "{message}");
    }

    #[test]
    fn shards_parse_and_cover_every_flight_once() {
        let shard: Shard = "2/3".parse().unwrap();
        assert_eq!(shard, Shard { index: 2, count: 3 });
        assert_eq!(shard.to_string(), "2/3");
        for bad in ["0/3", "4/3", "1/0", "3", "a/b"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        for i in 0..30 {
            let owners = (1..=3).filter(|&k| Shard { index: k, count: 3 }.contains(i)).count();
            assert_eq!(owners, 1, "flight {i}");
        }
    }
}
