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

/// The real-time priority [`run_in_realtime`] asks for, on the scale of 0 to 100 of the
/// `thread-priority` crate (low among real-time threads: any system service above it wins).
pub const REALTIME_PRIORITY: u8 = 10;

/// Moves the calling thread to a real-time policy (SCHED_FIFO, [`REALTIME_PRIORITY`]) where the
/// system allows it (root, CAP_SYS_NICE, or an RLIMIT_RTPRIO limit above zero), so it runs
/// whenever it is runnable, ahead of every normal thread. Refused elsewhere, with the reason.
/// Only for a thread that sleeps most of its time (the control loop): the kernel's real-time
/// throttling keeps a spinning one from taking more than 95 % of a core.
pub fn run_in_realtime() -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use thread_priority::unix::{
            set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy, ThreadSchedulePolicy,
        };
        let priority = thread_priority::ThreadPriority::try_from(REALTIME_PRIORITY).map_err(std::io::Error::other)?;
        let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
        set_thread_priority_and_policy(thread_native_id(), priority, policy)
            .map_err(|e| std::io::Error::other(format!("SCHED_FIFO refused: {e:?}")))
    }
    #[cfg(not(unix))]
    {
        Err(std::io::Error::other("real-time priorities are only asked for on Unix"))
    }
}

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
