//! Background threads: work that must never take the control loop's CPU when cores are short
//! (the simulator's sensor, which stands in for hardware that computes on the vehicle; the
//! console's drawing on a software renderer). On Unix the calling thread's nice value goes up
//! by [`BACKGROUND_NICE`]; Linux keeps the nice value per thread and threads started later by
//! this one inherit it (a software renderer's worker threads do). Raising one's own nice value
//! needs no privilege, and the control loop keeps the default, so it wins the CPU whenever it
//! is runnable. Elsewhere this does nothing.

/// How much lower than the default a background thread runs (the scheduler gives a thread at
/// nice 10 about a tenth of the share of one at nice 0).
pub const BACKGROUND_NICE: i32 = 10;

/// Makes the calling thread (and the threads it starts from now on) a background thread.
pub fn run_in_background() -> std::io::Result<()> {
    #[cfg(unix)]
    {
        rustix::process::nice(BACKGROUND_NICE).map_err(std::io::Error::from)?;
    }
    Ok(())
}

#[cfg(test)]
#[cfg(target_os = "linux")]
mod tests {
    use super::*;

    fn nice_of_this_thread() -> i32 {
        // Field 19 of /proc/thread-self/stat, counted after the command name.
        let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap();
        let after_name = &stat[stat.rfind(')').unwrap() + 1..];
        after_name.split_whitespace().nth(16).unwrap().parse().unwrap()
    }

    #[test]
    fn a_background_thread_runs_lower_and_leaves_its_parent_alone() {
        let before = nice_of_this_thread();
        let (inside, child) = std::thread::spawn(move || {
            run_in_background().unwrap();
            let inside = nice_of_this_thread();
            let child = std::thread::spawn(nice_of_this_thread).join().unwrap();
            (inside, child)
        })
        .join()
        .unwrap();
        assert_eq!(inside, (before + BACKGROUND_NICE).min(19));
        assert_eq!(child, inside, "threads it starts inherit it");
        assert_eq!(nice_of_this_thread(), before, "only the calling thread");
    }
}
