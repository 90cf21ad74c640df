//! The live view: every flight's frames streamed over the Foxglove WebSocket protocol (the
//! `foxglove` crate's server, subprotocol `foxglove.sdk.v1`), so Foxglove, or any client of the
//! protocol, watches the flight as it happens.
//!
//! The stream has the log's channels, schemas and metadata ([`super::writer::channel_table`])
//! and carries the very bytes the log writer encodes, with the log's time stamps (the vehicle
//! clock, broadcast with the Time capability), so a Foxglove layout made for a log works live.
//!
//! The server runs on a runtime of its own (one worker thread, at background priority), off the
//! control loop: logging a message only queues it for each subscribed client. A client that
//! falls behind loses its oldest queued messages (the crate's bounded queue per client), never a
//! cycle of the vehicle. The crate does not tell us of those losses (0.30 discards its lossy
//! send's result), so what the console counts is what the recorder drops before the stream.
//!
//! Beyond watching, as the driver allows ([`LiveHooks`]):
//! - **Parameters:** every assist setting is a parameter named by its key, as scene files and
//!   `--what-if` name it. A client reads them; in a console flight it sets one, checked by the
//!   one check the assist panel's changes pass (`flight::settings`); a refused value comes back
//!   as an error status with the reason, and the value stays.
//! - **Teleop** (`--foxglove-teleop` only): a client channel whose schema is a Twist
//!   (`geometry_msgs/Twist`, as Foxglove's Teleop panel publishes, JSON) is a pilot input.
//!   With it come two services, `takeoff` and `land` (JSON, `std_srvs/Trigger`'s shape), so a
//!   client can fly a whole flight; the console's own take-off rules apply.
//! - **Playback** (`replay`): the protocol's playback control drives the player.
//!
//! Some channels change seldom ([`LATCHED`]: the assist's settings, the map, the link's status,
//! the flight controller's report); their last message is kept and sent at once to a client
//! that subscribes mid-flight.

use std::collections::BTreeMap;
use std::net::{IpAddr, SocketAddr};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use anyhow::Context as _;
use assist::AssistConfig;
use foxglove::websocket::{
    AnyClient, Capability, ChannelView, Client, ClientChannel, ClientId, GetParametersResponder, Parameter,
    ParameterHandler, ParameterValue, PlaybackCommand, PlaybackControlRequest, PlaybackState, ServerListener,
    SetParametersResponder,
};
use foxglove::{Context, PartialMetadata, RawChannel, WebSocketServerHandle};

use super::topics;
use super::writer::{channel_table, format_metadata};
use crate::flight::record::ConfigJson;
use crate::flight::settings;
use crate::flight::Request;

/// Where the live view listens unless told otherwise.
pub const DEFAULT_ADDRESS: &str = "127.0.0.1:8765";

/// The channels whose last message a new subscriber gets at once.
pub const LATCHED: [&str; 4] = [topics::CONFIG, topics::MAP, topics::STATUS, topics::VEHICLE];

/// Messages queued per client before its oldest are dropped (the crate's rule; the same bound
/// holds its control queue, and a client whose control queue fills is closed). A stuck
/// client's queue holds the newest 256 messages, about half a second of the stream of which a
/// twentieth are clouds, so its memory is a few clouds'; the time at 20 Hz fills the control
/// queue in about 12 s.
const CLIENT_BACKLOG: usize = 256;

/// How long closing waits for the clients.
const STOP_WAIT: Duration = Duration::from_secs(1);

/// How the live view is served.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveOptions {
    /// The address to listen on.
    pub address: SocketAddr,
}

impl LiveOptions {
    /// Whether only this machine can connect.
    pub fn is_loopback(&self) -> bool {
        self.address.ip().is_loopback()
    }
}

/// What the console shows of the live view: where it listens and who is connected.
#[derive(Debug, Clone)]
pub struct LiveView {
    clients: Arc<AtomicUsize>,
    address: SocketAddr,
}

impl LiveView {
    /// The address the server listens on (with the port it got, when asked for port 0).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.clients.load(Ordering::Relaxed)
    }

    /// The address as Foxglove's "Open connection" dialog takes it.
    pub fn url(&self) -> String {
        format!("ws://{}", self.address)
    }
}

/// The live view as the status bar shows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveReport {
    /// `ws://HOST:PORT`.
    pub url: String,
    /// Clients connected.
    pub clients: usize,
    /// Messages dropped before they reached the stream because its writer fell behind (point
    /// clouds first), so far.
    pub dropped: u64,
}

/// Changes the flight's assist settings for a client.
pub trait SettingsControl: Send + Sync {
    /// Flies `config` from the next cycle on; it has passed `flight::settings::check`.
    fn apply(&self, config: AssistConfig);
}

/// A client's velocity demand, as a Twist carries it: body frame, forward, left and up in m/s,
/// and the yaw rate in rad/s (counter-clockwise seen from above).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TwistDemand {
    /// `linear.x, linear.y, linear.z`.
    pub linear_mps: [f64; 3],
    /// `angular.z`.
    pub yaw_rate_rps: f64,
}

/// Flies the vehicle from a client's Twists.
pub trait Teleop: Send + Sync {
    /// A Twist from client `client`.
    fn twist(&self, client: u32, demand: TwistDemand);
    /// Client `client`'s Twist channel went away (unadvertised, or the client left).
    fn gone(&self, client: u32);
}

/// Take-off and landing for a client (the teleop services).
pub trait FlightRequests: Send + Sync {
    /// Asks the flight for `request`; the console's rules for it apply as for the pilot.
    fn request(&self, request: Request);
}

/// Where a replay's player stands, as the playback bar shows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlayerState {
    /// Playing (else paused, or at the end).
    pub playing: bool,
    /// At the log's end.
    pub ended: bool,
    /// Log time shown, ns.
    pub time_ns: u64,
    /// Speed, times real time.
    pub speed: f64,
}

/// Drives a replay's player for a client.
pub trait Player: Send + Sync {
    /// Play or pause at `speed`, after seeking to `seek_ns` if given; returns where the player
    /// will stand.
    fn request(&self, playing: bool, speed: f64, seek_ns: Option<u64>) -> PlayerState;
}

/// What clients may do beyond watching; each is off unless given.
#[derive(Clone, Default)]
pub struct LiveHooks {
    /// Setting the assist's parameters (without it they are read-only).
    pub settings: Option<Arc<dyn SettingsControl>>,
    /// Flying from a client's Twist (`--foxglove-teleop`).
    pub teleop: Option<Arc<dyn Teleop>>,
    /// The `takeoff` and `land` services (`--foxglove-teleop`).
    pub flight: Option<Arc<dyn FlightRequests>>,
    /// A replay's player, with the log's time range in ns.
    pub player: Option<(Arc<dyn Player>, (u64, u64))>,
}

/// The latched channels' last messages, and the channels to resend them on.
struct Latch {
    channels: BTreeMap<&'static str, Arc<RawChannel>>,
    last: Mutex<BTreeMap<&'static str, (u64, Vec<u8>)>>,
    clients: Arc<AtomicUsize>,
    /// The settings flown now (from `/assist/config`, and from a client's accepted change).
    settings: Mutex<Option<AssistConfig>>,
    hooks: LiveHooks,
    /// Client channels that carry Twists: (client, channel id).
    twists: Mutex<Vec<(ClientId, u32)>>,
}

impl Latch {
    fn current(&self) -> Option<AssistConfig> {
        self.settings.lock().unwrap_or_else(PoisonError::into_inner).clone()
    }

    fn parameters(&self, names: &[String]) -> Vec<Parameter> {
        let Some(config) = self.current() else { return Vec::new() };
        let table = match settings::table(&config) {
            Ok(t) => t,
            Err(e) => {
                tracing::warn!("live view parameters: {e:#}");
                return Vec::new();
            }
        };
        table
            .into_iter()
            .filter(|(k, _)| names.is_empty() || names.contains(k))
            .filter_map(|(k, v)| parameter(k, v))
            .collect()
    }
}

/// A setting as a parameter (a number stays a float64 even when whole).
fn parameter(name: String, value: toml::Value) -> Option<Parameter> {
    Some(match value {
        toml::Value::Float(f) => Parameter::float64(name, f),
        toml::Value::Integer(i) => Parameter::integer(name, i),
        toml::Value::Boolean(b) => Parameter::bool(name, b),
        toml::Value::String(s) => Parameter::string(name, s),
        _ => return None,
    })
}

/// A parameter's value as a setting's.
fn setting_value(name: &str, value: &ParameterValue) -> Result<toml::Value, String> {
    Ok(match value {
        ParameterValue::Float64(f) => toml::Value::Float(*f),
        ParameterValue::Integer(i) => toml::Value::Integer(*i),
        ParameterValue::Bool(b) => toml::Value::Boolean(*b),
        ParameterValue::String(s) => toml::Value::String(s.clone()),
        ParameterValue::Array(_) | ParameterValue::Dict(_) => {
            return Err(format!("{name}: an assist setting is a number, a switch or a word, not a list"))
        }
    })
}

impl ParameterHandler for Latch {
    fn get(
        &self,
        _client: AnyClient,
        names: Vec<String>,
        _request_id: Option<String>,
        responder: GetParametersResponder,
    ) {
        responder.respond(self.parameters(&names));
    }

    fn set(
        &self,
        client: AnyClient,
        parameters: Vec<Parameter>,
        _request_id: Option<String>,
        responder: SetParametersResponder,
    ) {
        let names: Vec<String> = parameters.iter().map(|p| p.name.clone()).collect();
        let outcome = (|| {
            let control = self.hooks.settings.as_ref().ok_or_else(|| {
                "the assist settings are read-only here: a console flight (`fly`) takes changes; \
                 a log's can be tried with `replay --what-if`"
                    .to_owned()
            })?;
            let config = self.current().ok_or_else(|| "no settings have been flown yet".to_owned())?;
            let mut changes = Vec::new();
            for p in &parameters {
                let value = p.value.as_ref().ok_or_else(|| format!("{}: a setting cannot be unset", p.name))?;
                changes.push((p.name.clone(), setting_value(&p.name, value)?));
            }
            let changed = settings::with_all(&config, changes).map_err(|e| format!("{e:#}"))?;
            control.apply(changed.clone());
            *self.settings.lock().unwrap_or_else(PoisonError::into_inner) = Some(changed);
            Ok::<(), String>(())
        })();
        if let Err(reason) = outcome {
            client.send_error(format!("refused: {reason}"));
        }
        // Either way the client hears the values that now hold.
        responder.respond(self.parameters(&names));
    }
}

/// A Twist in JSON: `{"linear": {"x", "y", "z"}, "angular": {"x", "y", "z"}}`.
fn parse_twist(payload: &[u8]) -> Result<TwistDemand, String> {
    let v: serde_json::Value = serde_json::from_slice(payload).map_err(|e| format!("not JSON: {e}"))?;
    let component = |part: &str, axis: &str| -> Result<f64, String> {
        match v.get(part).and_then(|p| p.get(axis)) {
            None => Ok(0.0),
            Some(x) => {
                x.as_f64().filter(|x| x.is_finite()).ok_or_else(|| format!("{part}.{axis} is not a finite number"))
            }
        }
    };
    Ok(TwistDemand {
        linear_mps: [component("linear", "x")?, component("linear", "y")?, component("linear", "z")?],
        yaw_rate_rps: component("angular", "z")?,
    })
}

/// Whether a client channel carries Twists we can read.
fn is_twist(channel: &ClientChannel) -> bool {
    channel.encoding == "json" && channel.schema_name.rsplit(['/', '.']).next() == Some("Twist")
}

impl ServerListener for Latch {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let topic = channel.topic();
        let Some(raw) = self.channels.get(topic) else { return };
        let last = self.last.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some((time_ns, bytes)) = last.get(topic) {
            raw.log_with_meta_to_sink(bytes, PartialMetadata { log_time: Some(*time_ns) }, client.sink_id());
        }
    }

    fn on_client_connect(&self) {
        self.clients.fetch_add(1, Ordering::Relaxed);
    }

    fn on_client_disconnect(&self) {
        self.clients.fetch_sub(1, Ordering::Relaxed);
    }

    fn on_client_advertise(&self, client: Client, channel: &ClientChannel) {
        if !is_twist(channel) {
            client.send_status(foxglove::websocket::Status::warning(format!(
                "{}: only Twists (JSON, as the Teleop panel publishes) are taken, not {} in {}",
                channel.topic, channel.schema_name, channel.encoding
            )));
            return;
        }
        if self.hooks.teleop.is_none() {
            client.send_status(foxglove::websocket::Status::warning(format!(
                "{}: teleop is off; the console takes Twists only when started with --foxglove-teleop",
                channel.topic
            )));
            return;
        }
        self.twists.lock().unwrap_or_else(PoisonError::into_inner).push((client.id(), u32::from(channel.id)));
    }

    fn on_client_unadvertise(&self, client: Client, channel: &ClientChannel) {
        let mut twists = self.twists.lock().unwrap_or_else(PoisonError::into_inner);
        let before = twists.len();
        twists.retain(|(c, id)| !(*c == client.id() && *id == u32::from(channel.id)));
        let still = twists.iter().any(|(c, _)| *c == client.id());
        if twists.len() != before && !still {
            if let Some(teleop) = &self.hooks.teleop {
                teleop.gone(u32::from(client.id()));
            }
        }
    }

    fn on_message_data(&self, client: Client, channel: &ClientChannel, payload: &[u8]) {
        let Some(teleop) = &self.hooks.teleop else { return };
        let known = self
            .twists
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .iter()
            .any(|(c, id)| *c == client.id() && *id == u32::from(channel.id));
        if !known {
            return;
        }
        match parse_twist(payload) {
            Ok(demand) => teleop.twist(u32::from(client.id()), demand),
            Err(e) => client.send_status(foxglove::websocket::Status::error(format!("{}: {e}", channel.topic))),
        }
    }

    fn on_playback_control_request(&self, request: PlaybackControlRequest) -> Option<PlaybackState> {
        let (player, _) = self.hooks.player.as_ref()?;
        let playing = request.playback_command == PlaybackCommand::Play;
        let state = player.request(playing, f64::from(request.playback_speed), request.seek_time);
        Some(playback_state(&state, request.seek_time.is_some(), Some(request.request_id)))
    }
}

/// The `takeoff` and `land` services: an empty JSON request, a `{success, message}` answer.
fn flight_services(flight: &Arc<dyn FlightRequests>) -> Vec<foxglove::websocket::service::Service> {
    use foxglove::websocket::service::{Service, ServiceSchema};
    [("takeoff", Request::Takeoff), ("land", Request::Land)]
        .into_iter()
        .map(|(name, request)| {
            let flight = Arc::clone(flight);
            Service::builder(name, ServiceSchema::new("std_srvs/Trigger")).handler_fn(move |_call| {
                flight.request(request);
                let answer = serde_json::json!({
                    "success": true,
                    "message": format!("{name} asked; the console's status bar says what the vehicle does"),
                });
                Ok::<Vec<u8>, String>(answer.to_string().into_bytes())
            })
        })
        .collect()
}

/// The protocol's playback state of `state`.
fn playback_state(state: &PlayerState, did_seek: bool, request_id: Option<String>) -> PlaybackState {
    use foxglove::websocket::PlaybackStatus;
    let status = match (state.ended, state.playing) {
        (true, _) => PlaybackStatus::Ended,
        (false, true) => PlaybackStatus::Playing,
        (false, false) => PlaybackStatus::Paused,
    };
    PlaybackState { status, current_time: state.time_ns, playback_speed: state.speed as f32, did_seek, request_id }
}

/// A running live view: the server and the log's channels on it.
pub struct LiveStream {
    view: LiveView,
    channels: BTreeMap<&'static str, Arc<RawChannel>>,
    latch: Arc<Latch>,
    server: Option<WebSocketServerHandle>,
    /// The channels live while their context does.
    _context: Arc<Context>,
    // Declared last: the server's tasks run on it, so it goes after the server's handle.
    runtime: Option<tokio::runtime::Runtime>,
}

impl LiveStream {
    /// Starts the server at `options.address` with the log's channels, letting clients do what
    /// `hooks` allow.
    pub fn start(options: &LiveOptions, hooks: LiveHooks) -> anyhow::Result<Self> {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("foxglove")
            .on_thread_start(|| crate::flight::run_in_background("the live view"))
            .enable_all()
            .build()
            .context("starting the live view's runtime")?;
        let context = Context::new();
        let metadata = format_metadata();
        let mut channels = BTreeMap::new();
        for spec in channel_table()? {
            let channel = context
                .channel_builder(spec.topic)
                .schema(spec.schema)
                .message_encoding(spec.encoding)
                .metadata(metadata.clone())
                .build_raw()
                .with_context(|| format!("{}: the live channel", spec.topic))?;
            channels.insert(spec.topic, channel);
        }
        let latched = LATCHED.iter().filter_map(|t| channels.get_key_value(t)).map(|(t, c)| (*t, Arc::clone(c)));
        let clients = Arc::new(AtomicUsize::new(0));
        let latch = Arc::new(Latch {
            channels: latched.collect(),
            last: Mutex::new(BTreeMap::new()),
            clients: Arc::clone(&clients),
            settings: Mutex::new(None),
            twists: Mutex::new(Vec::new()),
            hooks: hooks.clone(),
        });
        let host = match options.address.ip() {
            IpAddr::V4(ip) => ip.to_string(),
            IpAddr::V6(ip) => format!("[{ip}]"),
        };
        let listener: Arc<dyn ServerListener> = Arc::clone(&latch) as Arc<dyn ServerListener>;
        let parameters: Arc<dyn ParameterHandler> = Arc::clone(&latch) as Arc<dyn ParameterHandler>;
        let mut capabilities = vec![Capability::Time, Capability::Parameters];
        if hooks.teleop.is_some() {
            capabilities.push(Capability::ClientPublish);
        }
        let mut server = context
            .websocket_server()
            .name(format!("groundstation {}", env!("CARGO_PKG_VERSION")))
            .bind(host, options.address.port())
            .capabilities(capabilities)
            .supported_encodings(["json"])
            .message_backlog_size(CLIENT_BACKLOG)
            .listener(listener)
            .parameter_handler(parameters)
            .tokio_runtime(runtime.handle());
        if let Some((_, (start_ns, end_ns))) = &hooks.player {
            server = server.playback_time_range(*start_ns, *end_ns);
        }
        if let Some(flight) = &hooks.flight {
            server = server.services(flight_services(flight));
        }
        let handle = runtime
            .block_on(server.start())
            .with_context(|| format!("--foxglove {}: cannot listen", options.address))?;
        let address = SocketAddr::new(options.address.ip(), handle.port());
        let view = LiveView { clients, address };
        Ok(Self { view, channels, latch, server: Some(handle), _context: context, runtime: Some(runtime) })
    }

    /// Starts it and says on stderr where it is, with a warning when it is open beyond this
    /// machine.
    pub fn start_announced(options: &LiveOptions, hooks: LiveHooks) -> anyhow::Result<Self> {
        let teleop = hooks.teleop.is_some();
        let stream = Self::start(options, hooks)?;
        let address = stream.view.address();
        if !options.is_loopback() {
            eprintln!(
                "warning: the live view listens on {address}, beyond this machine; the stream is not \
                 authenticated, so anyone who can reach that address can watch the flight"
            );
        }
        eprintln!("live view: {} (Foxglove: Open connection -> Foxglove WebSocket)", stream.view.url());
        if teleop {
            eprintln!(
                "warning: --foxglove-teleop: any client of the live view can fly the vehicle with a Twist \
                 (the stick, moved, takes over)"
            );
        }
        Ok(stream)
    }

    /// What the console shows of it.
    pub fn view(&self) -> LiveView {
        self.view.clone()
    }

    /// One encoded message on `topic` at `time_ns` (the log's time).
    pub fn message(&self, topic: &'static str, time_ns: u64, bytes: &[u8]) {
        if topic == topics::CONFIG {
            self.settings_changed(bytes);
        }
        if let Some(entry) = self.latch.channels.get_key_value(topic) {
            let mut last = self.latch.last.lock().unwrap_or_else(PoisonError::into_inner);
            last.insert(entry.0, (time_ns, bytes.to_vec()));
        }
        if let Some(channel) = self.channels.get(topic) {
            channel.log_with_meta(bytes, PartialMetadata { log_time: Some(time_ns) });
        }
    }

    /// New settings were flown: the parameters follow, and their subscribers hear of it.
    fn settings_changed(&self, bytes: &[u8]) {
        let config = match serde_json::from_slice::<ConfigJson>(bytes) {
            Ok(c) => c.config,
            Err(e) => {
                tracing::warn!("live view: /assist/config does not read back ({e}); the parameters keep the last");
                return;
            }
        };
        *self.latch.settings.lock().unwrap_or_else(PoisonError::into_inner) = Some(config);
        if let Some(server) = &self.server {
            server.publish_parameter_values(self.latch.parameters(&[]));
        }
    }

    /// Where the replay's player stands now (sent to every client).
    pub fn player(&self, state: &PlayerState) {
        if let Some(server) = &self.server {
            server.broadcast_playback_state(playback_state(state, false, None));
        }
    }

    /// The vehicle clock now.
    pub fn time(&self, time_ns: u64) {
        if let Some(server) = &self.server {
            server.broadcast_time(time_ns);
        }
    }
}

impl Drop for LiveStream {
    fn drop(&mut self) {
        // Clients are told the server is going (a close frame each), for a bounded time; the
        // runtime then ends what is left.
        let Some(runtime) = self.runtime.take() else { return };
        if let Some(server) = self.server.take() {
            let stopping = server.stop();
            if runtime.block_on(async { tokio::time::timeout(STOP_WAIT, stopping.wait()).await }).is_err() {
                tracing::warn!("the live view's clients did not close within {STOP_WAIT:?}");
            }
        }
        runtime.shutdown_background();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twists_read_from_json_and_bad_ones_say_why() {
        let t = parse_twist(br#"{"linear":{"x":1.5,"y":-0.5,"z":0.25},"angular":{"x":0,"y":0,"z":0.3}}"#).unwrap();
        assert_eq!(t, TwistDemand { linear_mps: [1.5, -0.5, 0.25], yaw_rate_rps: 0.3 });
        // A missing component is zero (the Teleop panel sends only the axes it drives).
        assert_eq!(parse_twist(br#"{"linear":{"x":1}}"#).unwrap().linear_mps, [1.0, 0.0, 0.0]);
        assert!(parse_twist(br#"{"linear":{"x":"fast"}}"#).unwrap_err().contains("linear.x"));
        assert!(parse_twist(b"not json").unwrap_err().contains("not JSON"));
    }

    #[test]
    fn only_json_twists_are_pilot_input() {
        let channel = |schema: &str, encoding: &str| ClientChannel {
            id: foxglove::websocket::ClientChannelId::new(1),
            topic: "/cmd_vel".into(),
            encoding: encoding.into(),
            schema_name: schema.into(),
            schema_encoding: None,
            schema: None,
        };
        assert!(is_twist(&channel("geometry_msgs/Twist", "json")));
        assert!(is_twist(&channel("geometry_msgs/msg/Twist", "json")));
        assert!(!is_twist(&channel("geometry_msgs/TwistStamped", "json")));
        assert!(!is_twist(&channel("geometry_msgs/Twist", "cdr")));
    }

    #[test]
    fn settings_and_parameters_convert_both_ways() {
        let p = parameter("safety_distance_m".into(), toml::Value::Float(0.3)).unwrap();
        assert_eq!(p.value, Some(ParameterValue::Float64(0.3)));
        assert_eq!(
            setting_value("mode", &ParameterValue::String("sepf".into())),
            Ok(toml::Value::String("sepf".into()))
        );
        assert_eq!(setting_value("hazard_memory", &ParameterValue::Bool(false)), Ok(toml::Value::Boolean(false)));
        assert!(setting_value("mode", &ParameterValue::Array(vec![])).unwrap_err().contains("not a list"));
    }
}
