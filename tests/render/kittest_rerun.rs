//! The explorer's "stream to Rerun" switch, turned on through egui_kittest against the real
//! receiver (`rerun --bind 127.0.0.1 --port P --save FILE`): every picture the view takes
//! arrives in the receiver's file.

use super::receiver::{Receiver, distinct_steps, rerun_exe};
use egui_kittest::kittest::Queryable;
use egui_kittest::wgpu::{WgpuTestRenderer, create_render_state, default_wgpu_setup};
use egui_kittest::{Harness, HarnessBuilder};
use fivefold::app::{ExplorerApp, ExplorerOptions};
use fivefold::scene::DEFAULT_SCENE;
use std::time::{Duration, Instant};

const T: Duration = Duration::from_secs(120);

fn step_until(
    h: &mut Harness<'static, ExplorerApp>,
    what: &str,
    done: impl Fn(&ExplorerApp) -> bool,
) {
    let t0 = Instant::now();
    while !done(h.state()) {
        assert!(t0.elapsed() < T, "timed out waiting for {what}");
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    h.step();
}

#[test]
fn kittest_stream_switch_sends_every_picture_to_rerun() {
    let Some(exe) = rerun_exe() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mut recv = Receiver::start(&exe, dir.path());
    let rs = create_render_state(
        default_wgpu_setup(),
        egui_wgpu::RendererOptions::PREDICTABLE,
    );
    let args = ExplorerOptions {
        paused: true,
        ..ExplorerOptions::default()
    };
    let mut app = ExplorerApp::new(DEFAULT_SCENE.into(), "default.toml".into(), &args, None);
    app.rerun.url = recv.url();
    let view_rs = rs.clone();
    let mut h = HarnessBuilder::default()
        .with_size([1280.0, 800.0])
        .renderer(WgpuTestRenderer::from_render_state(rs))
        .build_ui_state(
            move |ui, app: &mut ExplorerApp| app.draw(ui, Some(&view_rs)),
            app,
        );
    step_until(&mut h, "the first snapshot", |app| app.snapshot().is_some());
    assert_eq!(
        h.state().rerun.frames(),
        0,
        "nothing goes out with the switch off"
    );

    h.get_by_label("Stream to Rerun").click();
    step_until(&mut h, "the shown picture to go out", |app| {
        app.rerun.frames() >= 1 && app.rerun.caught_up()
    });
    assert!(h.state().rerun.on);
    assert!(
        h.state().status.contains("streaming live to"),
        "status: {}",
        h.state().status
    );
    // Three single steps: three new pictures.
    for k in 0..3u64 {
        let before = h.state().snapshot().map_or(0, |s| s.step);
        h.get_by_label("Step").click();
        step_until(&mut h, "a step", |app| {
            app.snapshot().is_some_and(|s| s.step > before)
        });
        step_until(&mut h, "the picture to go out", |app| {
            app.rerun.frames() >= k + 2 && app.rerun.caught_up()
        });
    }
    let steps: Vec<u64> = vec![h.state().snapshot().unwrap().step];
    // Off: the stream closes (in the background) and nothing more goes out.
    h.get_by_label("Stream to Rerun").click();
    step_until(&mut h, "the switch to go off", |app| !app.rerun.on);
    drop(h);

    let log = recv.read();
    let grains = log.get("/grains").expect("grains arrived");
    assert_eq!(
        distinct_steps(grains),
        4,
        "the picture at switch-on and three steps"
    );
    assert!(
        grains.steps.contains(&(steps[0] as i64)),
        "the last picture's step"
    );
    assert!(log.contains_key("/box") && log.contains_key("/network/strong"));
}

#[test]
fn rerun_connect_flags_of_gui_and_run() {
    use clap::Parser;
    use fivefold::cmd::{Cli, Command};
    let gui = |args: &[&str]| match Cli::try_parse_from(args) {
        Ok(Cli {
            command: Some(Command::Gui(g)),
        }) => Ok(g.options().rerun_connect),
        Ok(other) => panic!("not the gui: {other:?}"),
        Err(e) => Err(e.to_string()),
    };
    assert_eq!(gui(&["fivefold", "gui"]), Ok(None), "off by default");
    assert_eq!(
        gui(&["fivefold", "gui", "--rerun-connect"]),
        Ok(Some(String::new())),
        "on, to the SDK's default"
    );
    let url = "rerun+http://127.0.0.1:9877/proxy";
    assert_eq!(
        gui(&["fivefold", "gui", "--rerun-connect", url]),
        Ok(Some(url.to_string()))
    );
    let e = gui(&["fivefold", "gui", "--rerun-connect", "http://127.0.0.1:1/x"]).unwrap_err();
    assert!(e.contains("--rerun-connect") && e.contains("proxy"), "{e}");

    let run = |args: &[&str]| match Cli::try_parse_from(args) {
        Ok(Cli {
            command: Some(Command::Run(r)),
        }) => Ok((r.rerun_connect, r.rerun_spawn)),
        Ok(other) => panic!("not run: {other:?}"),
        Err(e) => Err(e.to_string()),
    };
    assert_eq!(run(&["fivefold", "run"]), Ok((None, None)));
    assert_eq!(
        run(&["fivefold", "run", "--rerun-connect"]),
        Ok((Some(None), None))
    );
    assert_eq!(
        run(&["fivefold", "run", "--rerun-spawn", "9900"]),
        Ok((None, Some(Some(9900))))
    );
    let e = run(&["fivefold", "run", "--rerun-spawn", "--rerun-connect"]).unwrap_err();
    assert!(e.contains("cannot be used with"), "{e}");
}
