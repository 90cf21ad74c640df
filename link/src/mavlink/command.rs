//! The MAVLink command protocol as a ground station runs it: a `COMMAND_LONG` waits for its
//! `COMMAND_ACK`; without one it is sent again with `confirmation` one higher, up to
//! [`MAX_ATTEMPTS`] times [`ACK_TIMEOUT_S`] apart; `MAV_RESULT_IN_PROGRESS` keeps it waiting
//! (longer, [`PROGRESS_TIMEOUT_S`]); any other result ends it. One command is in flight at a
//! time, as QGroundControl and MAVSDK do for a vehicle; a second waits its turn. Pure: the
//! caller passes the clock and sends what it is told.

use std::collections::VecDeque;

/// How long to wait for an ACK before sending again.
pub const ACK_TIMEOUT_S: f64 = 0.5;
/// How long an in-progress command may stay silent.
pub const PROGRESS_TIMEOUT_S: f64 = 3.0;
/// Sends of one command before it counts as timed out.
pub const MAX_ATTEMPTS: u8 = 3;

/// `MAV_RESULT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AckResult {
    /// 0: done.
    Accepted,
    /// 1: valid, but not now (try later).
    TemporarilyRejected,
    /// 2: refused.
    Denied,
    /// 3: not supported.
    Unsupported,
    /// 4: tried and failed.
    Failed,
    /// 5: still running.
    InProgress,
    /// 6: cancelled.
    Cancelled,
    /// Any other value.
    Other(u8),
}

impl AckResult {
    /// From the wire value.
    pub fn from_wire(value: u8) -> Self {
        match value {
            0 => Self::Accepted,
            1 => Self::TemporarilyRejected,
            2 => Self::Denied,
            3 => Self::Unsupported,
            4 => Self::Failed,
            5 => Self::InProgress,
            6 => Self::Cancelled,
            v => Self::Other(v),
        }
    }
}

impl std::fmt::Display for AckResult {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Accepted => f.write_str("accepted"),
            Self::TemporarilyRejected => f.write_str("temporarily rejected"),
            Self::Denied => f.write_str("denied"),
            Self::Unsupported => f.write_str("unsupported"),
            Self::Failed => f.write_str("failed"),
            Self::InProgress => f.write_str("in progress"),
            Self::Cancelled => f.write_str("cancelled"),
            Self::Other(v) => write!(f, "result {v}"),
        }
    }
}

/// What the caller is to do or show.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandEvent {
    /// Send `COMMAND_LONG` `command` with this `confirmation`.
    Send {
        /// `MAV_CMD`.
        command: u16,
        /// 0 on the first send, then 1, 2, ...
        confirmation: u8,
    },
    /// The vehicle did it.
    Accepted {
        /// `MAV_CMD`.
        command: u16,
    },
    /// The vehicle answered otherwise (show the result).
    Refused {
        /// `MAV_CMD`.
        command: u16,
        /// Its answer.
        result: AckResult,
    },
    /// No answer after every attempt.
    TimedOut {
        /// `MAV_CMD`.
        command: u16,
        /// Sends made.
        attempts: u8,
    },
}

#[derive(Debug, Clone, Copy)]
struct InFlight {
    command: u16,
    attempts: u8,
    deadline_s: f64,
}

/// Commands in flight and waiting.
#[derive(Debug, Clone, Default)]
pub struct Commands {
    in_flight: Option<InFlight>,
    queue: VecDeque<u16>,
}

impl Commands {
    /// Asks for `command`; sends it now if nothing is in flight.
    pub fn request(&mut self, command: u16, now_s: f64) -> Option<CommandEvent> {
        self.queue.push_back(command);
        self.next(now_s)
    }

    fn next(&mut self, now_s: f64) -> Option<CommandEvent> {
        if self.in_flight.is_some() {
            return None;
        }
        let command = self.queue.pop_front()?;
        self.in_flight = Some(InFlight { command, attempts: 1, deadline_s: now_s + ACK_TIMEOUT_S });
        Some(CommandEvent::Send { command, confirmation: 0 })
    }

    /// Whether a command is in flight.
    pub fn busy(&self) -> bool {
        self.in_flight.is_some()
    }

    /// The clock moved on: a resend, a timeout, or the next waiting command.
    pub fn poll(&mut self, now_s: f64) -> Vec<CommandEvent> {
        let mut events = Vec::new();
        if let Some(f) = &mut self.in_flight {
            if now_s >= f.deadline_s {
                if f.attempts < MAX_ATTEMPTS {
                    events.push(CommandEvent::Send { command: f.command, confirmation: f.attempts });
                    f.attempts += 1;
                    f.deadline_s = now_s + ACK_TIMEOUT_S;
                } else {
                    events.push(CommandEvent::TimedOut { command: f.command, attempts: f.attempts });
                    self.in_flight = None;
                }
            }
        }
        events.extend(self.next(now_s));
        events
    }

    /// A `COMMAND_ACK` arrived; an ACK for another command than the one in flight is ignored
    /// (a late answer to one already given up on).
    pub fn ack(&mut self, command: u16, result: u8, now_s: f64) -> Vec<CommandEvent> {
        let Some(f) = &mut self.in_flight else { return Vec::new() };
        if f.command != command {
            return Vec::new();
        }
        let result = AckResult::from_wire(result);
        let done = match result {
            AckResult::InProgress => {
                f.deadline_s = now_s + PROGRESS_TIMEOUT_S;
                f.attempts = MAX_ATTEMPTS;
                return Vec::new();
            }
            AckResult::Accepted => CommandEvent::Accepted { command },
            other => CommandEvent::Refused { command, result: other },
        };
        self.in_flight = None;
        let mut events = vec![done];
        events.extend(self.next(now_s));
        events
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ARM: u16 = 400;
    const TAKEOFF: u16 = 22;

    #[test]
    fn an_unanswered_command_is_sent_three_times_then_times_out() {
        let mut c = Commands::default();
        assert_eq!(c.request(ARM, 0.0), Some(CommandEvent::Send { command: ARM, confirmation: 0 }));
        assert!(c.poll(0.4).is_empty());
        assert_eq!(c.poll(0.5), vec![CommandEvent::Send { command: ARM, confirmation: 1 }]);
        assert_eq!(c.poll(1.0), vec![CommandEvent::Send { command: ARM, confirmation: 2 }]);
        assert_eq!(c.poll(1.5), vec![CommandEvent::TimedOut { command: ARM, attempts: 3 }]);
        assert!(!c.busy());
    }

    #[test]
    fn answers_end_the_command_and_the_next_one_goes() {
        let mut c = Commands::default();
        c.request(ARM, 0.0);
        assert_eq!(c.request(TAKEOFF, 0.1), None, "one in flight at a time");
        assert!(c.ack(TAKEOFF, 0, 0.2).is_empty(), "an answer to another command is not this one's");
        assert_eq!(
            c.ack(ARM, 0, 0.2),
            vec![CommandEvent::Accepted { command: ARM }, CommandEvent::Send { command: TAKEOFF, confirmation: 0 }]
        );
        assert_eq!(c.ack(TAKEOFF, 2, 0.3), vec![CommandEvent::Refused { command: TAKEOFF, result: AckResult::Denied }]);
        assert_eq!(AckResult::Denied.to_string(), "denied");
    }

    #[test]
    fn in_progress_waits_longer_without_resending() {
        let mut c = Commands::default();
        c.request(TAKEOFF, 0.0);
        assert!(c.ack(TAKEOFF, 5, 0.1).is_empty());
        assert!(c.poll(2.0).is_empty(), "in progress: no resend");
        assert_eq!(c.poll(3.1), vec![CommandEvent::TimedOut { command: TAKEOFF, attempts: 3 }]);
    }
}
