//! The simulation thread: owns the [`RunState`], takes [`SimCommand`]s over a channel and
//! publishes the newest [`SimFrame`] through a latest-wins slot, so neither the window nor the
//! simulation ever waits on the other. A panic or an error of the simulation is caught, shown in
//! the published frame, and the thread keeps serving commands (a reset or a new scene recovers).

use crate::analysis::grain::Slab as FlowSlab;
use crate::render::view::ColorBy;
use crate::run::{RunState, SeriesRow, StageKind};
use crate::scene::{DEFAULT_SCENE, Scene};
use crate::snapshot::Snapshot;
use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A scene parameter the window can change.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Param {
    /// Confining pressure P, Pa (applies at once to the servo).
    Pressure,
    /// Shear speed v_y0 of the top plate, m/s (applies at once during shear).
    ShearVelocity,
    /// Friction μ (contact parameters are set up at build: needs a reset).
    Friction,
    /// Restitution ε (needs a reset).
    Restitution,
    /// Young's modulus E, Pa (needs a reset).
    YoungsModulus,
    /// Time step as a share of the Rayleigh time (needs a reset).
    DtShare,
}

impl Param {
    pub const ALL: [Param; 6] = [
        Param::Pressure,
        Param::ShearVelocity,
        Param::Friction,
        Param::Restitution,
        Param::YoungsModulus,
        Param::DtShare,
    ];

    pub fn label(&self) -> &'static str {
        match self {
            Param::Pressure => "P (Pa)",
            Param::ShearVelocity => "v_y0 (m/s)",
            Param::Friction => "μ",
            Param::Restitution => "ε",
            Param::YoungsModulus => "E (Pa)",
            Param::DtShare => "dt / T_R",
        }
    }

    /// Whether a change only takes effect after a reset.
    pub fn needs_reset(&self) -> bool {
        !matches!(self, Param::Pressure | Param::ShearVelocity)
    }

    pub fn get(&self, scene: &Scene) -> f64 {
        match self {
            Param::Pressure => scene.shear.as_ref().map_or(0.0, |s| s.pressure),
            Param::ShearVelocity => scene.shear.as_ref().map_or(0.0, |s| s.velocity),
            Param::Friction => scene.material.friction,
            Param::Restitution => scene.material.restitution,
            Param::YoungsModulus => scene.material.youngs_modulus,
            Param::DtShare => scene.time.rayleigh_fraction.unwrap_or(0.1),
        }
    }

    fn set(&self, scene: &mut Scene, v: f64) {
        match self {
            Param::Pressure => {
                if let Some(s) = scene.shear.as_mut() {
                    s.pressure = v
                }
            }
            Param::ShearVelocity => {
                if let Some(s) = scene.shear.as_mut() {
                    s.velocity = v
                }
            }
            Param::Friction => scene.material.friction = v,
            Param::Restitution => scene.material.restitution = v,
            Param::YoungsModulus => scene.material.youngs_modulus = v,
            Param::DtShare => {
                scene.time.dt = None;
                scene.time.rayleigh_fraction = Some(v);
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum SimCommand {
    Run,
    Pause,
    /// One step (pauses first).
    Step,
    /// Steps between published snapshots while running.
    StepsPerFrame(u32),
    /// Rebuild the current scene (with the parameter changes made so far).
    Reset,
    /// Load a scene file and rebuild.
    Load(PathBuf),
    SetParam(Param, f64),
    /// Steps between tessellations for the mean-LFFS series (0: none).
    TessEvery(u64),
    /// Runs `steps` steps (fewer if the scene ends first), then pauses and publishes how long
    /// they took under `id` (the window benchmark's passes).
    RunFor {
        steps: u64,
        id: u32,
    },
    /// Fault injection: the next step panics inside the simulation (the window must show it
    /// and stay alive; used by the tests).
    InjectPanic,
    Quit,
}

/// Append-only list whose clone shares every full chunk, so publishing a frame costs
/// O(chunks) however long the run has been going.
#[derive(Clone, Debug)]
pub struct SharedLog<T> {
    full: Vec<Arc<[T]>>,
    tail: Vec<T>,
}

impl<T> Default for SharedLog<T> {
    fn default() -> Self {
        SharedLog {
            full: Vec::new(),
            tail: Vec::new(),
        }
    }
}

impl<T: Clone> SharedLog<T> {
    const CHUNK: usize = 256;

    pub fn push(&mut self, v: T) {
        self.tail.push(v);
        if self.tail.len() == Self::CHUNK {
            self.full.push(Arc::from(std::mem::take(&mut self.tail)));
        }
    }

    pub fn len(&self) -> usize {
        self.full.len() * Self::CHUNK + self.tail.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn get(&self, k: usize) -> Option<&T> {
        match self.full.get(k / Self::CHUNK) {
            Some(c) => c.get(k % Self::CHUNK),
            None => self.tail.get(k - self.full.len() * Self::CHUNK),
        }
    }

    pub fn iter(&self) -> impl Iterator<Item = &T> {
        self.full.iter().flat_map(|c| c.iter()).chain(&self.tail)
    }

    /// At most `max` items, evenly spaced, first and last included (what a plot needs).
    pub fn sampled(&self, max: usize) -> impl Iterator<Item = &T> {
        let n = self.len();
        let m = n.min(max.max(2));
        (0..m).filter_map(move |k| {
            let idx = if m <= 1 { 0 } else { k * (n - 1) / (m - 1) };
            self.get(idx)
        })
    }
}

/// Time series the window plots.
#[derive(Clone, Debug, Default)]
pub struct Series {
    pub rows: SharedLog<SeriesRow>,
    /// (time s, mean LFFS of the flowing grains).
    pub lffs: SharedLog<[f64; 2]>,
    /// Latest LFFS profile: (height above the bottom plate in d, mean LFFS).
    pub lffs_profile: Vec<[f64; 2]>,
}

/// The simulation's latest tessellation, by grain id. While the simulation runs the window
/// colours LFFS and φ_local with these rather than tessellating every picture again (a second
/// tessellation per picture, 20 ms of CPU on two cores).
#[derive(Debug)]
pub struct GrainCells {
    pub step: u64,
    /// `by_id[id]` = (LFFS, φ_local); NaN for empty cells and for ids of no grain.
    by_id: Vec<[f64; 2]>,
}

impl GrainCells {
    /// From the grains `ids` (in snapshot order) and their values in the same order.
    pub fn new(step: u64, ids: &[u32], lffs: &[f64], packing: &[f64]) -> GrainCells {
        let len = ids.iter().map(|&i| i as usize + 1).max().unwrap_or(0);
        // Ids are dense here (0..n); sparse ones would make a huge table: keep none, so every
        // picture tessellates for itself.
        if len > 16 * ids.len() + 1024 {
            return GrainCells {
                step,
                by_id: Vec::new(),
            };
        }
        let mut by_id = vec![[f64::NAN; 2]; len];
        for ((&id, &l), &p) in ids.iter().zip(lffs).zip(packing) {
            by_id[id as usize] = [l, p];
        }
        GrainCells { step, by_id }
    }

    /// Values of `field` (LFFS or φ_local) for the grains of `s` in its order; `None` for other
    /// fields or when a grain of `s` has no entry.
    pub fn values_for(&self, s: &Snapshot, field: ColorBy) -> Option<Vec<f64>> {
        let k = match field {
            ColorBy::Lffs => 0,
            ColorBy::LocalPacking => 1,
            _ => return None,
        };
        s.ids[..s.n_free]
            .iter()
            .map(|&id| self.by_id.get(id as usize).map(|v| v[k]))
            .collect()
    }
}

/// What the simulation thread publishes.
#[derive(Clone, Debug)]
pub struct SimFrame {
    pub snapshot: Arc<Snapshot>,
    pub series: Arc<Series>,
    /// The last `RunFor` that ended: its id, the steps it ran and how long they took.
    pub ran_for: Option<(u32, u64, Duration)>,
    /// The latest tessellation, and how many steps apart tessellations are.
    pub cells: Option<Arc<GrainCells>>,
    pub tess_every: u64,
    pub running: bool,
    /// Last error or caught panic of the simulation (it is paused then).
    pub error: Option<String>,
    /// The stage being run; `None` once the run is finished.
    pub stage: Option<StageKind>,
    pub strain: f64,
    /// Simulation speed over the last second of running, steps/s.
    pub steps_per_s: f64,
    pub steps_per_frame: u32,
    pub scene_name: String,
    /// The scene as it will be built at the next reset (parameters included).
    pub scene: Arc<Scene>,
    /// Parameters changed since the last build that need a reset.
    pub pending_reset: bool,
}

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

/// Shortest time between two published frames while running (the window draws ≤ 30 frames/s).
const PUBLISH_INTERVAL: Duration = Duration::from_millis(33);

/// Latest-wins slot: the writer replaces, the reader takes the newest (or nothing new).
pub struct Latest<T>(Arc<Mutex<Option<Arc<T>>>>);

impl<T> Clone for Latest<T> {
    fn clone(&self) -> Self {
        Latest(self.0.clone())
    }
}

impl<T> Default for Latest<T> {
    fn default() -> Self {
        Latest(Arc::new(Mutex::new(None)))
    }
}

impl<T> Latest<T> {
    pub fn put(&self, v: Arc<T>) {
        *self.0.lock().unwrap_or_else(|e| e.into_inner()) = Some(v);
    }
    pub fn take(&self) -> Option<Arc<T>> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).take()
    }
    /// Whether a value waits to be taken.
    pub fn is_full(&self) -> bool {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).is_some()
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

impl SimHandle {
    /// Starts the thread on `scene` (text and file name for the run state); `notify` is called
    /// after each publication (e.g. to request a repaint).
    pub fn spawn(
        scene_text: String,
        file: String,
        running: bool,
        notify: Option<Box<dyn Fn() + Send>>,
    ) -> SimHandle {
        let (tx, rx) = channel();
        let latest = Latest::default();
        let alive = Arc::new(AtomicBool::new(true));
        let steps_run = Arc::new(AtomicU64::new(0));
        let wanted = Arc::new(AtomicBool::new(false));
        let (l2, a2, s2, w2) = (
            latest.clone(),
            alive.clone(),
            steps_run.clone(),
            wanted.clone(),
        );
        let thread = std::thread::Builder::new()
            .name("fivefold-sim".into())
            .spawn(move || {
                // The simulation gets its own workers, a notch below the window in priority:
                // it still takes every idle cycle, but a frame the window needs is drawn at
                // once instead of queueing behind a step. The workers inherit the notch; a
                // second one (nice +10) let every wake-up of the window preempt a worker and
                // stall its partner: −22 % instead of −15 % while watching.
                lower_priority();
                // Sized without touching rayon's global pool: made from this thread, its
                // workers would take this thread's name and notch, though they serve the
                // window (its own tessellations), whose CPU budget counts threads by name.
                let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(workers)
                    .thread_name(|i| format!("fivefold-sim-{i}"))
                    .build();
                // The first build runs on the simulation's workers too.
                let start = move || {
                    Sim::new(scene_text, file, running, l2, notify, s2, w2).serve(rx);
                };
                match pool {
                    Ok(pool) => pool.install(start),
                    Err(_) => start(),
                }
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

struct Sim {
    scene: Scene,
    scene_text: String,
    file: String,
    state: Option<RunState>,
    running: bool,
    error: Option<String>,
    steps_per_frame: u32,
    tess_every: u64,
    inject_panic: bool,
    series: Series,
    pending_reset: bool,
    latest: Latest<SimFrame>,
    notify: Option<Box<dyn Fn() + Send>>,
    rate_window: (Instant, u64),
    steps_per_s: f64,
    last_publish: Instant,
    cells: Option<Arc<GrainCells>>,
    step_counter: Arc<AtomicU64>,
    /// Set by the window when it waits for the next frame (`SimHandle::want_next`).
    wanted: Arc<AtomicBool>,
    /// An open `RunFor`: id, first step, step to stop at, start.
    run_for: Option<(u32, u64, u64, Instant)>,
    ran_for: Option<(u32, u64, Duration)>,
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

impl Sim {
    fn new(
        scene_text: String,
        file: String,
        running: bool,
        latest: Latest<SimFrame>,
        notify: Option<Box<dyn Fn() + Send>>,
        step_counter: Arc<AtomicU64>,
        wanted: Arc<AtomicBool>,
    ) -> Sim {
        let (scene, error) = match Scene::parse(&scene_text, &file) {
            Ok(s) => (s, None),
            Err(e) => (
                Scene::parse(DEFAULT_SCENE, "default.toml (embedded)").expect("default scene"),
                Some(format!("{e}; showing the default scene")),
            ),
        };
        let mut sim = Sim {
            scene,
            scene_text,
            file,
            state: None,
            running,
            error,
            steps_per_frame: 20,
            tess_every: 1000,
            inject_panic: false,
            series: Series::default(),
            pending_reset: false,
            latest,
            notify,
            rate_window: (Instant::now(), 0),
            steps_per_s: 0.0,
            last_publish: Instant::now(),
            cells: None,
            step_counter,
            wanted,
            run_for: None,
            ran_for: None,
        };
        sim.rebuild();
        sim
    }

    fn rebuild(&mut self) {
        self.run_for = None;
        self.series = Series::default();
        self.cells = None;
        self.pending_reset = false;
        let scene = self.scene.clone();
        let (file, text) = (self.file.clone(), self.scene_text.clone());
        match std::panic::catch_unwind(|| crate::run::start(&scene, &file, &text)) {
            Ok(Ok((s, _))) => {
                self.series.rows.push(s.row());
                self.state = Some(s);
                if self
                    .error
                    .as_deref()
                    .is_some_and(|e| !e.contains("default scene"))
                {
                    self.error = None;
                }
            }
            Ok(Err(e)) => {
                self.error = Some(e.to_string());
                self.running = false;
            }
            Err(p) => {
                self.error = Some(format!(
                    "panic while building the scene: {}",
                    panic_text(&*p)
                ));
                self.running = false;
            }
        }
        self.tessellate();
        self.publish(true);
    }

    fn handle(&mut self, c: SimCommand) -> bool {
        match c {
            SimCommand::Run => {
                self.start_running();
            }
            SimCommand::Pause => {
                self.running = false;
                self.run_for = None;
            }
            SimCommand::RunFor { steps, id } => {
                if self.start_running() {
                    self.run_for = Some((
                        id,
                        self.step(),
                        self.step().saturating_add(steps),
                        Instant::now(),
                    ));
                }
            }
            SimCommand::Step => {
                self.running = false;
                self.advance(1);
            }
            SimCommand::StepsPerFrame(n) => self.steps_per_frame = n.max(1),
            SimCommand::Reset => {
                self.error = None;
                self.rebuild();
            }
            SimCommand::Load(path) => match std::fs::read_to_string(&path)
                .map_err(|e| format!("{}: {e}", path.display()))
                .and_then(|t| {
                    let f = path.display().to_string();
                    Scene::parse(&t, &f)
                        .map(|s| (s, t, f))
                        .map_err(|e| e.to_string())
                }) {
                Ok((s, t, f)) => {
                    self.scene = s;
                    self.scene_text = t;
                    self.file = f;
                    self.error = None;
                    self.rebuild();
                }
                Err(e) => self.error = Some(e),
            },
            SimCommand::SetParam(p, v) => {
                p.set(&mut self.scene, v);
                self.scene_text = toml::to_string(&self.scene).unwrap_or_default();
                if p.needs_reset() {
                    self.pending_reset = true;
                } else if let Some(st) = self.state.as_mut() {
                    apply_live(st, p, v);
                }
            }
            SimCommand::TessEvery(n) => self.tess_every = n,
            SimCommand::InjectPanic => self.inject_panic = true,
            SimCommand::Quit => return false,
        }
        self.publish(true);
        true
    }

    /// Runs from now on unless the scene is finished or failed; whether it runs.
    fn start_running(&mut self) -> bool {
        if self.state.as_ref().is_some_and(|s| !s.finished) && self.error.is_none() {
            self.running = true;
            self.rate_window = (Instant::now(), self.step());
        }
        self.running
    }

    fn step(&self) -> u64 {
        self.state.as_ref().map_or(0, |s| s.world.step)
    }

    /// Advances `n` steps, catching errors and panics.
    fn advance(&mut self, n: u32) {
        let Some(state) = self.state.as_mut() else {
            return;
        };
        let first = state.world.step;
        let tess_every = self.tess_every;
        let mut rows = Vec::new();
        let mut want_tess = false;
        let inject = std::mem::take(&mut self.inject_panic);
        let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
            if inject {
                panic!("injected fault in the simulation thread");
            }
            for _ in 0..n {
                let going = state.advance()?;
                let step = state.world.step;
                if step.is_multiple_of(50) {
                    rows.push(state.row());
                }
                if tess_every > 0 && step.is_multiple_of(tess_every) {
                    want_tess = true;
                }
                if !going {
                    break;
                }
            }
            Ok::<(), crate::run::RunError>(())
        }));
        let finished = state.finished;
        for r in rows {
            self.series.rows.push(r);
        }
        match result {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                self.error = Some(format!("step {}: {e}", self.step()));
                self.running = false;
            }
            Err(p) => {
                self.error = Some(format!(
                    "the simulation panicked at step {}: {}",
                    self.step(),
                    panic_text(&*p)
                ));
                self.running = false;
                // The state may be half-updated: keep it for inspection, but do not run on.
                if let Some(s) = self.state.as_mut() {
                    s.halt();
                }
            }
        }
        if finished {
            self.running = false;
        }
        self.step_counter
            .fetch_add(self.step().saturating_sub(first), Ordering::Relaxed);
        if want_tess {
            self.tessellate();
        }
    }

    /// Mean LFFS and its profile (skipped silently when the tessellation fails).
    fn tessellate(&mut self) {
        let Some(state) = self.state.as_ref() else {
            return;
        };
        if self.tess_every == 0 {
            return;
        }
        let s = state.snapshot();
        let Ok(Ok((v, packing))) =
            std::panic::catch_unwind(AssertUnwindSafe(|| crate::analysis::grain::cell_values(&s)))
        else {
            return;
        };
        self.cells = Some(Arc::new(GrainCells::new(
            s.step,
            &s.ids[..s.n_free],
            &v,
            &packing,
        )));
        let finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        if finite.is_empty() {
            return;
        }
        self.series
            .lffs
            .push([s.time, finite.iter().sum::<f64>() / finite.len() as f64]);
        let slab = FlowSlab::of(&s);
        let nb = slab.bins(1.0);
        let mut sum = vec![0.0; nb];
        let mut cnt = vec![0usize; nb];
        for (i, x) in v.iter().enumerate() {
            if x.is_finite() {
                let b = slab.bin(s.pos[i].z, 1.0);
                sum[b] += x;
                cnt[b] += 1;
            }
        }
        self.series.lffs_profile = (0..nb)
            .filter(|&b| cnt[b] > 0)
            .map(|b| [b as f64 + 0.5, sum[b] / cnt[b] as f64])
            .collect();
    }

    fn publish(&mut self, force: bool) {
        // A frame the window has not taken yet would only be replaced: building snapshots
        // faster than the window draws them costs the simulation time for nothing.
        if !force && (self.last_publish.elapsed() < PUBLISH_INTERVAL || self.latest.is_full()) {
            return;
        }
        let Some(state) = self.state.as_ref() else {
            // Nothing built: publish an empty snapshot so the window can show the error.
            return;
        };
        self.last_publish = Instant::now();
        let stage = state.active_stage();
        let f = SimFrame {
            snapshot: Arc::new(state.snapshot()),
            series: Arc::new(self.series.clone()),
            cells: self.cells.clone(),
            tess_every: self.tess_every,
            ran_for: self.ran_for,
            running: self.running,
            error: self.error.clone(),
            stage,
            strain: state.strain(),
            steps_per_s: self.steps_per_s,
            steps_per_frame: self.steps_per_frame,
            scene_name: self.scene.name.clone(),
            scene: Arc::new(self.scene.clone()),
            pending_reset: self.pending_reset,
        };
        self.latest.put(Arc::new(f));
        // Only changes of state, or a window waiting for this frame, wake the window; while
        // running it fetches frames at its own picture rate (a wake-up per frame would
        // repaint it 30 times a second).
        let wanted = self.wanted.swap(false, Ordering::SeqCst);
        if (force || wanted)
            && let Some(n) = &self.notify
        {
            n();
        }
    }

    fn serve(&mut self, rx: Receiver<SimCommand>) {
        loop {
            // Commands first; block only while paused.
            let next = if self.running {
                match rx.try_recv() {
                    Ok(c) => Some(c),
                    Err(std::sync::mpsc::TryRecvError::Empty) => None,
                    Err(std::sync::mpsc::TryRecvError::Disconnected) => return,
                }
            } else {
                match rx.recv_timeout(Duration::from_millis(200)) {
                    Ok(c) => Some(c),
                    Err(RecvTimeoutError::Timeout) => None,
                    Err(RecvTimeoutError::Disconnected) => return,
                }
            };
            if let Some(c) = next {
                if !self.handle(c) {
                    return;
                }
                continue;
            }
            if self.running {
                let n = match self.run_for {
                    Some((_, _, target, _)) => target
                        .saturating_sub(self.step())
                        .min(u64::from(self.steps_per_frame))
                        as u32,
                    None => self.steps_per_frame,
                };
                self.advance(n);
                if let Some((id, first, target, t0)) = self.run_for
                    && (self.step() >= target || !self.running)
                {
                    self.ran_for = Some((id, self.step() - first, t0.elapsed()));
                    self.run_for = None;
                    self.running = false;
                }
                let (t0, s0) = self.rate_window;
                let el = t0.elapsed().as_secs_f64();
                if el >= 1.0 {
                    self.steps_per_s = (self.step().saturating_sub(s0)) as f64 / el;
                    self.rate_window = (Instant::now(), self.step());
                }
                let stopped = !self.running;
                self.publish(stopped);
            }
        }
    }
}

/// Applies a live parameter to the running state.
fn apply_live(st: &mut RunState, p: Param, v: f64) {
    match p {
        Param::Pressure => st.set_pressure(v),
        Param::ShearVelocity => st.set_shear_velocity(v),
        _ => {}
    }
}
