//! One at a time: tests that time a real-time flight (pace, latency, the loop's period, a
//! link's deadlines) take this lock, so that one test's load is not another's noise on a
//! machine of two cores.

static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Holds the others off until it is dropped (a test that failed holding it does not stop them).
pub fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}
