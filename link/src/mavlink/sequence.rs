//! Which sender the link believes, and how many of its packets went missing.
//!
//! The vehicle is the first sender whose HEARTBEAT says it is an autopilot (or the system and
//! component the pilot named with `--target`), at the source address it came from. After that,
//! only that system at that address is believed: a datagram from another system, or from the
//! same system id at another address (a second vehicle on the same id, a replay, a stray
//! datagram), is refused and counted. Loss is counted from each accepted packet's sequence
//! number (MAVLink's is 8 bits and wraps): a jump forward is lost packets, a step back of less
//! than half the range is a late or repeated packet, neither lost nor new.

use std::net::SocketAddr;

/// A MAVLink system and component.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Sender {
    /// System id.
    pub system: u8,
    /// Component id.
    pub component: u8,
}

/// Sequence numbers seen from one sender.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Loss {
    last: Option<u8>,
    /// Packets received in order.
    pub received: u64,
    /// Packets the gaps say were lost.
    pub lost: u64,
    /// Packets that came late or twice.
    pub late: u64,
}

/// What one sequence number was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// The next one, after `lost` missing ones (0 when none).
    Next {
        /// Missing before it.
        lost: u8,
    },
    /// Late, or a repeat: not counted as new.
    Late,
}

impl Loss {
    /// Counts sequence number `seq`.
    pub fn observe(&mut self, seq: u8) -> Step {
        let Some(last) = self.last else {
            self.last = Some(seq);
            self.received += 1;
            return Step::Next { lost: 0 };
        };
        let ahead = seq.wrapping_sub(last);
        if ahead == 0 || ahead > 128 {
            self.late += 1;
            return Step::Late;
        }
        let lost = ahead - 1;
        self.last = Some(seq);
        self.received += 1;
        self.lost += u64::from(lost);
        Step::Next { lost }
    }

    /// Lost over sent, 0 to 1 (0 before anything arrived).
    pub fn fraction(&self) -> f64 {
        let sent = self.received + self.lost;
        if sent == 0 {
            0.0
        } else {
            self.lost as f64 / sent as f64
        }
    }
}

/// Whether a packet is believed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// From the vehicle.
    Vehicle,
    /// This heartbeat made its sender the vehicle.
    Adopted,
    /// Before any vehicle was found: not an autopilot heartbeat, so not believed yet.
    Waiting,
    /// From another system, or from the vehicle's id at another address.
    Refused,
}

/// The link's choice of vehicle and what it refused.
#[derive(Debug, Clone, Default)]
pub struct Believe {
    wanted: Option<(u8, Option<u8>)>,
    vehicle: Option<(Sender, SocketAddr)>,
    /// Packets refused.
    pub refused: u64,
    /// The vehicle's sequence numbers.
    pub loss: Loss,
}

impl Believe {
    /// Believes the first autopilot heard, or only `system` (and `component`, when given).
    pub fn new(target: Option<(u8, Option<u8>)>) -> Self {
        Self { wanted: target, ..Default::default() }
    }

    /// The vehicle and its address, once found.
    pub fn vehicle(&self) -> Option<(Sender, SocketAddr)> {
        self.vehicle
    }

    /// Judges a packet from `from` with `sender` and sequence `seq`; `autopilot_heartbeat` says
    /// whether it is a HEARTBEAT from an autopilot (not a GCS, not `MAV_AUTOPILOT_INVALID`).
    pub fn judge(&mut self, from: SocketAddr, sender: Sender, seq: u8, autopilot_heartbeat: bool) -> Verdict {
        match self.vehicle {
            Some((vehicle, address)) => {
                if sender.system == vehicle.system && from == address {
                    if sender.component == vehicle.component {
                        self.loss.observe(seq);
                    }
                    Verdict::Vehicle
                } else {
                    self.refused += 1;
                    Verdict::Refused
                }
            }
            None => {
                let wanted = self.wanted.is_none_or(|(system, component)| {
                    system == sender.system && component.is_none_or(|c| c == sender.component)
                });
                if autopilot_heartbeat && wanted {
                    self.vehicle = Some((sender, from));
                    self.loss.observe(seq);
                    Verdict::Adopted
                } else if self.wanted.is_some() && !wanted {
                    self.refused += 1;
                    Verdict::Refused
                } else {
                    Verdict::Waiting
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_are_losses_across_the_wrap_and_repeats_are_not() {
        let mut loss = Loss::default();
        assert_eq!(loss.observe(250), Step::Next { lost: 0 });
        assert_eq!(loss.observe(251), Step::Next { lost: 0 });
        assert_eq!(loss.observe(2), Step::Next { lost: 6 }, "252..=255, 0, 1 missing");
        assert_eq!(loss.observe(2), Step::Late, "a repeat");
        assert_eq!(loss.observe(254), Step::Late, "late, from before the wrap");
        assert_eq!((loss.received, loss.lost, loss.late), (3, 6, 2));
        assert!((loss.fraction() - 6.0 / 9.0).abs() < 1e-12);
    }

    #[test]
    fn only_the_first_autopilot_at_its_address_is_believed() {
        let vehicle: SocketAddr = "127.0.0.1:14580".parse().unwrap();
        let other: SocketAddr = "127.0.0.2:14580".parse().unwrap();
        let px4 = Sender { system: 1, component: 1 };
        let mut b = Believe::new(None);
        assert_eq!(b.judge(vehicle, Sender { system: 1, component: 190 }, 0, false), Verdict::Waiting);
        assert_eq!(b.judge(vehicle, px4, 7, true), Verdict::Adopted);
        assert_eq!(b.judge(vehicle, px4, 8, false), Verdict::Vehicle);
        // Its camera component is the vehicle too, with a sequence of its own.
        assert_eq!(b.judge(vehicle, Sender { system: 1, component: 100 }, 200, false), Verdict::Vehicle);
        // A second vehicle, and the same id from another address, are refused.
        assert_eq!(b.judge(vehicle, Sender { system: 2, component: 1 }, 9, true), Verdict::Refused);
        assert_eq!(b.judge(other, px4, 9, true), Verdict::Refused);
        assert_eq!(b.refused, 2);
        assert_eq!((b.loss.received, b.loss.lost), (2, 0));
        assert_eq!(b.vehicle(), Some((px4, vehicle)));
    }

    #[test]
    fn a_named_target_is_waited_for_and_others_refused() {
        let at: SocketAddr = "[::1]:14550".parse().unwrap();
        let mut b = Believe::new(Some((3, None)));
        assert_eq!(b.judge(at, Sender { system: 1, component: 1 }, 0, true), Verdict::Refused);
        assert_eq!(b.judge(at, Sender { system: 3, component: 1 }, 0, true), Verdict::Adopted);
        let mut b = Believe::new(Some((3, Some(2))));
        assert_eq!(b.judge(at, Sender { system: 3, component: 1 }, 0, true), Verdict::Refused);
        assert_eq!(b.judge(at, Sender { system: 3, component: 2 }, 0, true), Verdict::Adopted);
    }
}
