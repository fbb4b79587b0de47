//! The explorer keeps the flow going: it opens on the default scene's compacted state (shipped
//! in `assets/`), shears past the strain target when asked, marks live parameter changes on the
//! plots, and answers its keys as soon as it has focus.

use egui_kittest::kittest::Queryable;
use egui_kittest::wgpu::{WgpuTestRenderer, create_render_state, default_wgpu_setup};
use egui_kittest::{Harness, HarnessBuilder};
use fivefold::app::sim::{Param, SimCommand, SimStart};
use fivefold::app::start::{COMPACTED_DEFAULT, DEFAULT_FILE, compacted_default, write_compacted};
use fivefold::app::{ExplorerApp, ExplorerOptions};
use fivefold::observe::StageKind;
use fivefold::render::view::ColorBy;
use fivefold::scene::DEFAULT_SCENE;
use std::time::{Duration, Instant};

const T: Duration = Duration::from_secs(300);

#[test]
fn the_shipped_compacted_state_is_the_default_scenes_own_compaction() {
    let dir = tempfile::tempdir().unwrap();
    let made = write_compacted(DEFAULT_SCENE, DEFAULT_FILE, dir.path()).unwrap();
    // Compaction ended on the last step: the state has just entered the shear.
    assert_eq!(made.active_stage(), Some(StageKind::Shear));
    assert_eq!(made.stage_step, 0);
    let bytes = std::fs::read(dir.path().join("checkpoint.bin")).unwrap();
    assert!(
        bytes == COMPACTED_DEFAULT,
        "assets/default-compacted/checkpoint.bin is not the default scene's compaction \
         ({} bytes made, {} shipped): make it again with \
         `fivefold gui --write-compacted assets/default-compacted`",
        bytes.len(),
        COMPACTED_DEFAULT.len()
    );
    let shipped = compacted_default().expect("the shipped state reads");
    assert_eq!(shipped.world.step, made.world.step);
    assert_eq!(shipped.scene_text, DEFAULT_SCENE);
}

/// The window as `fivefold gui` opens it: on the compacted default, paused.
fn harness_on_compacted(steps_per_frame: u32) -> Harness<'static, ExplorerApp> {
    let rs = create_render_state(
        default_wgpu_setup(),
        egui_wgpu::RendererOptions::PREDICTABLE,
    );
    let options = ExplorerOptions {
        paused: true,
        steps_per_frame: Some(steps_per_frame),
        ..ExplorerOptions::default()
    };
    let start = SimStart::State(Box::new(compacted_default().unwrap()));
    let app = ExplorerApp::with_start(start, &options, None);
    let view_rs = rs.clone();
    let mut h = HarnessBuilder::default()
        .with_size([1280.0, 800.0])
        .renderer(WgpuTestRenderer::from_render_state(rs))
        .build_ui_state(
            move |ui, app: &mut ExplorerApp| app.draw(ui, Some(&view_rs)),
            app,
        );
    step_until(&mut h, |app| app.snapshot().is_some());
    h
}

/// Steps the window (real time passes between frames) until `done` holds.
fn step_until(h: &mut Harness<'static, ExplorerApp>, done: impl Fn(&ExplorerApp) -> bool) {
    let t0 = Instant::now();
    while !done(h.state()) {
        assert!(t0.elapsed() < T, "timed out waiting for the window");
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    h.step();
}

fn step_of(h: &Harness<'static, ExplorerApp>) -> u64 {
    h.state().frame.as_ref().map_or(0, |f| f.snapshot.step)
}

fn running(app: &ExplorerApp) -> bool {
    app.frame.as_ref().is_some_and(|f| f.running)
}

#[test]
fn kittest_opens_shearing_and_the_flow_goes_on_past_the_strain_target() {
    let mut h = harness_on_compacted(500);
    {
        let f = h.state().frame.clone().unwrap();
        assert_eq!(f.stage, Some(StageKind::Shear), "opens on the shear");
        assert!(f.resets_to_state && !f.past_target);
    }
    assert!(h.query_by_label("Reset to loose start").is_some());
    h.get_by_label("Run").click();
    step_until(&mut h, |app| {
        app.frame
            .as_ref()
            .is_some_and(|f| f.past_target && f.running)
    });
    let f = h.state().frame.clone().unwrap();
    assert!(f.strain > f.strain_target.unwrap(), "γ {}", f.strain);
    assert!(
        h.query_by_label_contains("past the target").is_some(),
        "the panel says the target was passed"
    );
    // It keeps running past the target until paused.
    let s1 = step_of(&h);
    step_until(&mut h, |app| {
        app.frame.as_ref().is_some_and(|f| f.snapshot.step > s1)
    });
    assert!(running(h.state()));
    h.get_by_label("Pause").click();
    step_until(&mut h, |app| !running(app));
    let paused_at = step_of(&h);
    // Run after the target moves the step counter on.
    h.get_by_label("Run").click();
    step_until(&mut h, |app| {
        running(app) && app.frame.as_ref().unwrap().snapshot.step > paused_at + 100
    });
    assert!(
        h.query_by_label_contains(&format!("step {}", step_of(&h)))
            .is_some()
    );
    // Reset comes back to the compacted state, the loose start is one click away.
    h.get_by_label("Pause").click();
    step_until(&mut h, |app| !running(app));
    let opened_at = compacted_default().unwrap().world.step;
    h.get_by_label("Reset").click();
    step_until(&mut h, |app| {
        app.frame
            .as_ref()
            .is_some_and(|f| f.snapshot.step == opened_at)
    });
    h.get_by_label("Reset to loose start").click();
    step_until(&mut h, |app| {
        app.frame
            .as_ref()
            .is_some_and(|f| f.snapshot.step == 0 && f.stage == Some(StageKind::Compaction))
    });
}

#[test]
fn live_changes_of_p_and_v_are_marked_on_the_time_plots() {
    let mut h = harness_on_compacted(20);
    h.get_by_label("Run").click();
    step_until(&mut h, |app| step_of_app(app) > 200);
    h.state().send(SimCommand::SetParam(Param::Pressure, 2.0e4));
    h.state()
        .send(SimCommand::SetParam(Param::ShearVelocity, 0.5));
    step_until(&mut h, |app| {
        app.frame
            .as_ref()
            .is_some_and(|f| f.series.marks.len() == 2)
    });
    let f = h.state().frame.clone().unwrap();
    let marks = &f.series.marks;
    assert_eq!(marks[0].label, "P (Pa) = 20000");
    assert_eq!(marks[1].label, "v_y0 (m/s) = 0.5");
    assert!(marks[0].time > 0.0 && marks[0].time <= marks[1].time);
    assert!(marks[1].time <= f.snapshot.time);
    assert_eq!(f.scene.shear.as_ref().unwrap().pressure, 2.0e4);
    // The panel follows the flow after the last change: settling, later its steady state.
    assert!(
        h.query_by_label_contains("after v_y0 (m/s) = 0.5: ")
            .is_some(),
        "the panel names the change"
    );
    // A reset to the opening state starts the plots afresh, with the changes kept.
    let opened_at = compacted_default().unwrap().world.step;
    h.state().send(SimCommand::Reset);
    step_until(&mut h, |app| {
        app.frame.as_ref().is_some_and(|f| {
            f.snapshot.step == opened_at && f.series.marks.is_empty() && !f.pending_reset
        })
    });
    assert_eq!(
        h.state()
            .frame
            .as_ref()
            .unwrap()
            .scene
            .shear
            .as_ref()
            .unwrap()
            .velocity,
        0.5
    );
}

fn step_of_app(app: &ExplorerApp) -> u64 {
    app.frame.as_ref().map_or(0, |f| f.snapshot.step)
}

/// The window on the default scene's loose start, paused, with keys pressed straight away.
fn key_harness() -> Harness<'static, ExplorerApp> {
    let options = ExplorerOptions {
        paused: true,
        ..ExplorerOptions::default()
    };
    let app = ExplorerApp::new(DEFAULT_SCENE.into(), "default.toml".into(), &options, None);
    let mut h = HarnessBuilder::default()
        .with_size([1280.0, 800.0])
        .build_ui_state(|ui, app: &mut ExplorerApp| app.draw(ui, None), app);
    step_until(&mut h, |app| app.snapshot().is_some());
    h
}

#[test]
fn kittest_space_runs_and_pauses() {
    let mut h = key_harness();
    assert!(!running(h.state()));
    h.key_press(egui::Key::Space);
    step_until(&mut h, running);
    h.key_press(egui::Key::Space);
    step_until(&mut h, |app| !running(app));
}

#[test]
fn kittest_s_steps_once() {
    let mut h = key_harness();
    let s0 = step_of(&h);
    h.key_press(egui::Key::S);
    step_until(&mut h, |app| step_of_app(app) != s0);
    assert_eq!(step_of(&h), s0 + 1);
    assert!(!running(h.state()));
}

#[test]
fn kittest_h_hides_and_shows_the_panels() {
    let mut h = key_harness();
    assert!(h.query_by_label("Run").is_some());
    h.key_press(egui::Key::H);
    step_until(&mut h, |app| !app.panels);
    assert!(h.query_by_label("Run").is_none());
    h.key_press(egui::Key::H);
    step_until(&mut h, |app| app.panels);
    assert!(h.query_by_label("Run").is_some());
}

#[test]
fn kittest_r_resets_the_view() {
    let mut h = key_harness();
    let home = h.state().camera;
    {
        let app = h.state_mut();
        app.camera.orbit(1.0, 0.3);
        app.auto_camera = false;
    }
    h.step();
    assert_ne!(h.state().camera, home);
    h.key_press(egui::Key::R);
    step_until(&mut h, |app| app.auto_camera);
    assert_eq!(h.state().camera, home, "back to the default camera");
}

#[test]
fn kittest_digits_colour_by_each_field() {
    let mut h = key_harness();
    let keys = [
        egui::Key::Num1,
        egui::Key::Num2,
        egui::Key::Num3,
        egui::Key::Num4,
        egui::Key::Num5,
        egui::Key::Num6,
        egui::Key::Num7,
    ];
    // From the last back to the first, so that each press changes the field.
    for (k, key) in keys.into_iter().enumerate().rev() {
        h.key_press(key);
        step_until(&mut h, |app| app.opts.color_by == ColorBy::ALL[k]);
        // The colour-by box shows the field.
        let name = ColorBy::ALL[k].name();
        let shown: Vec<String> = h
            .query_all_by_role(egui::accesskit::Role::ComboBox)
            .filter_map(|n| n.value())
            .collect();
        assert!(
            shown.iter().any(|v| v.contains(name)),
            "{name} not in {shown:?}"
        );
    }
}

#[test]
fn kittest_question_mark_lists_the_keys() {
    let mut h = key_harness();
    assert!(h.query_by_label("run / pause").is_none());
    h.key_press(egui::Key::Questionmark);
    step_until(&mut h, |app| app.key_list);
    for (key, what) in fivefold::app::KEYS {
        assert!(h.query_by_label(key).is_some(), "{key}");
        assert!(h.query_by_label(what).is_some(), "{what}");
    }
    h.key_press(egui::Key::Questionmark);
    step_until(&mut h, |app| !app.key_list);
    assert!(h.query_by_label("run / pause").is_none());
    h.key_press(egui::Key::Questionmark);
    step_until(&mut h, |app| app.key_list);
    h.key_press(egui::Key::Escape);
    step_until(&mut h, |app| !app.key_list);
}

#[test]
fn keys_go_to_a_text_field_that_has_the_keyboard() {
    let mut h = key_harness();
    h.get_by_role(egui::accesskit::Role::TextInput).focus();
    h.step();
    h.key_press(egui::Key::H);
    for _ in 0..5 {
        h.step();
    }
    assert!(
        h.state().panels,
        "H typed into the scene path hid the panels"
    );
}

/// The smoke scene with a short shear: the strain target within a second of stepping.
fn short_shear() -> fivefold::run::RunState {
    let text = include_str!("../../configs/smoke.toml").replace("strain = 5.0", "strain = 0.01");
    assert!(text.contains("strain = 0.01"));
    let scene = fivefold::scene::Scene::parse(&text, "smoke.toml").unwrap();
    fivefold::run::start(&scene, "smoke.toml", &text).unwrap().0
}

#[test]
fn a_headless_run_stops_at_the_strain_target_and_the_windows_flow_goes_on() {
    // Headless (`advance`, what `fivefold run` drives): it finishes at the target.
    let mut headless = short_shear();
    while headless.advance().unwrap() {}
    assert_eq!(headless.active_stage(), None);
    let (end_step, end_strain) = (headless.world.step, headless.strain());
    let target = headless.strain_target().unwrap();
    assert!(end_strain >= target, "{end_strain} < {target}");
    // The window's `advance_on`: the same trajectory up to there, then it shears on.
    let mut window = short_shear();
    while window.world.step < end_step {
        assert!(window.advance_on().unwrap());
    }
    assert_eq!(
        window.world.pos, headless.world.pos,
        "bitwise the same flow"
    );
    assert!(window.past_target());
    for _ in 0..200 {
        assert!(window.advance_on().unwrap());
    }
    assert_eq!(window.active_stage(), Some(StageKind::Shear));
    assert!(window.strain() > end_strain);
    // A finished run reopened (a checkpoint of a finished run in the window) shears on from
    // where it stopped.
    headless.reopen();
    assert!(headless.past_target());
    assert_eq!(headless.strain(), end_strain);
    assert!(headless.advance_on().unwrap());
    assert!(headless.strain() > end_strain);
}
