//! `groundstation bench safety` and `bench tune`: every assist mode flown through the same random scenes by the
//! same adversarial pilots, and what happened to each, as numbers.

pub mod generate;
pub mod latency;
pub mod metrics;
pub mod safety;
pub mod tune;
