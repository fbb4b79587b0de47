//! The explorer's "stream to Rerun" switch: while it is on, every picture the view takes (each
//! new snapshot it shows) goes to a Rerun viewer with the time-series rows since the last one,
//! so that the viewer's timeline holds exactly the steps the window showed.
//!
//! Logging (colours, networks, Arrow encoding) runs in a thread of its own, never in the window
//! frame. It takes the pictures in order from a short queue ([`PENDING`]); when it falls that
//! far behind, the oldest waiting picture is left out and counted. The viewer itself sits
//! behind [`crate::record::live`]'s byte-limited queue, so a slow or vanished viewer costs
//! frames in the viewer, never time in the window or the simulation.

use super::ExplorerApp;
use super::sim::SharedLog;
use crate::observe::SeriesRow;
use crate::record::live::{Live, LiveEvent, LiveOptions, LiveTarget};
use crate::record::{Coloring, RecordOptions, Recorder};
use crate::snapshot::Snapshot;
use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

/// Pictures waiting for the logging thread before the oldest is left out.
pub const PENDING: usize = 4;

/// What the logging thread reports to the window.
#[derive(Clone, Debug, Default)]
pub struct StreamState {
    /// The stream is open (false while it opens, and after it failed or closed).
    pub open: bool,
    /// Opening failed: the switch goes back off.
    pub failed: bool,
    /// Pictures logged, and left out because the logging thread was behind.
    pub frames: u64,
    pub skipped: u64,
    /// Series rows logged.
    pub rows: u64,
    /// Frames the viewer's queue refused (see [`crate::record::live`]).
    pub viewer_dropped: u64,
    /// Events not yet shown by the window.
    pub events: Vec<LiveEvent>,
}

#[derive(Default)]
struct Inbox {
    pictures: VecDeque<(Arc<Snapshot>, Vec<SeriesRow>, RecordOptions)>,
    quit: bool,
}

type Shared = (Mutex<Inbox>, Condvar, Mutex<StreamState>);

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The window's side of the logging thread.
pub struct RerunStream {
    url: String,
    shared: Arc<Shared>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// The recorder's options for what the view shows: its v_y colouring when it colours by v_y,
/// else |ω| (LFFS would tessellate every picture a second time); networks as the view shows
/// strong contacts.
pub fn record_options(vy: bool, networks: bool) -> RecordOptions {
    RecordOptions {
        coloring: if vy { Coloring::Vy } else { Coloring::Spin },
        lffs: false,
        networks,
    }
}

impl RerunStream {
    /// Opens the stream to `url` (the SDK's default when empty) in the logging thread.
    pub fn start(url: &str) -> RerunStream {
        let url = url.trim().to_string();
        let shared: Arc<Shared> = Arc::default();
        let target = LiveTarget::Connect((!url.is_empty()).then(|| url.clone()));
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("fivefold-rerun-stream".into())
            .spawn(move || logging_thread(&LiveOptions::new(target), &s))
            .ok();
        RerunStream {
            url,
            shared,
            thread,
        }
    }

    /// The address asked for (empty: the SDK's default).
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Queues a picture: its snapshot and the series rows since the last one.
    pub fn push(&self, snapshot: Arc<Snapshot>, mut rows: Vec<SeriesRow>, opts: RecordOptions) {
        let (inbox, cv, state) = &*self.shared;
        let mut q = lock(inbox);
        while q.pictures.len() >= PENDING {
            let Some((_, mut r, _)) = q.pictures.pop_front() else {
                break;
            };
            lock(state).skipped += 1;
            // The rows of a left-out picture still go, ahead of the next picture's.
            match q.pictures.front_mut() {
                Some(next) => {
                    r.append(&mut next.1);
                    next.1 = r;
                }
                None => {
                    r.append(&mut rows);
                    rows = r;
                }
            }
        }
        q.pictures.push_back((snapshot, rows, opts));
        cv.notify_one();
    }

    /// The thread's counters and events (the events are taken).
    pub fn state(&self) -> StreamState {
        let mut s = lock(&self.shared.2);
        let out = s.clone();
        s.events.clear();
        out
    }

    /// Pictures logged so far.
    pub fn frames(&self) -> u64 {
        lock(&self.shared.2).frames
    }

    /// Whether the logging thread has nothing left to do.
    pub fn idle(&self) -> bool {
        lock(&self.shared.0).pictures.is_empty()
    }
}

impl Drop for RerunStream {
    /// Closes the stream: the thread logs what is queued, flushes (within the live stream's
    /// flush timeout) and ends.
    fn drop(&mut self) {
        let (inbox, cv, _) = &*self.shared;
        lock(inbox).quit = true;
        cv.notify_one();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn logging_thread(opts: &LiveOptions, shared: &Shared) {
    let (inbox, cv, state) = shared;
    let mut rec = match Live::open(opts, None) {
        Ok((live, ev)) => {
            let mut s = lock(state);
            s.open = true;
            s.events.push(ev);
            Recorder::live_only(live)
        }
        Err(ev) => {
            let mut s = lock(state);
            s.failed = true;
            s.events.push(ev);
            return;
        }
    };
    loop {
        let (snapshot, rows, opts) = {
            let mut q = lock(inbox);
            loop {
                if let Some(p) = q.pictures.pop_front() {
                    break p;
                }
                if q.quit {
                    drop(q);
                    finish(rec, state);
                    return;
                }
                q = cv.wait(q).unwrap_or_else(|e| e.into_inner());
            }
        };
        // An entity that cannot be encoded is left out of this picture; the next one tries
        // again.
        for r in &rows {
            let _ = rec.log_series(r);
        }
        let _ = rec.log_snapshot(&snapshot, &opts);
        let events = rec.take_events();
        let dropped = rec.live().map_or(0, |l| l.stats().frames_dropped);
        let mut s = lock(state);
        s.rows = rec.rows();
        s.frames = rec.frames();
        s.viewer_dropped = dropped;
        s.events.extend(events);
    }
}

fn finish(rec: Recorder, state: &Mutex<StreamState>) {
    let done = rec.finish();
    let mut s = lock(state);
    s.open = false;
    if let Ok(done) = done {
        s.events.extend(done.events);
    }
}

/// The switch in the controls, with its URL field and the stream it opens.
pub struct StreamSwitch {
    pub on: bool,
    /// The viewer's address (empty: the SDK's default).
    pub url: String,
    stream: Option<RerunStream>,
    /// Series rows already queued, and the snapshot queued last.
    rows_sent: usize,
    last: Option<Arc<Snapshot>>,
    state: StreamState,
}

impl StreamSwitch {
    /// Off, unless asked for with a URL (empty: the SDK's default).
    pub fn new(connect: Option<&str>) -> StreamSwitch {
        StreamSwitch {
            on: connect.is_some(),
            url: connect.unwrap_or_default().to_string(),
            stream: None,
            rows_sent: 0,
            last: None,
            state: StreamState::default(),
        }
    }

    /// Opens or closes the stream as the switch says and queues the picture the view shows
    /// when it is new, with the series rows up to its step. Returns a line for the status
    /// when something happened to the stream.
    pub fn sync(
        &mut self,
        shown: Option<&Arc<Snapshot>>,
        rows: &SharedLog<SeriesRow>,
        opts: RecordOptions,
    ) -> Option<String> {
        if !self.on {
            if let Some(s) = self.stream.take() {
                // Closing waits for the viewer (within its flush timeout): not in the frame.
                let _ = std::thread::Builder::new()
                    .name("fivefold-rerun-close".into())
                    .spawn(move || drop(s));
            }
            return None;
        }
        if self.stream.is_none() {
            self.rows_sent = 0;
            self.last = None;
            self.stream = Some(RerunStream::start(&self.url));
        }
        let stream = self.stream.as_ref()?;
        self.state = stream.state();
        let line = self.state.events.last().map(|e| e.to_string());
        if self.state.failed {
            self.on = false;
            self.stream = None;
            return line;
        }
        if let Some(s) = shown
            && !self.last.as_ref().is_some_and(|l| Arc::ptr_eq(l, s))
        {
            if rows.len() < self.rows_sent || self.last.as_ref().is_some_and(|l| l.step > s.step) {
                // The simulation was reset: its series starts again.
                self.rows_sent = 0;
            }
            let mut new_rows = Vec::new();
            while let Some(r) = rows.get(self.rows_sent).filter(|r| r.step <= s.step) {
                new_rows.push(*r);
                self.rows_sent += 1;
            }
            stream.push(s.clone(), new_rows, opts);
            self.last = Some(s.clone());
        }
        line
    }

    /// Pictures logged so far by the open stream.
    pub fn frames(&self) -> u64 {
        self.stream.as_ref().map_or(0, |s| s.frames())
    }

    /// Whether the stream is open and has logged every queued picture.
    pub fn caught_up(&self) -> bool {
        self.stream.as_ref().is_some_and(|s| s.idle())
    }

    /// The switch, the URL field and the counters.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        ui.checkbox(&mut self.on, "Stream to Rerun").on_hover_text(
            "Log every picture the view takes, with the time series, to a Rerun viewer",
        );
        ui.add_enabled(
            !self.on,
            egui::TextEdit::singleline(&mut self.url)
                .hint_text(rerun::DEFAULT_CONNECT_URL)
                .desired_width(f32::INFINITY),
        )
        .on_hover_text("rerun+http://HOST:PORT/proxy of a viewer or proxy (empty: the default)");
        if self.on && self.state.open {
            let s = &self.state;
            let mut line = format!("{} pictures, {} rows sent", s.frames, s.rows);
            if s.skipped + s.viewer_dropped > 0 {
                line += &format!(", {} left out", s.skipped + s.viewer_dropped);
            }
            ui.weak(line);
        }
    }
}

impl ExplorerApp {
    /// Keeps the stream in step with the switch and queues each new picture of the view.
    pub(super) fn sync_rerun(&mut self) {
        let empty = SharedLog::default();
        let rows = self.frame.as_ref().map_or(&empty, |f| &f.series.rows);
        let opts = record_options(
            self.opts.color_by == crate::render::view::ColorBy::VelocityY,
            self.opts.show_strong,
        );
        if let Some(line) = self.rerun.sync(self.shown.as_ref(), rows, opts) {
            self.status = line;
        }
    }
}
