//! `groundstation bench tune`: every mode's free parameters chosen by one rule on a tuning seed,
//! so the benchmark's figures (on another seed) compare methods tuned the same way.
//!
//! Each mode with a free parameter flies the same small grid of values around its default
//! ([`GRID`]); the rule ([`better`]) is the same for every mode: fewest flights with a
//! collision, then fewest flights more than 5 cm inside the safety distance, then the most
//! progress along the stick over the flights without a collision. `sepf` (the thesis's values)
//! and `none` have nothing to tune; `guard`, the ablation of `sepf+guard`'s guard, flies the
//! guard delay `sepf+guard` chose, so the ablation removes the SEPF and nothing else.

use std::collections::BTreeMap;

use assist::AssistMode;

use crate::bench::safety::{self, ModeSummary, Setting};

/// An `[assist]` key and the values it takes.
pub type Parameter = (&'static str, &'static [f64]);

/// The grid: for each tuned mode, the parameters and the values each takes (all combinations).
pub const GRID: [(AssistMode, &[Parameter]); 4] = [
    (AssistMode::SepfGuard, &[("guard_delay_s", &[0.2, 0.3, 0.4, 0.5, 0.6])]),
    (AssistMode::Px4Cp, &[("px4_delay_s", &[0.2, 0.3, 0.4, 0.5, 0.6]), ("px4_guide_deg", &[0.0, 30.0])]),
    (AssistMode::Cbf, &[("cbf_gamma_per_s", &[0.25, 0.5, 1.0, 2.0, 4.0])]),
    (AssistMode::Hocbf, &[("hocbf_gamma_per_s", &[0.25, 0.5, 1.0, 2.0, 4.0])]),
];

/// Every setting of one mode's grid.
pub fn settings(mode: AssistMode, parameters: &[Parameter]) -> Vec<Setting> {
    let mut out = vec![Setting::of(mode)];
    for (key, values) in parameters {
        out = out
            .into_iter()
            .flat_map(|s| {
                values.iter().map(move |v| {
                    let mut s = s.clone();
                    s.overrides.insert((*key).to_owned(), *v);
                    s
                })
            })
            .collect();
    }
    out
}

/// The rule: whether `a` beats `b`.
pub fn better(a: &ModeSummary, b: &ModeSummary) -> bool {
    let key = |s: &ModeSummary| (s.collisions, s.flights_deeper_than_5cm);
    match key(a).cmp(&key(b)) {
        std::cmp::Ordering::Less => true,
        std::cmp::Ordering::Greater => false,
        std::cmp::Ordering::Equal => a.progress_safe_mean.unwrap_or(0.0) > b.progress_safe_mean.unwrap_or(0.0),
    }
}

/// What a sweep found: every setting's summary and each mode's choice.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Tuning {
    /// Every setting flown, grid order.
    pub summaries: Vec<ModeSummary>,
    /// Each tuned mode's chosen parameters.
    pub chosen: BTreeMap<String, BTreeMap<String, f64>>,
}

/// Flies every grid on `seed` and chooses.
pub fn tune(flights: u64, seed: u64, jobs: usize) -> anyhow::Result<Tuning> {
    let mut summaries = Vec::new();
    let mut chosen = BTreeMap::new();
    for (mode, parameters) in GRID {
        let grid = safety::run(flights, seed, &settings(mode, parameters), jobs)?;
        let best = grid.iter().reduce(|best, s| if better(s, best) { s } else { best });
        if let Some(best) = best {
            chosen.insert(mode.name().to_owned(), best.setting.overrides.clone());
        }
        summaries.extend(grid);
    }
    Ok(Tuning { summaries, chosen })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_holds_every_combination_and_the_defaults() {
        let px4 = settings(AssistMode::Px4Cp, GRID[1].1);
        assert_eq!(px4.len(), 10);
        assert!(px4.iter().any(|s| s.overrides["px4_delay_s"] == 0.4 && s.overrides["px4_guide_deg"] == 30.0));
        let defaults = assist::AssistConfig::default();
        // Each grid holds the default value of its parameters, so tuning can keep them.
        for (_, parameters) in GRID {
            for (key, values) in parameters {
                let table: toml::Table = toml::from_str(&toml::to_string(&defaults).unwrap()).unwrap();
                let default = table[*key].as_float().unwrap();
                assert!(values.contains(&default), "{key}: {default} not in {values:?}");
            }
        }
    }

    #[test]
    fn the_rule_puts_safety_before_progress() {
        let s = |collisions, deeper, progress| {
            let mut summary = safety::run(1, 1, &[Setting::of(AssistMode::None)], 1).unwrap().remove(0);
            (summary.collisions, summary.flights_deeper_than_5cm, summary.progress_safe_mean) =
                (collisions, deeper, Some(progress));
            summary
        };
        assert!(better(&s(0, 5, 0.1), &s(1, 0, 0.9)));
        assert!(better(&s(0, 0, 0.1), &s(0, 1, 0.9)));
        assert!(better(&s(0, 0, 0.9), &s(0, 0, 0.1)));
        assert!(!better(&s(0, 0, 0.5), &s(0, 0, 0.5)), "a tie keeps the first (the grid's order)");
    }
}
