//! Explorer logic without a window: the simulation thread's commands, and the window's state
//! driven through `ExplorerApp::draw` on a bare egui context (no wgpu picture: `gpu = None`).

use fivefold::app::sim::{Param, SimCommand, SimHandle};
use fivefold::app::{ExplorerApp, ExplorerOptions};
use fivefold::render::view::ColorBy;
use fivefold::scene::DEFAULT_SCENE;
use std::time::Duration;

const T: Duration = Duration::from_secs(120);

fn paused_sim() -> SimHandle {
    SimHandle::spawn(DEFAULT_SCENE.into(), "default.toml".into(), false, None)
}

#[test]
fn pause_stops_the_step_counter_and_step_advances_by_one() {
    let sim = paused_sim();
    let f = sim.wait_for(T, |_| true).expect("first frame");
    assert!(!f.running);
    let s0 = f.snapshot.step;
    sim.send(SimCommand::Step);
    let f = sim.wait_for(T, |f| f.snapshot.step != s0).unwrap();
    assert_eq!(f.snapshot.step, s0 + 1);
    sim.send(SimCommand::StepsPerFrame(5));
    sim.send(SimCommand::Run);
    let f = sim.wait_for(T, |f| f.snapshot.step >= s0 + 20).unwrap();
    assert!(f.running);
    sim.send(SimCommand::Pause);
    let f = sim.wait_for(T, |f| !f.running).unwrap();
    let paused_at = f.snapshot.step;
    std::thread::sleep(Duration::from_millis(300));
    if let Some(f) = sim.take() {
        assert_eq!(f.snapshot.step, paused_at, "stepped while paused");
    }
    sim.send(SimCommand::Step);
    let f = sim.wait_for(T, |f| f.snapshot.step != paused_at).unwrap();
    assert_eq!(f.snapshot.step, paused_at + 1);
}

#[test]
fn parameters_reset_and_errors_keep_the_thread_alive() {
    let sim = paused_sim();
    sim.wait_for(T, |_| true).unwrap();
    sim.send(SimCommand::SetParam(Param::Friction, 0.3));
    let f = sim.wait_for(T, |f| f.pending_reset).unwrap();
    assert_eq!(f.scene.material.friction, 0.3);
    sim.send(SimCommand::SetParam(Param::Pressure, 2.0e4));
    sim.send(SimCommand::Reset);
    let f = sim
        .wait_for(T, |f| !f.pending_reset && f.snapshot.step == 0)
        .unwrap();
    assert_eq!(f.snapshot.material.friction, 0.3);
    assert_eq!(f.scene.shear.as_ref().unwrap().pressure, 2.0e4);
    // A missing scene file is reported, the thread lives on and the old scene stays.
    sim.send(SimCommand::Load("/nonexistent/scene.toml".into()));
    let f = sim.wait_for(T, |f| f.error.is_some()).unwrap();
    assert!(f.error.as_ref().unwrap().contains("nonexistent"));
    assert!(sim.is_alive());
    sim.send(SimCommand::Step);
    let f = sim.wait_for(T, |f| f.snapshot.step == 1).unwrap();
    assert_eq!(f.scene_name, "default");
    // A broken scene file: its error (file and key) is shown, the current scene stays.
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.toml");
    std::fs::write(
        &bad,
        fivefold::scene::DEFAULT_SCENE.replace("friction = 0.5", "friction = -1.0"),
    )
    .unwrap();
    sim.send(SimCommand::Reset);
    sim.send(SimCommand::Load(bad.clone()));
    let f = sim
        .wait_for(T, |f| {
            f.error.as_ref().is_some_and(|e| e.contains("broken.toml"))
        })
        .unwrap();
    assert!(
        f.error.as_ref().unwrap().contains("material.friction"),
        "{:?}",
        f.error
    );
    assert_eq!(f.scene_name, "default");
    // A panic inside the simulation is caught and shown; the thread keeps serving commands.
    sim.send(SimCommand::InjectPanic);
    sim.send(SimCommand::Step);
    let f = sim
        .wait_for(T, |f| {
            f.error
                .as_ref()
                .is_some_and(|e| e.contains("injected fault"))
        })
        .unwrap();
    assert!(sim.is_alive(), "{:?}", f.error);
    sim.send(SimCommand::Reset);
    let f = sim
        .wait_for(T, |f| f.error.is_none() && f.snapshot.step == 0)
        .unwrap();
    assert_eq!(f.scene_name, "default");
}

fn run_frame(ctx: &egui::Context, app: &mut ExplorerApp) {
    let input = egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(1280.0, 800.0),
        )),
        ..Default::default()
    };
    let _ = ctx.run_ui(input, |ui| app.draw(ui, None));
}

/// A window on `scene`, stepped until `ready` holds for it.
fn app_until(
    scene: String,
    args: &ExplorerOptions,
    ready: impl Fn(&ExplorerApp) -> bool,
) -> (egui::Context, ExplorerApp) {
    let mut app = ExplorerApp::new(scene, "default.toml".into(), args, None);
    let ctx = egui::Context::default();
    let t0 = std::time::Instant::now();
    while !ready(&app) && t0.elapsed() < T {
        run_frame(&ctx, &mut app);
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(ready(&app), "the simulation thread did not get there");
    (ctx, app)
}

fn paused_app() -> (egui::Context, ExplorerApp) {
    let args = ExplorerOptions {
        paused: true,
        ..ExplorerOptions::default()
    };
    app_until(DEFAULT_SCENE.into(), &args, |app| app.frame.is_some())
}

#[test]
fn window_logic_picks_a_grain_and_shows_its_id() {
    let (ctx, mut app) = paused_app();
    run_frame(&ctx, &mut app);
    let s = app.snapshot().unwrap().clone();
    let k = 77;
    // Aim the camera at grain k from inside it and click the centre of the view.
    app.auto_camera = false;
    app.camera.target = s.pos[k].as_vec3().to_array();
    app.camera.distance = 0.5 * s.radius[k] as f32;
    assert_eq!(app.pick_at((0.0, 0.0), 16.0 / 9.0), Some(k));
    let lines = app.inspector();
    assert_eq!(lines[0].0, "id");
    assert!(
        lines[0].1.starts_with(&format!("{} (grain)", s.ids[k])),
        "{:?}",
        lines[0]
    );
    assert!(lines.iter().any(|(n, _)| n == "LFFS"));
    assert!(lines.iter().any(|(n, _)| n == "Voronoi index"));
    run_frame(&ctx, &mut app);
}

#[test]
fn window_colour_by_switch_changes_the_picture() {
    let (ctx, mut app) = paused_app();
    run_frame(&ctx, &mut app);
    let a = app.render_rgba(320, 180).unwrap();
    app.opts.color_by = ColorBy::Spin;
    run_frame(&ctx, &mut app);
    let label = app.current_view().unwrap().label.clone().unwrap();
    assert_eq!(label.title, "spin |w|");
    assert_eq!(label.unit, "rad/s");
    let b = app.render_rgba(320, 180).unwrap();
    let differing = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
    assert!(differing > 1000, "only {differing} pixels differ");
}

#[test]
fn window_step_button_path_advances_by_one() {
    let (ctx, mut app) = paused_app();
    let s0 = app.snapshot().unwrap().step;
    app.send(SimCommand::Step);
    let t0 = std::time::Instant::now();
    while app.snapshot().unwrap().step == s0 && t0.elapsed() < T {
        run_frame(&ctx, &mut app);
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(app.snapshot().unwrap().step, s0 + 1);
    assert!(!app.frame.as_ref().unwrap().running);
}

#[test]
fn run_for_runs_its_steps_pauses_and_reports_them() {
    let sim = paused_sim();
    let f = sim.wait_for(T, |_| true).unwrap();
    let (s0, run0) = (f.snapshot.step, sim.steps_run());
    // 37 is not a multiple of the 20 steps a batch: the last batch must be cut short.
    sim.send(SimCommand::RunFor { steps: 37, id: 7 });
    let f = sim
        .wait_for(T, |f| f.ran_for.is_some_and(|r| r.0 == 7))
        .unwrap();
    let (_, steps, took) = f.ran_for.unwrap();
    assert_eq!(steps, 37);
    assert!(!f.running, "it pauses after its steps");
    assert_eq!(f.snapshot.step, s0 + 37);
    assert_eq!(sim.steps_run(), run0 + 37);
    assert!(took > Duration::ZERO);
    // A reset starts the world again but not the count of steps run.
    sim.send(SimCommand::Reset);
    sim.send(SimCommand::RunFor { steps: 5, id: 8 });
    let f = sim
        .wait_for(T, |f| f.ran_for.is_some_and(|r| r.0 == 8))
        .unwrap();
    assert_eq!(f.snapshot.step, 5);
    assert_eq!(sim.steps_run(), run0 + 42);
    // A single step counts too.
    sim.send(SimCommand::Step);
    sim.wait_for(T, |f| f.snapshot.step == 6).unwrap();
    assert_eq!(sim.steps_run(), run0 + 43);
}

#[test]
fn shared_tessellation_values_follow_grain_ids() {
    use fivefold::analysis::grain::cell_values;
    use fivefold::app::sim::GrainCells;
    let sim = paused_sim();
    let f = sim.wait_for(T, |_| true).unwrap();
    let s = (*f.snapshot).clone();
    let (lffs, packing) = cell_values(&s).unwrap();
    let n = s.n_free;
    let cells = GrainCells::new(s.step, &s.ids[..n], &lffs, &packing);
    // The same grains in another order (as after a renumbering): values travel with the ids.
    let mut t = s.clone();
    let perm: Vec<usize> = (0..n).rev().collect();
    for (k, &i) in perm.iter().enumerate() {
        t.ids[k] = s.ids[i];
    }
    let got = cells.values_for(&t, ColorBy::Lffs).unwrap();
    for (k, &i) in perm.iter().enumerate() {
        assert!(
            got[k] == lffs[i] || (got[k].is_nan() && lffs[i].is_nan()),
            "grain {} at {k}",
            t.ids[k]
        );
    }
    let phi = cells.values_for(&s, ColorBy::LocalPacking).unwrap();
    assert!(
        phi.iter()
            .zip(&packing)
            .all(|(a, b)| a == b || (a.is_nan() && b.is_nan()))
    );
    assert!(
        lffs.iter().any(|x| x.is_finite() && *x > 0.0),
        "a real tessellation"
    );
    // Fields the tessellation does not give, and grains it never saw, get none.
    assert!(cells.values_for(&s, ColorBy::Spin).is_none());
    let mut u = s.clone();
    u.ids[0] = u32::MAX - 1;
    assert!(cells.values_for(&u, ColorBy::Lffs).is_none());
}

/// New snapshots the view adopts in `seconds` of frames while the simulation runs.
fn adoptions(app: &mut ExplorerApp, ctx: &egui::Context, seconds: f64) -> usize {
    let t0 = std::time::Instant::now();
    let mut last = app.snapshot().map(|s| s.step);
    let mut n = 0;
    while t0.elapsed().as_secs_f64() < seconds {
        run_frame(ctx, app);
        let now = app.snapshot().map(|s| s.step);
        if now != last {
            n += 1;
            last = now;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    n
}

#[test]
fn running_view_keeps_to_the_cpu_budget() {
    let args = ExplorerOptions {
        steps_per_frame: Some(5),
        ..ExplorerOptions::default()
    };
    // Sheared ten times as far: it cannot finish within the test on a fast machine.
    let long = DEFAULT_SCENE.replace("strain = 2.0 ", "strain = 20.0 ");
    assert_ne!(long, DEFAULT_SCENE);
    let (ctx, mut app) = app_until(long, &args, |app| {
        app.frame.as_ref().is_some_and(|f| f.running)
    });
    // As if measured: pictures that cost one second's budget each (share × cores CPU s).
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cost = f64::from(app.budget.share) * cores as f64;
    let t = std::time::Instant::now();
    // Whatever the window has read so far is dropped: these are the readings.
    app.budget.interrupt();
    app.budget.observe(t, 0, 0);
    app.budget
        .observe(t + Duration::from_secs(2), (10.0 * cost * 1e9) as u64, 10);
    assert!((app.picture_interval() - 1.0).abs() < 1e-3);
    // Within the budget: one new picture a second (the first may come at once).
    let within = adoptions(&mut app, &ctx, 2.5);
    assert!((1..=4).contains(&within), "{within} pictures in 2.5 s");
    // Without it, the view follows at `view_rate` (30 a second).
    app.budget_on = false;
    assert!((app.picture_interval() - 1.0 / app.view_rate).abs() < 1e-6);
    let free = adoptions(&mut app, &ctx, 2.5);
    assert!(free >= 10, "{free} pictures in 2.5 s without the budget");
}

#[test]
fn window_cpu_flag_takes_a_share_and_names_bad_ones() {
    use clap::Parser;
    use fivefold::cmd::{Cli, Command};
    let share = |args: &[&str]| match Cli::try_parse_from(args) {
        Ok(Cli {
            command: Some(Command::Gui(g)),
        }) => Ok(g.window_cpu),
        Ok(other) => panic!("not the gui: {other:?}"),
        Err(e) => Err(e.to_string()),
    };
    assert_eq!(share(&["fivefold", "gui"]), Ok(None));
    assert_eq!(
        share(&["fivefold", "gui", "--window-cpu", "5"]),
        Ok(Some(5.0))
    );
    assert_eq!(
        share(&["fivefold", "gui", "--window-cpu", "12.5%"]),
        Ok(Some(12.5))
    );
    assert_eq!(
        share(&["fivefold", "gui", "--window-cpu", "0.1"]),
        Ok(Some(0.1))
    );
    for bad in ["0", "0.01", "150", "-3", "lots"] {
        let e = share(&["fivefold", "gui", "--window-cpu", bad]).unwrap_err();
        assert!(e.contains("--window-cpu") && e.contains(bad), "{bad}: {e}");
    }
    // The share reaches the budget.
    let args = ExplorerOptions {
        paused: true,
        window_cpu: Some(5.0),
        ..ExplorerOptions::default()
    };
    let app = ExplorerApp::new(DEFAULT_SCENE.into(), "default.toml".into(), &args, None);
    assert!((app.budget.share - 0.05).abs() < 1e-6);
}

#[test]
fn the_simulation_threads_carry_the_name_the_budget_leaves_out() {
    use fivefold::app::budget::SIM_THREAD_PREFIX;
    if std::fs::metadata("/proc/self/task").is_err() {
        return; // no /proc: the budget reads nothing either
    }
    let sim = SimHandle::spawn(DEFAULT_SCENE.into(), "default.toml".into(), true, None);
    let s0 = sim.wait_for(T, |_| true).unwrap().snapshot.step;
    sim.wait_for(T, |f| f.snapshot.step >= s0 + 200).unwrap();
    // The threads that step the simulation are named so.
    let named: Vec<(String, u64)> = std::fs::read_dir("/proc/self/task")
        .unwrap()
        .filter_map(|t| {
            let dir = t.ok()?.path();
            let name = std::fs::read_to_string(dir.join("comm")).ok()?;
            let ns = std::fs::read_to_string(dir.join("schedstat")).ok()?;
            let ns = ns.split_whitespace().next()?.parse().ok()?;
            name.starts_with(SIM_THREAD_PREFIX)
                .then(|| (name.trim().to_string(), ns))
        })
        .collect();
    assert!(
        named.iter().any(|(n, _)| n == SIM_THREAD_PREFIX),
        "the simulation thread: {named:?}"
    );
    // Its workers (this test's and other tests' simulations): some of them have run.
    assert!(
        named
            .iter()
            .any(|(n, ns)| n.len() > SIM_THREAD_PREFIX.len() && *ns > 0),
        "its workers: {named:?}"
    );
    // rayon's global pool serves the window (its own tessellations): not named so, even when
    // the simulation started first.
    let global: Vec<String> =
        rayon::broadcast(|_| std::fs::read_to_string("/proc/thread-self/comm").unwrap_or_default());
    assert!(
        global.iter().all(|n| !n.starts_with(SIM_THREAD_PREFIX)),
        "global pool: {global:?}"
    );
    sim.send(SimCommand::Pause);
}
