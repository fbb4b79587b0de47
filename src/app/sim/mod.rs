//! The simulation thread: it owns the world (as a [`crate::run::RunState`]) and trades the
//! window's [`SimCommand`]s for [`SimFrame`]s, published through a latest-wins slot, so neither
//! the window nor the simulation ever waits on the other. The loop itself is in `worker`.

mod command;
mod frame;
mod sync;
mod worker;

use worker::Sim;

pub use command::{Param, SimCommand};
pub use frame::Mark;
pub use frame::{GrainCells, Series, SimFrame};
pub use sync::{Latest, SharedLog};

use crate::run::RunState;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Sender, channel};
use std::time::{Duration, Instant};

/// Raises the calling thread's nice value by 5 (Linux: per thread). Best effort.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: plain syscalls on the calling thread's own id; failure only leaves the priority.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        let now = libc::getpriority(libc::PRIO_PROCESS, tid);
        libc::setpriority(libc::PRIO_PROCESS, tid, (now + 5).min(19));
    }
}

/// Runs `f` (the simulation) on a worker pool of its own, a notch below the window in
/// priority: it still takes every idle cycle, but a frame the window needs is drawn at once
/// instead of queueing behind a step. The workers inherit the notch; a second notch lets every
/// wake-up of the window preempt a worker and stall its partner.
fn in_own_pool(f: impl FnOnce() + Send) {
    lower_priority();
    // Sized without touching rayon's global pool: made from this thread, its workers would
    // take this thread's name and notch, though they serve the window (its own
    // tessellations), whose CPU budget counts threads by name.
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(workers)
        .thread_name(|i| format!("fivefold-sim-{i}"))
        .build();
    // The first build runs on the simulation's workers too.
    match pool {
        Ok(pool) => pool.install(f),
        Err(_) => f(),
    }
}

/// The window's side of the simulation thread.
pub struct SimHandle {
    tx: Sender<SimCommand>,
    latest: Latest<SimFrame>,
    thread: Option<std::thread::JoinHandle<()>>,
    alive: Arc<AtomicBool>,
    /// Steps run since the thread started (across resets), updated after every batch of
    /// steps: read at any time (the window benchmark) without waiting for a published frame.
    steps_run: Arc<AtomicU64>,
    /// The window waits for the next frame: its publication calls `notify`.
    wanted: Arc<AtomicBool>,
}

/// What the simulation thread shares with its handle: the slot it publishes into, the wake-up
/// it calls, the count of steps it has run and the window's wish for the next frame.
pub(super) struct Links {
    pub latest: Latest<SimFrame>,
    pub notify: Option<Box<dyn Fn() + Send>>,
    pub steps_run: Arc<AtomicU64>,
    /// Set by the window when it waits for the next frame (`SimHandle::want_next`).
    pub wanted: Arc<AtomicBool>,
}

/// What the simulation starts from.
#[derive(Clone, Debug)]
pub enum SimStart {
    /// A scene (its text and the file name it goes by), built from its loose start.
    Scene { text: String, file: String },
    /// A saved run state (a checkpoint, or the default scene's compacted state): the window
    /// opens on it, and Reset comes back to it.
    State(Box<RunState>),
}

impl SimHandle {
    /// Starts the thread on `scene` (text and file name for the run state) from its loose
    /// start; `notify` is called after each publication (e.g. to request a repaint).
    pub fn spawn(
        scene_text: String,
        file: String,
        running: bool,
        notify: Option<Box<dyn Fn() + Send>>,
    ) -> SimHandle {
        let start = SimStart::Scene {
            text: scene_text,
            file,
        };
        SimHandle::spawn_from(start, running, notify)
    }

    /// Starts the thread on `start`; `notify` is called after each publication.
    pub fn spawn_from(
        start: SimStart,
        running: bool,
        notify: Option<Box<dyn Fn() + Send>>,
    ) -> SimHandle {
        let (tx, rx) = channel();
        let links = Links {
            latest: Latest::default(),
            notify,
            steps_run: Arc::new(AtomicU64::new(0)),
            wanted: Arc::new(AtomicBool::new(false)),
        };
        let alive = Arc::new(AtomicBool::new(true));
        let (latest, steps_run, wanted) = (
            links.latest.clone(),
            links.steps_run.clone(),
            links.wanted.clone(),
        );
        let a2 = alive.clone();
        let thread = std::thread::Builder::new()
            .name("fivefold-sim".into())
            .spawn(move || {
                in_own_pool(move || Sim::new(start, running, links).serve(rx));
                a2.store(false, Ordering::SeqCst);
            })
            .expect("spawning the simulation thread");
        SimHandle {
            tx,
            latest,
            thread: Some(thread),
            alive,
            steps_run,
            wanted,
        }
    }

    /// Asks for a wake-up (`notify`) when the next frame is published; returns whether one
    /// already waits to be taken (then no wake-up comes for it).
    pub fn want_next(&self) -> bool {
        self.wanted.store(true, Ordering::SeqCst);
        // Checked after the flag is up: a frame published in between is not missed.
        self.latest.is_full()
    }

    /// Steps run since the thread started, across resets (as of its last batch of steps).
    pub fn steps_run(&self) -> u64 {
        self.steps_run.load(Ordering::Relaxed)
    }

    pub fn send(&self, c: SimCommand) {
        let _ = self.tx.send(c);
    }

    /// The newest frame since the last call, if any.
    pub fn take(&self) -> Option<Arc<SimFrame>> {
        self.latest.take()
    }

    pub fn is_alive(&self) -> bool {
        self.alive.load(Ordering::SeqCst)
    }

    /// Waits (up to `timeout`) for a frame satisfying `pred`; for tests and benchmarks.
    pub fn wait_for(
        &self,
        timeout: Duration,
        mut pred: impl FnMut(&SimFrame) -> bool,
    ) -> Option<Arc<SimFrame>> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if let Some(f) = self.take()
                && pred(&f)
            {
                return Some(f);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    }
}

impl Drop for SimHandle {
    fn drop(&mut self) {
        let _ = self.tx.send(SimCommand::Quit);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
