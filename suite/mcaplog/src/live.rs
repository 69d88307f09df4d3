//! The live sink (feature `live`): the SDK's WebSocket server on the recorder's context, so
//! Foxglove shows an episode while it runs, paced to a chosen multiple of real time.

use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use foxglove::websocket::{Capability, ChannelView, Client, ServerListener};
use foxglove::{Context, SinkId, WebSocketServerHandle};
use serde::{Deserialize, Serialize};
use sim::RecordError;

use crate::TOPIC_WORLD;

/// Where and how fast an episode is served live.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LiveOptions {
    /// Address the WebSocket server binds to (loopback by default: not exposed to the network).
    pub host: String,
    /// TCP port (8765 is Foxglove's default for a WebSocket connection; 0 picks a free one).
    pub port: u16,
    /// Mission seconds per wall-clock second: 1 is real time, 2 twice as fast, 0 unpaced
    /// (as fast as the machine runs the episode).
    pub speed: f64,
}

impl Default for LiveOptions {
    fn default() -> Self {
        LiveOptions {
            host: "127.0.0.1".to_string(),
            port: 8765,
            speed: 1.0,
        }
    }
}

/// Clients that subscribed to the world topic and have not been sent the mesh yet.
type Pending = Arc<Mutex<Vec<SinkId>>>;

/// Notes every client that subscribes to `/world/mesh`: the mesh is logged once, at time 0,
/// so a client that connects later gets its own copy (sent by the recorder, not from here).
struct WorldSubscriptions {
    pending: Pending,
}

impl ServerListener for WorldSubscriptions {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if channel.topic() == TOPIC_WORLD
            && let Some(sink) = client.sink_id()
        {
            self.pending
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .push(sink);
        }
    }
}

/// A running WebSocket server and the episode's pace.
pub(crate) struct LiveSink {
    server: Option<WebSocketServerHandle>,
    url: String,
    pending: Pending,
    speed: f64,
    /// Wall-clock time of mission time 0 (set at the first paced call).
    start: Option<Instant>,
}

impl std::fmt::Debug for LiveSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSink")
            .field("url", &self.url)
            .field("speed", &self.speed)
            .finish_non_exhaustive()
    }
}

impl LiveSink {
    /// Starts the server on `ctx`.
    pub(crate) fn start(ctx: &Arc<Context>, options: &LiveOptions) -> Result<Self, RecordError> {
        let where_ = format!("ws://{}:{}", options.host, options.port);
        let error = |message: String| RecordError::Write {
            path: where_.clone(),
            message,
        };
        if !(options.speed.is_finite() && options.speed >= 0.0) {
            return Err(error(format!(
                "live speed must be >= 0 (0 = unpaced), got {}",
                options.speed
            )));
        }
        let pending = Pending::default();
        let server = ctx
            .websocket_server()
            .name("tunnelbench")
            .bind(options.host.clone(), options.port)
            .capabilities([Capability::Time])
            .listener(Arc::new(WorldSubscriptions {
                pending: Arc::clone(&pending),
            }))
            .start_blocking()
            .map_err(|e| error(format!("cannot start the live server: {e}")))?;
        let url = format!("ws://{}:{}", options.host, server.port());
        Ok(LiveSink {
            server: Some(server),
            url,
            pending,
            speed: options.speed,
            start: None,
        })
    }

    /// The address a Foxglove client connects to.
    pub(crate) fn url(&self) -> &str {
        &self.url
    }

    /// Clients that still need the world mesh (emptied by the call).
    pub(crate) fn take_pending(&self) -> Vec<SinkId> {
        std::mem::take(&mut *self.pending.lock().unwrap_or_else(PoisonError::into_inner))
    }

    /// Publishes mission time `time_ns` as the server's clock and waits until the wall clock
    /// catches up with it at the configured speed.
    pub(crate) fn pace(&mut self, time_ns: u64) {
        if let Some(server) = &self.server {
            server.broadcast_time(time_ns);
        }
        if self.speed <= 0.0 {
            return;
        }
        let start = *self.start.get_or_insert_with(Instant::now);
        let due = Duration::from_secs_f64(time_ns as f64 * 1e-9 / self.speed);
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
    }

    /// Stops the server, letting connected clients receive what was sent.
    pub(crate) fn stop(&mut self) {
        if let Some(server) = self.server.take() {
            server.stop().wait_blocking();
        }
    }
}

impl Drop for LiveSink {
    fn drop(&mut self) {
        self.stop();
    }
}
