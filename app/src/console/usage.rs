//! What the console costs while it runs, for a long session's log (`--stats FILE`): its
//! resident memory and CPU share from `/proc/self` (Linux; `None` elsewhere), its frame rate
//! and the control loop's timing, one JSON line per interval, so a soak shows whether memory is
//! flat after warm-up.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::flight::stats::PeriodSummary;

/// One interval's line.
#[derive(Debug, Clone, Serialize)]
pub struct UsageLine {
    /// Seconds since the window opened.
    pub t_s: f64,
    /// Resident memory, MB (`null` where the system does not say).
    pub rss_mb: Option<f64>,
    /// CPU time over wall time in this interval, percent of one core.
    pub cpu_percent: Option<f64>,
    /// Frames drawn per second in this interval.
    pub fps: f64,
    /// The control loop's timing since it started.
    pub period: PeriodSummary,
    /// The stick's age when flown, since the loop started.
    pub stick_age: PeriodSummary,
}

/// Resident memory in kB from the text of `/proc/self/status`.
pub fn resident_kb(status: &str) -> Option<u64> {
    status.lines().find_map(|l| l.strip_prefix("VmRSS:")).and_then(|v| v.split_whitespace().next()?.parse().ok())
}

/// User plus system CPU time in clock ticks from the text of `/proc/self/stat` (fields 14 and
/// 15, counted after the command name, which may hold spaces).
pub fn cpu_ticks(stat: &str) -> Option<u64> {
    let after_name = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = after_name.split_whitespace().collect();
    // After the name: field 3 (state) is index 0, so utime (14) is 11 and stime (15) is 12.
    Some(fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?)
}

/// Clock ticks per second of `/proc/self/stat` (100 on Linux).
const TICKS_PER_S: f64 = 100.0;

/// Writes a line every `every_s` seconds.
pub struct UsageLog {
    out: std::io::BufWriter<std::fs::File>,
    every_s: f64,
    started: Instant,
    last: Option<(Instant, u64, u64)>,
}

impl UsageLog {
    /// Creates `path`.
    pub fn create(path: &Path, every_s: f64) -> anyhow::Result<Self> {
        let file = std::fs::File::create(path)
            .map_err(|e| anyhow::anyhow!("{}: creating the stats file: {e}", path.display()))?;
        Ok(Self { out: std::io::BufWriter::new(file), every_s, started: Instant::now(), last: None })
    }

    /// Called every frame with the frames drawn so far; writes a line when one is due.
    pub fn frame(&mut self, frames: u64, period: PeriodSummary, stick_age: PeriodSummary) -> anyhow::Result<()> {
        let now = Instant::now();
        // Read /proc only when a line is due, not on every frame.
        let due = self.last.is_none_or(|(at, _, _)| (now - at).as_secs_f64() >= self.every_s);
        if !due {
            return Ok(());
        }
        let ticks = std::fs::read_to_string("/proc/self/stat").ok().and_then(|s| cpu_ticks(&s));
        let Some((at, last_frames, last_ticks)) = self.last else {
            self.last = Some((now, frames, ticks.unwrap_or(0)));
            return Ok(());
        };
        let dt = (now - at).as_secs_f64();
        let line = UsageLine {
            t_s: (now - self.started).as_secs_f64(),
            rss_mb: std::fs::read_to_string("/proc/self/status")
                .ok()
                .and_then(|s| resident_kb(&s))
                .map(|kb| kb as f64 / 1024.0),
            cpu_percent: ticks.map(|t| 100.0 * (t.saturating_sub(last_ticks)) as f64 / TICKS_PER_S / dt),
            fps: (frames - last_frames) as f64 / dt,
            period,
            stick_age,
        };
        writeln!(self.out, "{}", serde_json::to_string(&line)?)?;
        self.out.flush()?;
        self.last = Some((now, frames, ticks.unwrap_or(0)));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proc_texts_are_read() {
        let status = "Name:\tgroundstation\nVmPeak:\t  300000 kB\nVmRSS:\t  174892 kB\nThreads:\t12\n";
        assert_eq!(resident_kb(status), Some(174_892));
        assert_eq!(resident_kb("Name: x\n"), None);
        let stat = "4242 (ground station) S 1 4242 4242 0 -1 4194560 9000 0 0 0 1234 567 0 0 20 0 12 0";
        assert_eq!(cpu_ticks(stat), Some(1234 + 567));
        assert_eq!(cpu_ticks("garbage"), None);
    }
}
