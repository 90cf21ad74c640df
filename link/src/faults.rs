//! The faults our emulators (AR.Drone, MAVLink) can inject, for testing a client against a bad
//! radio link: each datagram, either way, may be lost, delayed by a uniform jitter (which also
//! reorders them) or duplicated; the vehicle's telemetry may black out for a while; garbage
//! datagrams may be slipped into its stream. Decisions come from a seeded generator, so a seed
//! replays the same faults. The settings live behind a [`FaultHandle`] so a test can change
//! them, or start a blackout, while the emulator runs.

use std::collections::BinaryHeap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What to inject.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    /// Probability that a datagram is lost.
    pub loss: f64,
    /// Each copy of a datagram is delayed by a uniform time in `[0, jitter_s]`.
    pub jitter_s: f64,
    /// Probability that a datagram arrives twice.
    pub duplicate: f64,
    /// Probability that a garbage datagram follows a navdata packet.
    pub garbage: f64,
    /// No navdata goes out until then.
    pub blackout_until: Option<Instant>,
    /// Times the vehicle was told to reboot ([`FaultHandle::reboot`]); the emulator reboots it
    /// when this grows.
    pub reboots: u32,
}

impl Faults {
    /// Whether any fault is on.
    pub fn any(&self) -> bool {
        self.loss > 0.0 || self.jitter_s > 0.0 || self.duplicate > 0.0 || self.garbage > 0.0
    }
}

/// Shared, live-adjustable faults.
#[derive(Debug, Clone, Default)]
pub struct FaultHandle(Arc<Mutex<Faults>>);

impl FaultHandle {
    /// A handle on `faults`.
    pub fn new(faults: Faults) -> Self {
        Self(Arc::new(Mutex::new(faults)))
    }

    /// The faults now.
    pub fn faults(&self) -> Faults {
        match self.0.lock() {
            Ok(f) => *f,
            Err(poisoned) => *poisoned.into_inner(),
        }
    }

    /// Replaces the faults (keeping a blackout in progress).
    pub fn set(&self, faults: Faults) {
        if let Ok(mut f) = self.0.lock() {
            let (blackout_until, reboots) = (f.blackout_until, f.reboots);
            *f = Faults { blackout_until, reboots, ..faults };
        }
    }

    /// Power-cycles the vehicle: the emulator starts its protocol again from scratch (sequence
    /// numbers from 1, bootstrap, no known client).
    pub fn reboot(&self) {
        if let Ok(mut f) = self.0.lock() {
            f.reboots += 1;
        }
    }

    /// Silences navdata for `duration` from now.
    pub fn blackout(&self, duration: Duration) {
        if let Ok(mut f) = self.0.lock() {
            f.blackout_until = Some(Instant::now() + duration);
        }
    }
}

/// The seeded decisions.
#[derive(Debug, Clone)]
pub struct FaultDice {
    rng: ChaCha8Rng,
}

impl FaultDice {
    /// Dice from `seed`.
    pub fn new(seed: u64) -> Self {
        Self { rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// The delays of the copies of one datagram that arrive: none if it is lost, two if it is
    /// duplicated.
    pub fn copies(&mut self, f: &Faults) -> Vec<Duration> {
        if self.rng.random::<f64>() < f.loss {
            return Vec::new();
        }
        let n = if self.rng.random::<f64>() < f.duplicate { 2 } else { 1 };
        (0..n).map(|_| Duration::from_secs_f64(self.rng.random::<f64>() * f.jitter_s.max(0.0))).collect()
    }

    /// A garbage datagram to follow `packet`, or none: random bytes, or the packet cut short or
    /// with bytes flipped.
    pub fn garbage(&mut self, f: &Faults, packet: &[u8]) -> Option<Vec<u8>> {
        if self.rng.random::<f64>() >= f.garbage {
            return None;
        }
        Some(match self.rng.random_range(0..3) {
            0 => (0..self.rng.random_range(1..64)).map(|_| self.rng.random::<u8>()).collect(),
            1 => packet[..self.rng.random_range(0..packet.len().max(1))].to_vec(),
            _ => {
                // Up to four neighbouring bytes flipped, each by a non-zero mask.
                let mut p = packet.to_vec();
                let start = self.rng.random_range(0..p.len().max(1));
                let len = p.len();
                for k in 0..len.min(4) {
                    p[(start + k) % len] ^= self.rng.random::<u8>() | 1;
                }
                if p.is_empty() {
                    p.push(0);
                }
                p
            }
        })
    }
}

/// Datagrams held back until their time, earliest first.
#[derive(Debug, Default)]
pub struct DelayQueue {
    heap: BinaryHeap<Delayed>,
    pushed: u64,
}

#[derive(Debug, PartialEq, Eq)]
struct Delayed {
    due: Instant,
    order: u64,
    bytes: Vec<u8>,
}

impl Ord for Delayed {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        // A max-heap: the earliest due (then the first pushed) is the greatest.
        other.due.cmp(&self.due).then(other.order.cmp(&self.order))
    }
}

impl PartialOrd for Delayed {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl DelayQueue {
    /// Holds `bytes` until `due`.
    pub fn push(&mut self, due: Instant, bytes: Vec<u8>) {
        self.pushed += 1;
        self.heap.push(Delayed { due, order: self.pushed, bytes });
    }

    /// When the earliest is due.
    pub fn next_due(&self) -> Option<Instant> {
        self.heap.peek().map(|d| d.due)
    }

    /// The earliest datagram if it is due by `now`.
    pub fn pop_due(&mut self, now: Instant) -> Option<Vec<u8>> {
        if self.heap.peek().is_some_and(|d| d.due <= now) {
            self.heap.pop().map(|d| d.bytes)
        } else {
            None
        }
    }

    /// Datagrams waiting.
    pub fn len(&self) -> usize {
        self.heap.len()
    }

    /// Whether none wait.
    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loss_and_duplication_come_at_their_rates() {
        let mut dice = FaultDice::new(7);
        let f = Faults { loss: 0.3, duplicate: 0.1, jitter_s: 0.1, ..Default::default() };
        let copies: Vec<Vec<Duration>> = (0..10_000).map(|_| dice.copies(&f)).collect();
        let lost = copies.iter().filter(|c| c.is_empty()).count();
        let doubled = copies.iter().filter(|c| c.len() == 2).count();
        assert!((2_800..3_200).contains(&lost), "{lost}");
        assert!((600..800).contains(&doubled), "10 % of the 70 % that arrive: {doubled}");
        assert!(copies.iter().flatten().all(|d| *d <= Duration::from_millis(100)));
        assert!(copies.iter().flatten().any(|d| *d > Duration::from_millis(90)), "the jitter spans its range");
        assert_eq!(FaultDice::new(1).copies(&Faults::default()), vec![Duration::ZERO], "no faults: one, at once");
    }

    #[test]
    fn the_queue_releases_in_due_order() {
        let mut q = DelayQueue::default();
        let t = Instant::now();
        q.push(t + Duration::from_millis(30), vec![3]);
        q.push(t + Duration::from_millis(10), vec![1]);
        q.push(t + Duration::from_millis(10), vec![2]);
        assert_eq!(q.pop_due(t), None);
        assert_eq!(q.next_due(), Some(t + Duration::from_millis(10)));
        let later = t + Duration::from_millis(40);
        let order: Vec<Vec<u8>> = std::iter::from_fn(|| q.pop_due(later)).collect();
        assert_eq!(order, vec![vec![1], vec![2], vec![3]]);
        assert!(q.is_empty());
    }

    #[test]
    fn garbage_is_never_the_packet_itself() {
        let mut dice = FaultDice::new(3);
        let f = Faults { garbage: 1.0, ..Default::default() };
        let packet: Vec<u8> = (0..40).collect();
        for _ in 0..200 {
            let g = dice.garbage(&f, &packet).unwrap();
            assert_ne!(g, packet);
        }
        assert!(dice.garbage(&Faults::default(), &packet).is_none());
    }

    #[test]
    fn a_blackout_survives_new_settings() {
        let h = FaultHandle::default();
        h.blackout(Duration::from_secs(1));
        h.set(Faults { loss: 0.5, ..Default::default() });
        let f = h.faults();
        assert_eq!(f.loss, 0.5);
        assert!(f.blackout_until.is_some_and(|t| t > Instant::now()));
    }
}
