//! The live view: a run served to Foxglove as it happens, over the Foxglove WebSocket protocol
//! (server side of <https://github.com/foxglove/ws-protocol>, subprotocol
//! `foxglove.websocket.v1`, also accepted under its newer name `foxglove.sdk.v1`), on
//! `tungstenite` WebSockets.
//!
//! Why not the `foxglove` SDK crate: its server speaks only `foxglove.sdk.v1`, which Foxglove
//! Studio 1.48 and older Lichtblick releases reject; the protocol's server side that a live view
//! needs is small: `serverInfo` and `advertise` (JSON text), the client's `subscribe` and
//! `unsubscribe`, binary `messageData` frames (opcode 1, subscription id as u32 LE, log time in
//! ns as u64 LE, the message) and, with the `time` capability, binary `time` frames (opcode 2,
//! time in ns as u64 LE) that set the viewer's clock to simulation time, so its timeline reads
//! as the MCAP file's.
//!
//! A [`LiveView`] carries the same channels and JSON messages as the MCAP log (the
//! [`super::mcap_writer::RunLogger`] writes every message to both). Log times are simulation
//! times, as in the file. The messages written once at t = 0 (the URDF, the terrain, the robot
//! geometry) are latched: a client that subscribes later gets the last one at once. The run is
//! paced to real time times a rate (`LiveView::pace`).
//!
//! Threads: one accepts connections; one per client does its handshake, sends what is queued for
//! it and reads its requests. The run only queues messages (a bounded queue per client; a slow
//! client loses messages rather than slowing the run) and never waits on a socket. The work of
//! a client request is bounded (at most [`MAX_REQUEST_BYTES`] per message, a larger one closes
//! the connection; at most [`MAX_REQUEST_ENTRIES`] subscriptions per request), and the state
//! shared with the run is locked only to look up and change entries, never while a message is
//! copied or framed: latched messages are shared (`Arc`), and frames are built after the lock
//! is released.
//!
//! Teleoperation: the server advertises the `clientPublish` capability with the `json`
//! encoding. A client may advertise channels (`advertise`, at most [`MAX_CLIENT_CHANNELS`] at a
//! time) and publish on them (binary client message data: opcode 1, channel id as u32 LE, the
//! message); only `geometry_msgs/Twist` in JSON on `/cmd_vel` is taken, as the velocity
//! command of [`super::teleop`], which the walk polls through [`LiveView::teleop`]. Other
//! channels, unknown channel ids and opcodes, and malformed requests are ignored with a
//! warning; every warning (rate limited) goes to the client as a protocol `status` message and
//! to the run's `/events` (the run logger takes them with each cycle). A client's channels are
//! its own thread's, never locked.

use std::collections::HashMap;
use std::io::ErrorKind;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde_json::{json, Value};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

use super::teleop::{Teleop, TeleopHandle, WarningKind, TELEOP_TOPIC, TWIST_SCHEMAS};
use crate::log::LogError;

/// The default address of `sim --live`.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Largest `--rate` (simulated seconds per wall-clock second).
pub const MAX_RATE: f64 = 100.0;

/// The subprotocols served, preferred first (the same protocol under its two names).
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.websocket.v1", "foxglove.sdk.v1"];

/// Messages queued per client; when full, new data messages for it are dropped.
const QUEUE: usize = 4096;

/// Time given to a viewer after its first subscription to subscribe to the rest of its topics
/// before the run starts.
const SUBSCRIBE_GRACE: Duration = Duration::from_millis(500);

/// Longest wait, once the run is over, for the clients to be sent what is queued for them.
const LINGER: Duration = Duration::from_secs(2);

/// How often the waits and the client threads poll.
const POLL: Duration = Duration::from_millis(2);

/// Largest message a client may send \[bytes\] (a `subscribe` to every channel is about 1 kB); a
/// larger one ends its connection.
pub const MAX_REQUEST_BYTES: usize = 64 << 10;

/// Most entries of one `subscribe` or `unsubscribe` request that are handled; the rest are
/// ignored (there are a few dozen channels).
pub const MAX_REQUEST_ENTRIES: usize = 1024;

/// Most channels a client may have advertised at a time; more are ignored.
pub const MAX_CLIENT_CHANNELS: usize = 64;

/// Longest time a client may take for its WebSocket handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);

/// Checks a `--rate`: finite and in `(0, MAX_RATE]`.
pub fn check_rate(rate: f64) -> Result<(), LogError> {
    if rate.is_finite() && rate > 0.0 && rate <= MAX_RATE {
        Ok(())
    } else {
        Err(LogError::Rate {
            rate,
            max: MAX_RATE,
        })
    }
}

/// A Foxglove WebSocket server for one run; see the module documentation.
pub struct LiveView {
    shared: Arc<Shared>,
    addr: SocketAddr,
    accept: Option<JoinHandle<()>>,
    rate: f64,
    /// Wall-clock instant and simulation time of the first paced message.
    clock: Option<(Instant, f64)>,
}

/// What the run and the server threads share.
struct Shared {
    state: Mutex<State>,
    /// Set once a client subscribed to a channel.
    subscribed: AtomicBool,
    /// Set when the server stops.
    stopping: AtomicBool,
    /// Client threads still running.
    active: AtomicUsize,
    /// `serverInfo`'s session id: the server's start time.
    session: String,
    /// The velocity commands clients publish.
    teleop: Arc<Teleop>,
    /// The simulation time of the last paced cycle (`f64` bits), the time a command arrived.
    sim_time: AtomicU64,
}

#[derive(Default)]
struct State {
    channels: Vec<ChannelInfo>,
    /// Last message (log time, data) of each latched channel, by channel index.
    latched: HashMap<usize, (u64, Arc<[u8]>)>,
    clients: Vec<ClientEntry>,
    next_client: u64,
}

struct ChannelInfo {
    topic: String,
    schema_name: String,
    schema: String,
}

/// A connected client: its queue and subscriptions (channel index -> subscription id).
struct ClientEntry {
    id: u64,
    queue: SyncSender<Message>,
    subscriptions: HashMap<usize, u32>,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// Channel index as the protocol's channel id (ids start at 1).
fn channel_id(index: usize) -> u64 {
    index as u64 + 1
}

fn advertise(channels: &[ChannelInfo], first: usize) -> Message {
    let list: Vec<Value> = channels
        .iter()
        .enumerate()
        .skip(first)
        .map(|(i, c)| {
            json!({
                "id": channel_id(i),
                "topic": c.topic,
                "encoding": "json",
                "schemaName": c.schema_name,
                "schema": c.schema,
                "schemaEncoding": "jsonschema",
            })
        })
        .collect();
    Message::Text(
        json!({ "op": "advertise", "channels": list })
            .to_string()
            .into(),
    )
}

/// A `messageData` frame.
fn message_data(subscription: u32, time: u64, data: &[u8]) -> Message {
    let mut frame = Vec::with_capacity(13 + data.len());
    frame.push(1);
    frame.extend_from_slice(&subscription.to_le_bytes());
    frame.extend_from_slice(&time.to_le_bytes());
    frame.extend_from_slice(data);
    Message::Binary(frame.into())
}

impl LiveView {
    /// Starts the server on `addr` (port 0: any free port, see [`LiveView::addr`]) for a run
    /// paced at `rate` times real time. Errors: [`LogError::Rate`] for a rate outside
    /// [`check_rate`]'s bounds, [`LogError::LiveView`] if the server cannot listen on `addr`.
    pub fn start(addr: SocketAddr, rate: f64) -> Result<LiveView, LogError> {
        check_rate(rate)?;
        let error = |e: std::io::Error| LogError::LiveView {
            addr,
            reason: e.to_string(),
        };
        let listener = TcpListener::bind(addr).map_err(error)?;
        let local = listener.local_addr().map_err(error)?;
        listener.set_nonblocking(true).map_err(error)?;
        let started = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();
        let shared = Arc::new(Shared {
            state: Mutex::new(State::default()),
            subscribed: AtomicBool::new(false),
            stopping: AtomicBool::new(false),
            active: AtomicUsize::new(0),
            session: started.as_nanos().to_string(),
            teleop: Arc::new(Teleop::default()),
            sim_time: AtomicU64::new(0.0_f64.to_bits()),
        });
        let accept = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new()
                .name("live-accept".into())
                .spawn(move || accept_loop(&listener, &shared))
                .map_err(error)?
        };
        Ok(LiveView {
            shared,
            addr: local,
            accept: Some(accept),
            rate,
            clock: None,
        })
    }

    /// The address the server listens on (the port chosen when 0 was asked for).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The velocity commands that clients publish on `/cmd_vel`, for the walk to poll once per
    /// control cycle ([`TeleopHandle::latest_command`] never blocks or allocates).
    pub fn teleop(&self) -> TeleopHandle {
        self.shared.teleop.handle()
    }

    /// Moves the teleoperation warnings waiting to be logged into `out` (the run logs them on
    /// `/events`).
    pub(super) fn take_warnings(&self, out: &mut Vec<String>) {
        self.shared.teleop.take_warnings(out);
    }

    /// Waits until a client has subscribed to a channel (then a short grace for its other
    /// subscriptions), or until `stop` is set.
    pub fn wait_for_viewer(&self, stop: &AtomicBool) {
        while !self.shared.subscribed.load(Ordering::SeqCst) {
            if stop.load(Ordering::Relaxed) {
                return;
            }
            std::thread::sleep(POLL);
        }
        let until = Instant::now() + SUBSCRIBE_GRACE;
        while Instant::now() < until && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(POLL);
        }
    }

    /// Adds a channel of JSON messages with the JSON schema `schema` named `schema_name`,
    /// advertised to every client; returns its index for [`LiveView::write`].
    pub(super) fn add_channel(&mut self, topic: &str, schema_name: &str, schema: &[u8]) -> usize {
        let mut state = self.shared.lock();
        state.channels.push(ChannelInfo {
            topic: topic.to_owned(),
            schema_name: schema_name.to_owned(),
            schema: String::from_utf8_lossy(schema).into_owned(),
        });
        let index = state.channels.len() - 1;
        let message = advertise(&state.channels, index);
        // A client too slow to take an advertisement is dropped.
        state
            .clients
            .retain(|c| c.queue.try_send(message.clone()).is_ok());
        index
    }

    /// Queues `data` on channel `index` at log time `time` (ns) for the subscribed clients; a
    /// `latched` message is also kept for clients that subscribe later.
    pub(super) fn write(&self, index: usize, time: u64, data: &[u8], latched: bool) {
        let kept = latched.then(|| Arc::<[u8]>::from(data));
        let targets: Vec<(SyncSender<Message>, u32)> = {
            let mut state = self.shared.lock();
            if let Some(kept) = kept {
                state.latched.insert(index, (time, kept));
            }
            state
                .clients
                .iter()
                .filter_map(|c| c.subscriptions.get(&index).map(|&s| (c.queue.clone(), s)))
                .collect()
        };
        for (queue, sub) in targets {
            // A full queue drops the message for this client only.
            let _ = queue.try_send(message_data(sub, time, data));
        }
    }

    /// Sleeps until simulation time `t` (s) is due on the wall clock (the first call starts the
    /// clock, later ones keep `rate` simulated seconds per wall-clock second), then sets the
    /// clients' clock to `time` (ns, the log time of `t`).
    pub(super) fn pace(&mut self, t: f64, time: u64) {
        let (start, t0) = *self.clock.get_or_insert((Instant::now(), t));
        let due = Duration::try_from_secs_f64((t - t0) / self.rate).unwrap_or(Duration::ZERO);
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        self.shared.sim_time.store(t.to_bits(), Ordering::Relaxed);
        let mut frame = Vec::with_capacity(9);
        frame.push(2);
        frame.extend_from_slice(&time.to_le_bytes());
        let message = Message::Binary(frame.into());
        for client in &self.shared.lock().clients {
            let _ = client.queue.try_send(message.clone());
        }
    }

    /// Stops the server: the clients are sent what is queued for them (for up to [`LINGER`]),
    /// then their connections are closed.
    pub(super) fn close(&mut self) {
        let Some(accept) = self.accept.take() else {
            return;
        };
        self.shared.stopping.store(true, Ordering::SeqCst);
        // Dropping a client's queue lets its thread send the rest, close and end.
        self.shared.lock().clients.clear();
        let until = Instant::now() + LINGER;
        while self.shared.active.load(Ordering::SeqCst) > 0 && Instant::now() < until {
            std::thread::sleep(POLL);
        }
        // The accept loop polls the stop flag; it has nothing to send.
        let _ = accept.join();
    }
}

impl Drop for LiveView {
    /// Stops the server if `LiveView::close` was not called.
    fn drop(&mut self) {
        self.close();
    }
}

/// Accepts connections until the server stops; each gets its own thread.
fn accept_loop(listener: &TcpListener, shared: &Arc<Shared>) {
    while !shared.stopping.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, _)) => {
                shared.active.fetch_add(1, Ordering::SeqCst);
                let shared_client = Arc::clone(shared);
                let spawned = std::thread::Builder::new()
                    .name("live-client".into())
                    .spawn(move || {
                        serve_client(stream, &shared_client);
                        shared_client.active.fetch_sub(1, Ordering::SeqCst);
                    });
                if spawned.is_err() {
                    shared.active.fetch_sub(1, Ordering::SeqCst);
                }
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => std::thread::sleep(POLL),
            // A connection that failed before it was accepted; keep listening.
            Err(_) => std::thread::sleep(POLL),
        }
    }
}

/// Picks the first of [`SUBPROTOCOLS`] the client offers, or refuses the handshake.
fn negotiate(request: &Request, mut response: Response) -> Result<Response, ErrorResponse> {
    let offered: Vec<&str> = request
        .headers()
        .get_all("Sec-WebSocket-Protocol")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(str::trim)
        .collect();
    match SUBPROTOCOLS.iter().find(|p| offered.contains(p)) {
        Some(protocol) => {
            response
                .headers_mut()
                .insert("Sec-WebSocket-Protocol", HeaderValue::from_static(protocol));
            Ok(response)
        }
        None => {
            let mut refusal = ErrorResponse::new(Some(format!(
                "expected the WebSocket subprotocol {}",
                SUBPROTOCOLS.join(" or ")
            )));
            *refusal.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
            Err(refusal)
        }
    }
}

/// One client's connection: handshake, `serverInfo` and the channels, then its queue out and
/// its requests in, until it disconnects or the server stops.
fn serve_client(stream: TcpStream, shared: &Shared) {
    // An accepted socket may inherit the listener's non-blocking mode. Without Nagle's
    // algorithm: the frames of a cycle are small, and a small frame held back for the client's
    // delayed acknowledgement would reach it up to 40 ms late.
    if stream.set_nonblocking(false).is_err()
        || stream.set_nodelay(true).is_err()
        || stream.set_read_timeout(Some(HANDSHAKE_TIMEOUT)).is_err()
    {
        return;
    }
    let config = tungstenite::protocol::WebSocketConfig::default()
        .max_message_size(Some(MAX_REQUEST_BYTES))
        .max_frame_size(Some(MAX_REQUEST_BYTES));
    let Ok(mut ws) = tungstenite::accept_hdr_with_config(stream, negotiate, Some(config)) else {
        return;
    };
    if ws.get_ref().set_read_timeout(Some(POLL)).is_err() {
        return;
    }
    let (queue, outgoing) = mpsc::sync_channel(QUEUE);
    let id = {
        let mut state = shared.lock();
        if shared.stopping.load(Ordering::SeqCst) {
            return;
        }
        let info = json!({
            "op": "serverInfo",
            "name": concat!("sim ", env!("CARGO_PKG_VERSION")),
            "capabilities": ["clientPublish", "time"],
            "supportedEncodings": ["json"],
            "metadata": {},
            "sessionId": shared.session,
        });
        let _ = queue.try_send(Message::Text(info.to_string().into()));
        if !state.channels.is_empty() {
            let _ = queue.try_send(advertise(&state.channels, 0));
        }
        let id = state.next_client;
        state.next_client += 1;
        state.clients.push(ClientEntry {
            id,
            queue,
            subscriptions: HashMap::new(),
        });
        id
    };
    run_client(&mut ws, &outgoing, id, shared);
    shared.lock().clients.retain(|c| c.id != id);
    let _ = ws.close(None);
    let _ = ws.flush();
}

/// Sends the client's queue and handles its requests until either side ends.
fn run_client(
    ws: &mut WebSocket<TcpStream>,
    outgoing: &Receiver<Message>,
    id: u64,
    shared: &Shared,
) {
    // The client's advertised channels: channel id -> whether it is a Twist on /cmd_vel.
    let mut channels: HashMap<u32, bool> = HashMap::new();
    loop {
        loop {
            match outgoing.try_recv() {
                Ok(message) => {
                    if ws.write(message).is_err() {
                        return;
                    }
                }
                Err(TryRecvError::Empty) => break,
                // The server stopped and everything queued was written.
                Err(TryRecvError::Disconnected) => return,
            }
        }
        if ws.flush().is_err() {
            return;
        }
        match ws.read() {
            Ok(Message::Text(text)) => handle_text(&text, id, shared, &mut channels),
            Ok(Message::Binary(data)) => handle_binary(&data, id, shared, &channels),
            Ok(Message::Close(_)) => return,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(_) => return,
        }
    }
}

/// Gives the warning of `kind` (rate limited, see [`super::teleop`]) to client `id` as a
/// `status` message (level 1, warning) and keeps it for the run's log.
fn warn_client(shared: &Shared, id: u64, kind: WarningKind, message: String) {
    let Some(text) = shared.teleop.warn(kind, message, Instant::now()) else {
        return;
    };
    send_status(shared, id, text);
}

/// Queues a `status` warning for client `id`.
fn send_status(shared: &Shared, id: u64, text: String) {
    let status = json!({ "op": "status", "level": 1, "message": text });
    let queue = shared
        .lock()
        .clients
        .iter()
        .find(|c| c.id == id)
        .map(|c| c.queue.clone());
    if let Some(queue) = queue {
        let _ = queue.try_send(Message::Text(status.to_string().into()));
    }
}

/// A client's JSON request: `subscribe` and `unsubscribe`, its channels' `advertise` and
/// `unadvertise`; anything else is ignored with a warning.
fn handle_text(text: &str, id: u64, shared: &Shared, channels: &mut HashMap<u32, bool>) {
    let Ok(request) = serde_json::from_str::<Value>(text) else {
        warn_client(
            shared,
            id,
            WarningKind::Ignored,
            "a request that is not JSON was ignored".into(),
        );
        return;
    };
    match request["op"].as_str() {
        Some("subscribe" | "unsubscribe") => handle_request(&request, id, shared),
        Some("advertise") => advertise_client_channels(&request, id, shared, channels),
        Some("unadvertise") => {
            for channel in entries(&request, "channelIds") {
                if let Some(channel) = channel.as_u64().and_then(|c| u32::try_from(c).ok()) {
                    channels.remove(&channel);
                }
            }
        }
        op => {
            let op: String = op.unwrap_or("(none)").chars().take(40).collect();
            warn_client(
                shared,
                id,
                WarningKind::Ignored,
                format!("a request with op {op:?} was ignored (the server takes subscribe, unsubscribe, advertise, unadvertise)"),
            );
        }
    }
}

/// The first [`MAX_REQUEST_ENTRIES`] entries of the array `key` of `request`.
fn entries<'a>(request: &'a Value, key: &str) -> impl Iterator<Item = &'a Value> {
    request[key]
        .as_array()
        .into_iter()
        .flatten()
        .take(MAX_REQUEST_ENTRIES)
}

/// A client's `advertise`: its channels are recorded (at most [`MAX_CLIENT_CHANNELS`]); those
/// that are not a `geometry_msgs/Twist` in JSON on `/cmd_vel` are kept as ignored (a message on
/// one is dropped with a warning).
fn advertise_client_channels(
    request: &Value,
    id: u64,
    shared: &Shared,
    channels: &mut HashMap<u32, bool>,
) {
    for channel in entries(request, "channels") {
        let Some(channel_id) = channel["id"].as_u64().and_then(|c| u32::try_from(c).ok()) else {
            warn_client(
                shared,
                id,
                WarningKind::Ignored,
                "a client channel without a valid id was ignored".into(),
            );
            continue;
        };
        if channels.len() >= MAX_CLIENT_CHANNELS && !channels.contains_key(&channel_id) {
            warn_client(
                shared,
                id,
                WarningKind::Ignored,
                format!("client channel {channel_id} ignored: at most {MAX_CLIENT_CHANNELS} channels per client"),
            );
            continue;
        }
        let field = |key: &str| channel[key].as_str().unwrap_or("");
        // Viewers advertise channels of their own panels (Foxglove's 3D panel: a goal pose):
        // not an error until something is published on them.
        let twist = field("topic") == TELEOP_TOPIC
            && field("encoding") == "json"
            && TWIST_SCHEMAS.contains(&field("schemaName"));
        channels.insert(channel_id, twist);
    }
}

/// A client's binary frame: client message data (opcode 1, channel id as u32 LE, the
/// message) on one of its Twist channels is a velocity command; anything else is dropped with
/// a warning.
fn handle_binary(data: &[u8], id: u64, shared: &Shared, channels: &HashMap<u32, bool>) {
    let (Some(&1), Some(channel)) = (
        data.first(),
        data.get(1..5)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
    ) else {
        let opcode = data.first().map_or("none".into(), |o| format!("{o:#04x}"));
        warn_client(
            shared,
            id,
            WarningKind::Ignored,
            format!("a binary frame of {} bytes with opcode {opcode} was ignored (the server takes client message data, opcode 0x01)", data.len()),
        );
        return;
    };
    match channels.get(&channel) {
        Some(true) => {
            let sim_time = f64::from_bits(shared.sim_time.load(Ordering::Relaxed));
            if let Some(text) = shared.teleop.receive(&data[5..], Instant::now(), sim_time) {
                send_status(shared, id, text);
            }
        }
        Some(false) => warn_client(
            shared,
            id,
            WarningKind::Ignored,
            format!("a message on client channel {channel} was ignored: the server takes only {} in json on {TELEOP_TOPIC}", TWIST_SCHEMAS[0]),
        ),
        None => warn_client(
            shared,
            id,
            WarningKind::Ignored,
            format!("a message on client channel {channel}, which was not advertised, was ignored"),
        ),
    }
}

/// Handles a client's `subscribe` and `unsubscribe` (their first [`MAX_REQUEST_ENTRIES`]
/// entries). The latched messages of newly subscribed channels are framed and queued once the
/// lock is released, one per channel.
fn handle_request(request: &Value, id: u64, shared: &Shared) {
    let mut latched: Vec<(usize, u32, u64, Arc<[u8]>)> = Vec::new();
    let queue = {
        let mut guard = shared.lock();
        let state = &mut *guard;
        let Some(client) = state.clients.iter_mut().find(|c| c.id == id) else {
            return;
        };
        match request["op"].as_str() {
            Some("subscribe") => {
                for sub in entries(request, "subscriptions") {
                    let (Some(sub_id), Some(channel)) =
                        (sub["id"].as_u64(), sub["channelId"].as_u64())
                    else {
                        continue;
                    };
                    let (Ok(sub_id), Some(index)) = (
                        u32::try_from(sub_id),
                        usize::try_from(channel).ok().and_then(|c| c.checked_sub(1)),
                    ) else {
                        continue;
                    };
                    if index >= state.channels.len() {
                        continue;
                    }
                    client.subscriptions.insert(index, sub_id);
                    if let Some((time, data)) = state.latched.get(&index) {
                        // The last subscription of a channel in the request is the one kept.
                        latched.retain(|(i, ..)| *i != index);
                        latched.push((index, sub_id, *time, Arc::clone(data)));
                    }
                    shared.subscribed.store(true, Ordering::SeqCst);
                }
            }
            Some("unsubscribe") => {
                for sub in entries(request, "subscriptionIds") {
                    if let Some(sub_id) = sub.as_u64() {
                        client.subscriptions.retain(|_, s| u64::from(*s) != sub_id);
                    }
                }
            }
            _ => {}
        }
        client.queue.clone()
    };
    for (_, sub_id, time, data) in latched {
        let _ = queue.try_send(message_data(sub_id, time, &data));
    }
}
