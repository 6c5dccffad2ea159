//! The live view: a run served to Foxglove as it happens, over the Foxglove WebSocket protocol
//! (subprotocol `foxglove.websocket.v1`), by the WebSocket server of the official `foxglove`
//! SDK crate.
//!
//! A [`LiveView`] carries the same channels and JSON messages as the MCAP log (the
//! [`super::mcap_writer::RunLogger`] writes every message to both). Log times are simulation
//! times, as in the file. The messages written once at t = 0 (the URDF, the terrain, the robot
//! geometry) are latched: a client that subscribes later gets the last one at once. The run is
//! paced to real time times a rate ([`LiveView::pace`]), so a viewer sees it at that speed.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{
    ChannelBuilder, ChannelId, Context, PartialMetadata, RawChannel, Schema, WebSocketServer,
    WebSocketServerHandle,
};

use crate::SimError;

/// The default address of `sim --live`.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Largest `--rate` (simulated seconds per wall-clock second).
pub const MAX_RATE: f64 = 100.0;

/// Time given to a viewer after its first subscription to subscribe to the rest of its topics
/// before the run starts.
const SUBSCRIBE_GRACE: Duration = Duration::from_millis(500);

/// Longest wait, once the run is over, for the connected viewers to receive the last messages
/// and disconnect before the server stops.
const LINGER: Duration = Duration::from_secs(1);

/// How often the waits poll.
const POLL: Duration = Duration::from_millis(10);

/// Checks a `--rate`: finite and in `(0, MAX_RATE]`.
pub fn check_rate(rate: f64) -> Result<(), SimError> {
    if rate.is_finite() && rate > 0.0 && rate <= MAX_RATE {
        Ok(())
    } else {
        Err(SimError::flag(
            "--rate",
            format!("must be in (0, {MAX_RATE}], got {rate}"),
        ))
    }
}

/// A Foxglove WebSocket server for one run; see the module documentation.
pub struct LiveView {
    context: Arc<Context>,
    server: Option<WebSocketServerHandle>,
    addr: SocketAddr,
    channels: Vec<Arc<RawChannel>>,
    latched: Arc<Latched>,
    subscribed: Arc<AtomicBool>,
    rate: f64,
    /// Wall-clock instant and simulation time of the first paced message.
    clock: Option<(Instant, f64)>,
}

/// The last message of each latched channel, by channel id, with its log time (ns).
type Latched = Mutex<HashMap<ChannelId, (Arc<RawChannel>, Vec<u8>, u64)>>;

/// Sends a latched channel's message to a client that subscribes to it, and notes that some
/// client subscribed.
struct Listener {
    latched: Arc<Latched>,
    subscribed: Arc<AtomicBool>,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        {
            let latched = self.latched.lock().unwrap_or_else(PoisonError::into_inner);
            if let Some((raw, data, time)) = latched.get(&channel.id()) {
                raw.log_with_meta_to_sink(
                    data,
                    PartialMetadata::with_log_time(*time),
                    client.sink_id(),
                );
            }
        }
        self.subscribed.store(true, Ordering::SeqCst);
    }
}

impl LiveView {
    /// Starts the server on `addr` (port 0: any free port, see [`LiveView::addr`]) for a run
    /// paced at `rate` times real time. Errors: [`SimError::Flag`] for a rate outside
    /// [`check_rate`]'s bounds, [`SimError::LiveView`] if the server cannot listen on `addr`.
    pub fn start(addr: SocketAddr, rate: f64) -> Result<LiveView, SimError> {
        check_rate(rate)?;
        let context = Context::new();
        let latched = Arc::new(Latched::default());
        let subscribed = Arc::new(AtomicBool::new(false));
        let host = match addr {
            SocketAddr::V4(a) => a.ip().to_string(),
            SocketAddr::V6(a) => format!("[{}]", a.ip()),
        };
        let server = WebSocketServer::new()
            .name(concat!("sim ", env!("CARGO_PKG_VERSION")))
            .bind(host, addr.port())
            .context(&context)
            .listener(Arc::new(Listener {
                latched: Arc::clone(&latched),
                subscribed: Arc::clone(&subscribed),
            }))
            .start_blocking()
            .map_err(|e| SimError::LiveView {
                addr,
                reason: e.to_string(),
            })?;
        Ok(LiveView {
            context,
            addr: SocketAddr::new(addr.ip(), server.port()),
            server: Some(server),
            channels: Vec::new(),
            latched,
            subscribed,
            rate,
            clock: None,
        })
    }

    /// The address the server listens on (the port chosen when 0 was asked for).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Waits until a client has subscribed to a channel (then a short grace for its other
    /// subscriptions), or until `stop` is set.
    pub fn wait_for_viewer(&self, stop: &AtomicBool) {
        while !self.subscribed.load(Ordering::SeqCst) {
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

    /// Adds a channel of JSON messages with the JSON schema `schema` named `schema_name`;
    /// returns its index for [`LiveView::write`]. Errors: [`SimError::LogRecord`] if the SDK
    /// refuses it (a topic added twice).
    pub(super) fn add_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &[u8],
    ) -> Result<usize, SimError> {
        let channel = ChannelBuilder::new(topic)
            .context(&self.context)
            .message_encoding("json")
            .schema(Schema::new(schema_name, "jsonschema", schema.to_vec()))
            .build_raw()
            .map_err(|e| SimError::LogRecord(format!("live view channel {topic}: {e}")))?;
        self.channels.push(channel);
        Ok(self.channels.len() - 1)
    }

    /// Sends `data` on channel `index` at log time `time` (ns) to the subscribed clients; a
    /// `latched` message is also kept for clients that subscribe later. A slow client loses
    /// its oldest queued messages rather than slowing the run.
    pub(super) fn write(&self, index: usize, time: u64, data: &[u8], latched: bool) {
        let Some(channel) = self.channels.get(index) else {
            return;
        };
        // A latched message is kept under the lock, held while sending, so that a client
        // subscribing meanwhile gets it exactly once.
        let _kept = latched.then(|| {
            let mut kept = self.latched.lock().unwrap_or_else(PoisonError::into_inner);
            kept.insert(channel.id(), (Arc::clone(channel), data.to_vec(), time));
            kept
        });
        channel.log_with_meta(data, PartialMetadata::with_log_time(time));
    }

    /// Sleeps until simulation time `t` (s) is due on the wall clock: the first call starts the
    /// clock, later ones keep `rate` simulated seconds per wall-clock second.
    pub(super) fn pace(&mut self, t: f64) {
        let (start, t0) = *self.clock.get_or_insert((Instant::now(), t));
        let due = Duration::try_from_secs_f64((t - t0) / self.rate).unwrap_or(Duration::ZERO);
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
    }

    /// Stops the server: first waits up to [`LINGER`] for the connected clients to receive
    /// the last messages and disconnect, then closes the connections.
    pub(super) fn close(&mut self) {
        let Some(server) = self.server.take() else {
            return;
        };
        let until = Instant::now() + LINGER;
        while server.client_count() > 0 && Instant::now() < until {
            std::thread::sleep(POLL);
        }
        server.stop().wait_blocking();
    }
}

impl Drop for LiveView {
    /// Stops the server if [`LiveView::close`] was not called.
    fn drop(&mut self) {
        self.close();
    }
}
