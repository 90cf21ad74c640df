//! Pilot input: devices behind [`pilot::PilotInput`] (a gamepad through gilrs, the keyboard),
//! stick shaping, the input gate's stale/disconnect rules, and [`Pilot`], which turns the
//! device in use into a stick report and confirmed requests. [`PilotReader`] reads it on a
//! thread of its own at 100 Hz and sends the control loop each report at once, so the stick
//! reaches the vehicle within a control period whatever the window's frame rate: a slow or
//! stalled window never makes the input gate call a live stick stale.

pub mod gamepad;
pub mod gate;
pub mod keyboard;
pub mod pilot;
pub mod shaping;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use gate::{Edge, HoldToConfirm};
use pilot::{InputSample, PilotInput, PilotLimits, ShapedSticks, Shaping, SPEED_SCALES};

use super::protocol::{StickReport, ToControl};
use crate::flight::Request;

/// How often the reader polls the devices.
pub const READ_PERIOD: Duration = Duration::from_millis(10);

/// Hold time that confirms a take-off or a landing.
pub const CONFIRM_HOLD_S: f64 = 1.0;
/// Hold time of the emergency stop: long enough not to be a brush, short enough to be quick.
pub const EMERGENCY_HOLD_S: f64 = 0.3;

/// One frame's worth of pilot input.
#[derive(Debug, Clone, PartialEq)]
pub struct PilotFrame {
    /// The raw reading.
    pub sample: InputSample,
    /// After deadzone and expo.
    pub shaped: ShapedSticks,
    /// For the control loop.
    pub report: StickReport,
    /// Requests confirmed this frame.
    pub requests: Vec<Request>,
    /// The assist toggle was pressed.
    pub toggle_assist: bool,
}

/// The devices and the console's reading of them.
pub struct Pilot {
    /// The gamepad backend.
    pub gamepad: gamepad::GamepadInput,
    /// The keyboard backend.
    pub keyboard: keyboard::KeyboardInput,
    /// Deadzones and expo (the settings panel edits them).
    pub shaping: Shaping,
    /// Full-stick rates.
    pub limits: PilotLimits,
    /// Index into [`SPEED_SCALES`].
    pub scale_index: usize,
    takeoff: HoldToConfirm,
    land: HoldToConfirm,
    emergency: HoldToConfirm,
    assist_edge: Edge,
    slower_edge: Edge,
    faster_edge: Edge,
}

impl Pilot {
    /// Both backends, full speed scale.
    pub fn new(limits: PilotLimits) -> Self {
        Self {
            gamepad: gamepad::GamepadInput::new(),
            keyboard: keyboard::KeyboardInput::default(),
            shaping: Shaping::default(),
            limits,
            scale_index: SPEED_SCALES.len() - 1,
            takeoff: HoldToConfirm::new(CONFIRM_HOLD_S),
            land: HoldToConfirm::new(CONFIRM_HOLD_S),
            emergency: HoldToConfirm::new(EMERGENCY_HOLD_S),
            assist_edge: Edge::default(),
            slower_edge: Edge::default(),
            faster_edge: Edge::default(),
        }
    }

    /// The speed scale in use.
    pub fn scale(&self) -> f64 {
        SPEED_SCALES[self.scale_index.min(SPEED_SCALES.len() - 1)]
    }

    /// Hold progress of take-off, landing and emergency, for the on-screen indicators.
    pub fn hold_progress(&self, now_s: f64) -> [f32; 3] {
        [self.takeoff.progress(now_s), self.land.progress(now_s), self.emergency.progress(now_s)]
    }

    /// Reads the device in use (the gamepad when one is connected, else the keyboard). The
    /// on-screen hold buttons (`screen_holds`: take-off, land) count as the pad's buttons.
    pub fn frame(&mut self, now_s: f64, screen_holds: [bool; 2]) -> PilotFrame {
        let pad = self.gamepad.poll(now_s);
        let sample = if pad.connected { pad } else { self.keyboard.poll(now_s) };
        self.read(sample, now_s, screen_holds)
    }

    /// The pure part of [`Pilot::frame`], for a given reading.
    pub fn read(&mut self, sample: InputSample, now_s: f64, screen_holds: [bool; 2]) -> PilotFrame {
        let b = sample.buttons;
        let mut requests = Vec::new();
        if self.emergency.update(b.emergency, now_s) {
            requests.push(Request::Emergency);
        }
        if self.takeoff.update(b.takeoff || screen_holds[0], now_s) {
            requests.push(Request::Takeoff);
        }
        if self.land.update(b.land || screen_holds[1], now_s) {
            requests.push(Request::Land);
        }
        let (slower, faster) = (self.slower_edge.rising(b.slower), self.faster_edge.rising(b.faster));
        self.scale_index = pilot::step_scale(self.scale_index, slower, faster);
        let toggle_assist = self.assist_edge.rising(b.assist_toggle);
        let shaped = self.shaping.shape(&sample.sticks);
        let report = StickReport {
            command: shaped.command(&self.limits, self.scale()),
            connected: sample.connected,
            centred: self.shaping.centred(&sample.sticks),
            stamp_s: sample.stamp_s,
        };
        PilotFrame { sample, shaped, report, requests, toggle_assist }
    }
}

/// What the reader shares with the window.
struct Shared {
    latest: PilotFrame,
    screen_holds: [bool; 2],
    assist_toggles: u32,
}

/// The devices read on their own thread (see the module's doc).
pub struct PilotReader {
    pilot: Arc<Mutex<Pilot>>,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding the lock leaves plain data behind; reading it on is safe.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl PilotReader {
    /// Starts reading `pilot` every [`READ_PERIOD`] on the console clock `epoch`, sending each
    /// stick report and confirmed request to `to`; stops when the receiver goes or on drop.
    pub fn start(mut pilot: Pilot, epoch: Instant, to: SyncSender<ToControl>) -> std::io::Result<Self> {
        let first = pilot.frame(epoch.elapsed().as_secs_f64(), [false; 2]);
        let pilot = Arc::new(Mutex::new(pilot));
        let shared = Arc::new(Mutex::new(Shared { latest: first, screen_holds: [false; 2], assist_toggles: 0 }));
        let stop = Arc::new(AtomicBool::new(false));
        let (p, s, halt) = (Arc::clone(&pilot), Arc::clone(&shared), Arc::clone(&stop));
        let thread = std::thread::Builder::new().name("pilot".into()).spawn(move || {
            while !halt.load(Ordering::Relaxed) {
                let holds = lock(&s).screen_holds;
                let frame = lock(&p).frame(epoch.elapsed().as_secs_f64(), holds);
                let messages = std::iter::once(ToControl::Stick(frame.report))
                    .chain(frame.requests.iter().map(|r| ToControl::Request(*r)));
                for m in messages {
                    // A full queue drops this report (the next comes in 10 ms); a gone
                    // receiver ends the reader.
                    if let Err(TrySendError::Disconnected(_)) = to.try_send(m) {
                        return;
                    }
                }
                let mut shared = lock(&s);
                shared.assist_toggles += u32::from(frame.toggle_assist);
                shared.latest = frame;
                drop(shared);
                std::thread::sleep(READ_PERIOD);
            }
        })?;
        Ok(Self { pilot, shared, stop, thread: Some(thread) })
    }

    /// The devices and settings, for the panels and the window's key events.
    pub fn pilot(&self) -> MutexGuard<'_, Pilot> {
        lock(&self.pilot)
    }

    /// The newest reading.
    pub fn latest(&self) -> PilotFrame {
        lock(&self.shared).latest.clone()
    }

    /// Tells the reader whether the on-screen take-off and landing buttons are held.
    pub fn set_screen_holds(&self, holds: [bool; 2]) {
        lock(&self.shared).screen_holds = holds;
    }

    /// Presses of the assist toggle since the last call.
    pub fn take_assist_toggles(&self) -> u32 {
        std::mem::take(&mut lock(&self.shared).assist_toggles)
    }
}

impl Drop for PilotReader {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            // A panic in the reader was reported by the panic hook; a drop cannot pass it on.
            thread.join().ok();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pilot::{Buttons, RawSticks};

    fn pilot() -> Pilot {
        Pilot::new(PilotLimits { max_speed_mps: 2.0, max_climb_mps: 1.0, max_yaw_rate_rps: 1.0 })
    }

    fn sample(buttons: Buttons, right_y: f32, t: f64) -> InputSample {
        InputSample {
            sticks: RawSticks { right_y, ..Default::default() },
            buttons,
            connected: true,
            device: "test".into(),
            stamp_s: t,
        }
    }

    #[test]
    fn holds_confirm_requests_and_presses_step_the_scale() {
        let mut p = pilot();
        let a = Buttons { takeoff: true, ..Default::default() };
        assert!(p.read(sample(a, 0.0, 0.0), 0.0, [false; 2]).requests.is_empty());
        assert_eq!(p.read(sample(a, 0.0, 1.0), 1.0, [false; 2]).requests, vec![Request::Takeoff]);
        let start = Buttons { emergency: true, ..Default::default() };
        p.read(sample(start, 0.0, 1.1), 1.1, [false; 2]);
        assert_eq!(p.read(sample(start, 0.0, 1.45), 1.45, [false; 2]).requests, vec![Request::Emergency]);
        let lb = Buttons { slower: true, ..Default::default() };
        p.read(sample(lb, 0.0, 2.0), 2.0, [false; 2]);
        p.read(sample(lb, 0.0, 2.1), 2.1, [false; 2]);
        assert_eq!(p.scale(), 0.75, "one press, one step, however long it is held");
        let f = p.read(sample(Buttons::default(), 1.0, 2.2), 2.2, [false; 2]);
        assert!((f.report.command.velocity_body_mps.x - 1.5).abs() < 1e-6, "{:?}", f.report);
        assert!(!f.report.centred);
    }

    #[test]
    fn the_screen_button_holds_like_the_pad() {
        let mut p = pilot();
        p.read(sample(Buttons::default(), 0.0, 0.0), 0.0, [false, true]);
        assert_eq!(p.read(sample(Buttons::default(), 0.0, 1.0), 1.0, [false, true]).requests, vec![Request::Land]);
    }
}
