//! Live logging to a Rerun viewer or proxy over gRPC (`--rerun-connect`, `--rerun-spawn`, the
//! explorer's "stream to Rerun" switch).
//!
//! The SDK's own gRPC sink applies backpressure: while it connects, or when the viewer reads
//! slower than the run logs, its 100-message channel fills and every `log` call blocks, which
//! would stall the simulation. [`LiveSink`] puts a queue with a byte limit in front of it and
//! never blocks:
//!
//! - messages wait in the queue (at most [`LiveOptions::buffer_bytes`], default
//!   [`DEFAULT_BUFFER_BYTES`]) while a worker thread hands them to the gRPC sink;
//! - the recorder leaves whole frames out of the live stream while the queue holds more than
//!   three quarters of the limit ([`Live::accepts_frame`]), so the viewer skips frames instead of
//!   receiving torn ones; time-series rows still go; a message that would take the queue past
//!   the limit is dropped;
//! - when the viewer goes away (refused, reset, closed), the sink says so once and from then on
//!   drops everything: the SDK does not reconnect a gRPC sink;
//! - closing waits at most [`LiveOptions::flush_timeout`] for the queue to drain, then gives up
//!   on what is left (and says how much).
//!
//! Nothing here prints: what happens is reported as [`LiveEvent`]s, taken by the owner.

use rerun::SizeBytes as _;
use rerun::log::LogMsg;
use rerun::sink::{GrpcSink, GrpcSinkConnectionState, LogSink, SinkFlushError};
use std::collections::VecDeque;
use std::fmt;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Default byte limit of the queue in front of the gRPC sink.
pub const DEFAULT_BUFFER_BYTES: u64 = 256 * 1024 * 1024;
/// Default time closing waits for the queue to reach the viewer.
pub const DEFAULT_FLUSH_TIMEOUT: Duration = Duration::from_secs(10);
/// How long the start waits for the viewer's port to accept a connection.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(2);
/// The viewer version to install when none is found (the SDK's own).
pub const VIEWER_VERSION: &str = "0.36.3";

/// Where the live stream goes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LiveTarget {
    /// A running viewer or proxy; `None`: the SDK's default address
    /// ([`rerun::DEFAULT_CONNECT_URL`]).
    Connect(Option<String>),
    /// A viewer started here (`rerun --port PORT`), unless one already listens on PORT.
    Spawn { port: u16 },
}

/// How the live stream behaves.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LiveOptions {
    pub target: LiveTarget,
    /// Byte limit of the queue in front of the gRPC sink.
    pub buffer_bytes: u64,
    /// How long closing waits for the queue to reach the viewer.
    pub flush_timeout: Duration,
}

impl LiveOptions {
    pub fn new(target: LiveTarget) -> LiveOptions {
        LiveOptions {
            target,
            buffer_bytes: DEFAULT_BUFFER_BYTES,
            flush_timeout: DEFAULT_FLUSH_TIMEOUT,
        }
    }
}

/// What happened to a live stream, for its owner to print or show (each kind at most once per
/// stream).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LiveEvent {
    /// Connected at start.
    Connected { url: String },
    /// Nothing answered at `url` at start: no live stream.
    Unreachable { url: String, reason: String },
    /// `--rerun-spawn` found no viewer to start: no live stream.
    NoViewer { reason: String },
    /// The viewer went away during the run: nothing more goes live.
    Lost { url: String, reason: String },
    /// The queue filled up: frames are being left out of the live stream.
    Congested { url: String, limit_bytes: u64 },
    /// Closing gave up on what had not reached the viewer after the flush timeout.
    Unsent {
        url: String,
        messages: u64,
        bytes: u64,
    },
}

fn mib(bytes: u64) -> String {
    format!("{:.0} MiB", bytes as f64 / (1024.0 * 1024.0))
}

impl fmt::Display for LiveEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LiveEvent::Connected { url } => write!(f, "Rerun: streaming live to {url}"),
            LiveEvent::Unreachable { url, reason } => write!(
                f,
                "Rerun: no viewer at {url} ({reason}); going on without live logging"
            ),
            LiveEvent::NoViewer { reason } => write!(
                f,
                "Rerun: cannot start a viewer ({reason}); install one with \
                 `pip install rerun-sdk=={VIEWER_VERSION}` or \
                 `cargo binstall rerun-cli@{VIEWER_VERSION}`; going on without live logging"
            ),
            LiveEvent::Lost { url, reason } => write!(
                f,
                "Rerun: the viewer at {url} went away ({reason}); the run goes on, nothing more \
                 is sent to it"
            ),
            LiveEvent::Congested { url, limit_bytes } => write!(
                f,
                "Rerun: {url} reads slower than the run logs; the live queue is at its limit \
                 ({}), so frames are left out of the live stream until it catches up",
                mib(*limit_bytes)
            ),
            LiveEvent::Unsent {
                url,
                messages,
                bytes,
            } => write!(
                f,
                "Rerun: gave up on {messages} message(s) ({:.1} MiB) that had not reached {url}",
                *bytes as f64 / (1024.0 * 1024.0)
            ),
        }
    }
}

/// Counters of a live stream.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LiveStats {
    /// Messages handed to the gRPC sink.
    pub sent: u64,
    /// Messages dropped (queue full, or the viewer gone).
    pub dropped: u64,
    /// Frames the recorder left out of the live stream.
    pub frames_dropped: u64,
}

/// The URL a target connects to (the SDK's default when none is given); a URL that is not a
/// Rerun proxy address is refused with the reason.
pub fn resolve_url(url: Option<&str>) -> Result<String, String> {
    let url = url.unwrap_or(rerun::DEFAULT_CONNECT_URL);
    match url.parse::<rerun::external::re_uri::RedapUri>() {
        Ok(rerun::external::re_uri::RedapUri::Proxy(p)) => Ok(p.to_string()),
        Ok(_) => Err(format!(
            "`{url}` is not a proxy address (expected rerun+http://HOST:PORT/proxy)"
        )),
        Err(e) => Err(format!(
            "`{url}`: {e} (expected rerun+http://HOST:PORT/proxy)"
        )),
    }
}

/// `host:port` of a proxy URL, for the reachability probe.
fn socket_of(url: &str) -> Result<rerun::external::re_uri::ProxyUri, String> {
    match url.parse::<rerun::external::re_uri::RedapUri>() {
        Ok(rerun::external::re_uri::RedapUri::Proxy(p)) => Ok(p),
        Ok(_) => Err(format!("`{url}` is not a proxy address")),
        Err(e) => Err(format!("`{url}`: {e}")),
    }
}

/// Whether something accepts a TCP connection at the proxy's host and port within `timeout`.
fn probe(uri: &rerun::external::re_uri::ProxyUri, timeout: Duration) -> Result<(), String> {
    use std::net::ToSocketAddrs as _;
    let http = uri.origin.coerce_http_url();
    let hostport = http.trim_start_matches("http://");
    let addrs: Vec<_> = hostport
        .to_socket_addrs()
        .map_err(|e| format!("cannot resolve {hostport}: {e}"))?
        .collect();
    let mut last = format!("{hostport} resolves to no address");
    for a in addrs {
        match std::net::TcpStream::connect_timeout(&a, timeout) {
            Ok(_) => return Ok(()),
            Err(e) => last = e.to_string(),
        }
    }
    Err(last.to_lowercase())
}

#[derive(Default)]
struct Queue {
    msgs: VecDeque<(LogMsg, u64)>,
    bytes: u64,
    /// The worker holds a message it has not handed over yet.
    busy: bool,
    closing: bool,
    lost: bool,
    /// A flush ran out of time: closing does not wait again.
    gave_up: bool,
    congested_said: bool,
    stats: LiveStats,
    events: Vec<LiveEvent>,
}

struct Shared {
    url: String,
    limit: u64,
    q: Mutex<Queue>,
    cv: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Queue> {
        self.q.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Marks the viewer gone (once): the queue is emptied and counted as dropped.
    fn lose(&self, q: &mut Queue, reason: String) {
        if q.lost {
            return;
        }
        q.lost = true;
        q.stats.dropped += q.msgs.len() as u64;
        q.msgs.clear();
        q.bytes = 0;
        q.events.push(LiveEvent::Lost {
            url: self.url.clone(),
            reason,
        });
        self.cv.notify_all();
    }
}

fn lost_reason(state: GrpcSinkConnectionState) -> Option<String> {
    match state {
        GrpcSinkConnectionState::Disconnected(Ok(())) => Some("it closed the connection".into()),
        GrpcSinkConnectionState::Disconnected(Err(e)) => Some(e.to_string().to_lowercase()),
        _ => None,
    }
}

/// A [`LogSink`] that never blocks: a byte-limited queue drained into the SDK's gRPC sink by a
/// worker thread.
pub struct LiveSink {
    shared: Arc<Shared>,
    grpc: Option<Arc<GrpcSink>>,
    worker: Option<std::thread::JoinHandle<()>>,
    flush_timeout: Duration,
}

impl LiveSink {
    fn new(uri: rerun::external::re_uri::ProxyUri, opts: &LiveOptions) -> LiveSink {
        let shared = Arc::new(Shared {
            url: uri.to_string(),
            limit: opts.buffer_bytes.max(1),
            q: Mutex::default(),
            cv: Condvar::new(),
        });
        let grpc = Arc::new(GrpcSink::new(uri));
        let (s, g) = (shared.clone(), grpc.clone());
        let worker = std::thread::Builder::new()
            .name("fivefold-rerun-live".into())
            .spawn(move || worker(&s, &g))
            .ok();
        LiveSink {
            shared,
            grpc: Some(grpc),
            worker,
            flush_timeout: opts.flush_timeout,
        }
    }

    /// Waits (at most `timeout`) until the worker has handed every queued message over.
    fn wait_drained(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        let mut q = self.shared.lock();
        while !q.msgs.is_empty() || q.busy {
            let now = Instant::now();
            if now >= deadline || self.worker.is_none() {
                return false;
            }
            q = self
                .shared
                .cv
                .wait_timeout(q, (deadline - now).min(Duration::from_millis(100)))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        true
    }
}

fn worker(shared: &Shared, grpc: &GrpcSink) {
    loop {
        let msg = {
            let mut q = shared.lock();
            loop {
                if let Some(reason) = lost_reason(grpc.status()) {
                    shared.lose(&mut q, reason);
                }
                if let Some((m, b)) = q.msgs.pop_front() {
                    q.bytes -= b;
                    q.busy = true;
                    break m;
                }
                if q.closing {
                    return;
                }
                q = shared
                    .cv
                    .wait_timeout(q, Duration::from_millis(200))
                    .unwrap_or_else(|e| e.into_inner())
                    .0;
            }
        };
        // May block while the SDK's channel is full: only this thread waits.
        grpc.send(msg);
        let mut q = shared.lock();
        q.busy = false;
        q.stats.sent += 1;
        shared.cv.notify_all();
    }
}

impl LogSink for LiveSink {
    fn send(&self, msg: LogMsg) {
        let bytes = msg.total_size_bytes();
        let mut q = self.shared.lock();
        if q.lost || q.closing {
            q.stats.dropped += 1;
            return;
        }
        if q.bytes + bytes > self.shared.limit {
            q.stats.dropped += 1;
            if !q.congested_said {
                q.congested_said = true;
                q.events.push(LiveEvent::Congested {
                    url: self.shared.url.clone(),
                    limit_bytes: self.shared.limit,
                });
            }
            return;
        }
        q.bytes += bytes;
        q.msgs.push_back((msg, bytes));
        self.shared.cv.notify_all();
    }

    /// Waits for the queue to drain and the gRPC sink to flush, both within the stream's flush
    /// timeout. Never fails: a viewer that does not take the data is reported as an event, so
    /// that the file beside it (whose flush errors do matter) is never blamed.
    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        let timeout = timeout.min(self.flush_timeout);
        let start = Instant::now();
        let drained = self.wait_drained(timeout);
        if !drained {
            self.shared.lock().gave_up = true;
        }
        if drained
            && let Some(g) = &self.grpc
            && !self.shared.lock().lost
            && let Err(e) = g.flush_blocking(timeout.saturating_sub(start.elapsed()))
            && !matches!(e, SinkFlushError::Timeout)
        {
            let mut q = self.shared.lock();
            let reason = lost_reason(g.status()).unwrap_or_else(|| e.to_string().to_lowercase());
            self.shared.lose(&mut q, reason);
        }
        Ok(())
    }

    fn default_batcher_config(&self) -> rerun::log::ChunkBatcherConfig {
        // As the SDK's gRPC sink: live streams want short latency.
        rerun::log::ChunkBatcherConfig::LOW_LATENCY
    }
}

impl Drop for LiveSink {
    fn drop(&mut self) {
        let wait = if self.shared.lock().gave_up {
            Duration::ZERO
        } else {
            self.flush_timeout
        };
        let drained = self.wait_drained(wait);
        {
            let mut q = self.shared.lock();
            q.closing = true;
            self.shared.cv.notify_all();
            if !drained && !q.lost {
                let (messages, bytes) = (q.msgs.len() as u64 + u64::from(q.busy), q.bytes);
                q.stats.dropped += q.msgs.len() as u64;
                q.msgs.clear();
                q.bytes = 0;
                q.events.push(LiveEvent::Unsent {
                    url: self.shared.url.clone(),
                    messages,
                    bytes,
                });
            }
        }
        if drained {
            if let Some(w) = self.worker.take() {
                let _ = w.join();
            }
            // The gRPC client's own drop flushes what it holds (quick: the queue is drained,
            // or the connection is gone).
            drop(self.grpc.take());
        } else {
            // The worker may be stuck handing a message to a viewer that stopped reading, and
            // the gRPC client's drop would wait for it without limit: both are left to the
            // process's exit.
            if let Some(g) = self.grpc.take() {
                std::mem::forget(g);
            }
            drop(self.worker.take());
        }
    }
}

/// The live half of a recording: its own stream (the same recording id as the file beside it)
/// into a [`LiveSink`].
pub struct Live {
    rec: Option<rerun::RecordingStream>,
    shared: Arc<Shared>,
}

impl Live {
    /// Starts a viewer (for [`LiveTarget::Spawn`]), checks that its address answers, and opens
    /// the stream. `recording` is the store id of a file recording to share, if any.
    ///
    /// `Err` carries the one event that says why there is no live stream (no viewer to start,
    /// nothing answering, a URL that is not a proxy address).
    pub fn open(
        opts: &LiveOptions,
        recording: Option<&rerun::StoreId>,
    ) -> Result<(Live, LiveEvent), LiveEvent> {
        let url = match &opts.target {
            LiveTarget::Connect(url) => {
                resolve_url(url.as_deref()).map_err(|reason| LiveEvent::Unreachable {
                    url: url.clone().unwrap_or_default(),
                    reason,
                })?
            }
            LiveTarget::Spawn { port } => {
                let spawn = rerun::SpawnOptions {
                    port: *port,
                    wait_for_bind: true,
                    ..rerun::SpawnOptions::default()
                };
                match rerun::spawn(&spawn) {
                    Ok(info) => format!("rerun+http://127.0.0.1:{}/proxy", info.port),
                    Err(rerun::SpawnError::ExecutableNotFoundInPath { .. }) => {
                        return Err(LiveEvent::NoViewer {
                            reason: "no `rerun` executable on PATH".into(),
                        });
                    }
                    Err(e) => {
                        let first = e.to_string();
                        let first = first.lines().next().unwrap_or("").to_string();
                        return Err(LiveEvent::NoViewer { reason: first });
                    }
                }
            }
        };
        let unreachable = |reason: String| LiveEvent::Unreachable {
            url: url.clone(),
            reason,
        };
        let uri = socket_of(&url).map_err(unreachable)?;
        probe(&uri, CONNECT_TIMEOUT).map_err(unreachable)?;
        let sink = LiveSink::new(uri, opts);
        let shared = sink.shared.clone();
        let builder = match recording {
            Some(id) => rerun::RecordingStreamBuilder::from_store_id(id),
            None => rerun::RecordingStreamBuilder::new(super::APP_ID),
        };
        let sinks: Vec<Box<dyn LogSink>> = vec![Box::new(sink)];
        let rec = builder
            .set_sinks(sinks)
            .map_err(|e| unreachable(e.to_string()))?;
        if let Err(e) = rec.log_static("/", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()) {
            return Err(unreachable(e.to_string()));
        }
        Ok((
            Live {
                rec: Some(rec),
                shared,
            },
            LiveEvent::Connected { url: url.clone() },
        ))
    }

    /// The address streamed to.
    pub fn url(&self) -> &str {
        &self.shared.url
    }

    pub(super) fn stream(&self) -> Option<&rerun::RecordingStream> {
        self.rec.as_ref()
    }

    /// Whether the viewer can take another frame: it is still there and the queue holds at most
    /// three quarters of its limit. A refused frame is counted.
    pub(super) fn accepts_frame(&self) -> bool {
        let mut q = self.shared.lock();
        if q.lost {
            return false;
        }
        if q.bytes > self.shared.limit / 4 * 3 {
            q.stats.frames_dropped += 1;
            if !q.congested_said {
                q.congested_said = true;
                q.events.push(LiveEvent::Congested {
                    url: self.shared.url.clone(),
                    limit_bytes: self.shared.limit,
                });
            }
            return false;
        }
        true
    }

    /// The viewer went away.
    pub fn lost(&self) -> bool {
        self.shared.lock().lost
    }

    /// Events since the last call.
    pub fn take_events(&self) -> Vec<LiveEvent> {
        std::mem::take(&mut self.shared.lock().events)
    }

    pub fn stats(&self) -> LiveStats {
        self.shared.lock().stats
    }

    /// Flushes (within the flush timeout) and closes the stream; returns the counters and the
    /// events not yet taken.
    pub fn close(mut self) -> (LiveStats, Vec<LiveEvent>) {
        if let Some(rec) = self.rec.take() {
            // The sink bounds its own wait; it never reports an error.
            let _ = rec.flush_blocking();
            drop(rec);
        }
        let mut q = self.shared.lock();
        (q.stats, std::mem::take(&mut q.events))
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        drop(self.rec.take());
    }
}
