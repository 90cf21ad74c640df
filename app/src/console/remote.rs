//! What a live view's clients may do in the console (`log::live`'s hooks): in a flight, change
//! the assist's settings and, with `--foxglove-teleop`, fly the vehicle from a Twist; in a
//! replay, drive the player from Foxglove's playback bar. Both only
//! put a message in the control loop's inbox, without waiting: the server's task never blocks
//! on the loop, and the loop treats a client's demand as it treats the stick's (its own input
//! gate, stale after 200 ms, re-centre to resume).

use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Mutex, PoisonError};
use std::time::Instant;

use assist::AssistConfig;
use nalgebra::Vector3;

use super::input::pilot::{PilotCommand, PilotLimits};
use super::protocol::{RemoteStick, ReplayCommand, StickReport, ToControl};
use crate::flight::Request;
use crate::log::convert::seconds;
use crate::log::live::{FlightRequests, Player, PlayerState, SettingsControl, Teleop, TwistDemand};

/// Below this, a Twist's every component counts as centred (m/s and rad/s).
const CENTRED: f64 = 1e-3;

/// A live view's clients, seen from the console.
pub struct RemoteClients {
    to_control: SyncSender<ToControl>,
    epoch: Instant,
    limits: PilotLimits,
}

impl RemoteClients {
    /// Clients whose changes go to the loop behind `to_control`, on its clock `epoch`; a
    /// Twist is clamped to the pilot's `limits`.
    pub fn new(to_control: SyncSender<ToControl>, epoch: Instant, limits: PilotLimits) -> Self {
        Self { to_control, epoch, limits }
    }

    fn send(&self, message: ToControl) {
        send(&self.to_control, message);
    }

    /// The stick report a Twist stands for.
    pub fn stick(&self, demand: TwistDemand) -> StickReport {
        let [x, y, z] = demand.linear_mps;
        let horizontal = Vector3::new(x, y, 0.0);
        let speed = horizontal.norm();
        let horizontal = if speed > self.limits.max_speed_mps {
            horizontal * (self.limits.max_speed_mps / speed)
        } else {
            horizontal
        };
        let climb = z.clamp(-self.limits.max_climb_mps, self.limits.max_climb_mps);
        let yaw = demand.yaw_rate_rps.clamp(-self.limits.max_yaw_rate_rps, self.limits.max_yaw_rate_rps);
        let centred = x.abs() < CENTRED && y.abs() < CENTRED && z.abs() < CENTRED && yaw.abs() < CENTRED;
        StickReport {
            command: PilotCommand {
                velocity_body_mps: Vector3::new(horizontal.x, horizontal.y, climb),
                yaw_rate_rps: yaw,
            },
            connected: true,
            centred,
            stamp_s: self.epoch.elapsed().as_secs_f64(),
        }
    }
}

impl SettingsControl for RemoteClients {
    fn apply(&self, config: AssistConfig) {
        self.send(ToControl::Config(Box::new(config)));
    }
}

impl FlightRequests for RemoteClients {
    fn request(&self, request: Request) {
        self.send(ToControl::Request(request));
    }
}

impl Teleop for RemoteClients {
    fn twist(&self, client: u32, demand: TwistDemand) {
        self.send(ToControl::Remote(RemoteStick { client, stick: self.stick(demand) }));
    }

    fn gone(&self, client: u32) {
        let stick = StickReport { stamp_s: self.epoch.elapsed().as_secs_f64(), ..StickReport::default() };
        self.send(ToControl::Remote(RemoteStick { client, stick }));
    }
}

/// Puts `message` in the driver's inbox without waiting.
fn send(to: &SyncSender<ToControl>, message: ToControl) {
    match to.try_send(message) {
        Ok(()) => {}
        // The driver reads its inbox every cycle; a full one means this is the least of it.
        Err(TrySendError::Full(_)) => tracing::warn!("the driver's inbox is full: a live client's message is dropped"),
        Err(TrySendError::Disconnected(_)) => {}
    }
}

/// Where the replay's player stands, as it last said (the playback hook answers from it).
#[derive(Default)]
pub struct SharedPlayer(Mutex<Option<PlayerState>>);

impl SharedPlayer {
    /// The player's state now.
    pub fn set(&self, state: PlayerState) {
        *self.0.lock().unwrap_or_else(PoisonError::into_inner) = Some(state);
    }

    fn get(&self) -> Option<PlayerState> {
        *self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// Foxglove's playback bar, driving the replay's player.
pub struct RemotePlayer {
    to_player: SyncSender<ToControl>,
    shared: std::sync::Arc<SharedPlayer>,
    speeds: (f64, f64),
}

impl RemotePlayer {
    /// A bar driving the player behind `to_player`, which publishes its state to `shared`;
    /// speeds are held to `speeds` (the player's slowest and fastest).
    pub fn new(to_player: SyncSender<ToControl>, shared: std::sync::Arc<SharedPlayer>, speeds: (f64, f64)) -> Self {
        Self { to_player, shared, speeds }
    }
}

impl Player for RemotePlayer {
    fn request(&self, playing: bool, speed: f64, seek_ns: Option<u64>) -> PlayerState {
        let speed = if speed.is_finite() { speed.clamp(self.speeds.0, self.speeds.1) } else { 1.0 };
        send(&self.to_player, ToControl::Replay(ReplayCommand::Speed(speed)));
        if let Some(t) = seek_ns {
            send(&self.to_player, ToControl::Replay(ReplayCommand::Seek(seconds(t))));
        }
        send(&self.to_player, ToControl::Replay(ReplayCommand::Play(playing)));
        let now = self.shared.get();
        PlayerState { playing, ended: false, time_ns: seek_ns.or(now.map(|s| s.time_ns)).unwrap_or(0), speed }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clients() -> RemoteClients {
        let (tx, _rx) = std::sync::mpsc::sync_channel(1);
        RemoteClients::new(
            tx,
            Instant::now(),
            PilotLimits { max_speed_mps: 2.0, max_climb_mps: 1.0, max_yaw_rate_rps: 1.5 },
        )
    }

    #[test]
    fn the_playback_bar_asks_the_player_for_what_it_can_do() {
        let (tx, rx) = std::sync::mpsc::sync_channel(8);
        let shared = std::sync::Arc::new(SharedPlayer::default());
        shared.set(PlayerState { playing: false, ended: false, time_ns: 5_000_000_000, speed: 1.0 });
        let bar = RemotePlayer::new(tx, shared, (0.25, 8.0));
        let s = bar.request(true, 20.0, None);
        assert_eq!((s.playing, s.speed, s.time_ns), (true, 8.0, 5_000_000_000));
        let asked: Vec<_> = rx.try_iter().collect();
        assert!(matches!(
            asked[..],
            [ToControl::Replay(ReplayCommand::Speed(8.0)), ToControl::Replay(ReplayCommand::Play(true))]
        ));
        let s = bar.request(false, 0.5, Some(2_500_000_000));
        assert_eq!((s.playing, s.speed, s.time_ns), (false, 0.5, 2_500_000_000));
        assert!(rx.try_iter().any(|m| matches!(m, ToControl::Replay(ReplayCommand::Seek(t)) if t == 2.5)));
    }

    #[test]
    fn a_twist_is_clamped_to_the_pilots_limits_and_zero_is_centred() {
        let c = clients();
        let s = c.stick(TwistDemand { linear_mps: [3.0, 4.0, -5.0], yaw_rate_rps: 9.0 });
        let v = s.command.velocity_body_mps;
        assert!((v.x - 1.2).abs() < 1e-12 && (v.y - 1.6).abs() < 1e-12, "{v}");
        assert_eq!(v.z, -1.0);
        assert_eq!(s.command.yaw_rate_rps, 1.5);
        assert!(s.connected && !s.centred);
        assert!(c.stick(TwistDemand::default()).centred);
    }
}
