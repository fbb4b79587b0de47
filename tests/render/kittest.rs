//! The explorer driven through egui_kittest: the whole window is rendered by egui-wgpu on the
//! software rasterizer (lavapipe or llvmpipe), and widgets are found and clicked through the
//! accessibility tree, as a user would.

use egui_kittest::kittest::{NodeT, Queryable};
use egui_kittest::wgpu::{WgpuTestRenderer, create_render_state, default_wgpu_setup};
use egui_kittest::{Harness, HarnessBuilder};
use fivefold::app::{ExplorerApp, ExplorerOptions};
use fivefold::scene::DEFAULT_SCENE;
use std::time::{Duration, Instant};

const T: Duration = Duration::from_secs(120);

fn harness() -> Harness<'static, ExplorerApp> {
    let rs = create_render_state(
        default_wgpu_setup(),
        egui_wgpu::RendererOptions::PREDICTABLE,
    );
    let args = ExplorerOptions {
        paused: true,
        ..ExplorerOptions::default()
    };
    let app = ExplorerApp::new(DEFAULT_SCENE.into(), "default.toml".into(), &args, None);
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
    h.state().snapshot().map_or(0, |s| s.step)
}

/// Saves the picture `pic` makes as `name` into the folder `FIVEFOLD_TEST_PNG` names, for a
/// look at what the test saw; without that variable the picture is not even made.
fn keep_png(name: &str, pic: impl FnOnce() -> image::RgbaImage) {
    if let Some(dir) = std::env::var_os("FIVEFOLD_TEST_PNG") {
        pic().save(std::path::Path::new(&dir).join(name)).unwrap();
    }
}

/// Mean absolute difference of two pictures inside a rectangle (pixels).
fn difference(a: &image::RgbaImage, b: &image::RgbaImage, x0: u32, y0: u32, w: u32, h: u32) -> f64 {
    let mut sum = 0u64;
    for y in y0..y0 + h {
        for x in x0..x0 + w {
            let (p, q) = (a.get_pixel(x, y), b.get_pixel(x, y));
            sum += (0..3).map(|c| p[c].abs_diff(q[c]) as u64).sum::<u64>();
        }
    }
    sum as f64 / (3 * w * h) as f64
}

#[test]
fn kittest_pause_stops_the_step_counter_and_step_advances_by_one() {
    let mut h = harness();
    assert!(h.query_by_label("Run").is_some(), "starts paused");
    let s0 = step_of(&h);
    h.get_by_label("Run").click();
    step_until(&mut h, |app| {
        app.frame.as_ref().is_some_and(|f| f.running) && app.snapshot().unwrap().step > s0
    });
    h.get_by_label("Pause").click();
    step_until(&mut h, |app| app.frame.as_ref().is_some_and(|f| !f.running));
    let paused_at = step_of(&h);
    assert!(paused_at > s0, "it ran: {s0} → {paused_at}");
    for _ in 0..20 {
        std::thread::sleep(Duration::from_millis(10));
        h.step();
    }
    assert_eq!(step_of(&h), paused_at, "the counter moved while paused");
    h.get_by_label("Step").click();
    step_until(&mut h, |app| app.snapshot().unwrap().step != paused_at);
    assert_eq!(step_of(&h), paused_at + 1);
    // The label the user reads says so too.
    assert!(
        h.query_by_label_contains(&format!("step {}", paused_at + 1))
            .is_some()
    );
}

#[test]
fn kittest_switching_colour_by_changes_the_rendered_window() {
    let mut h = harness();
    h.step();
    let before = h.render().expect("render the window");
    h.get_by_label("colour by").click();
    for _ in 0..3 {
        h.step();
    }
    let spin = fivefold::render::view::ColorBy::Spin;
    h.get_by_label(&format!("{} {}", spin.name(), spin.unit()))
        .click();
    step_until(&mut h, |app| {
        app.opts.color_by == fivefold::render::view::ColorBy::Spin
    });
    h.step();
    let after = h.render().expect("render the window");
    assert_eq!(before.dimensions(), after.dimensions());
    keep_png("kittest_lffs.png", || before.clone());
    keep_png("kittest_spin.png", || after.clone());
    // The 3-D view sits right of the controls and above the plots.
    let (w, ht) = before.dimensions();
    let (x0, y0) = (w * 35 / 100, ht / 10);
    let d = difference(&before, &after, x0, y0, w / 2, ht / 2);
    assert!(d > 2.0, "the view did not change: mean difference {d:.2}");
    // The controls' column outside the combo box is the same picture.
    let d_controls = difference(&before, &after, 0, ht * 6 / 10, w * 15 / 100, ht / 20);
    assert!(
        d_controls < d,
        "controls changed as much as the view ({d_controls:.2})"
    );
}

#[test]
fn kittest_clicking_a_grain_shows_its_id() {
    let mut h = harness();
    let (k, id, target, r) = {
        let s = h.state().snapshot().unwrap();
        let k = s.n_free / 2;
        (
            k,
            s.ids[k],
            s.pos[k].as_vec3().to_array(),
            s.radius[k] as f32,
        )
    };
    {
        let app = h.state_mut();
        app.auto_camera = false;
        app.camera.target = target;
        app.camera.distance = 0.5 * r;
    }
    h.step();
    h.get_by_label("3-D view").click();
    h.step();
    h.step();
    assert_eq!(h.state().picked_index(), Some(k));
    assert!(
        h.query_by_label(&format!("{id} (grain)")).is_some(),
        "the inspector shows id {id}"
    );
}

#[test]
fn kittest_dragging_the_view_orbits_with_pictures_from_the_picture_thread() {
    let mut h = harness();
    step_until(&mut h, |app| app.picture_ready());
    let before = h.render().expect("render the window");
    let view = h.get_by_label("3-D view").rect();
    let c = view.center();
    // Drag left to right across the view, a frame per move, as a mouse would.
    h.hover_at(c);
    h.drag_at(c);
    h.step();
    for k in 1..=6 {
        h.hover_at(c + egui::vec2(20.0 * k as f32, 0.0));
        h.step();
    }
    h.drop_at(c + egui::vec2(120.0, 0.0));
    // While the camera moves, a software rasterizer's pictures come from the picture thread.
    let t0 = Instant::now();
    loop {
        h.step();
        let app = h.state();
        if app.threaded_pictures() > 0 && app.picture_ready() {
            break;
        }
        assert!(t0.elapsed() < T, "no picture came from the picture thread");
        std::thread::sleep(Duration::from_millis(5));
    }
    let moving = h.render().expect("render the window");
    // Once the camera rests, the window draws the same view itself, antialiased.
    std::thread::sleep(Duration::from_millis(400));
    let drawn = h.state().threaded_pictures();
    step_until(&mut h, |app| app.picture_ready());
    h.step();
    let rested = h.render().expect("render the window");
    assert_eq!(
        h.state().threaded_pictures(),
        drawn,
        "a resting camera's picture is drawn in the window's frame"
    );
    keep_png("kittest_orbit_moving.png", || moving.clone());
    keep_png("kittest_orbit_rested.png", || rested.clone());
    let (x0, y0) = (view.min.x as u32 + 10, view.min.y as u32 + 10);
    let (w, ht) = (view.width() as u32 - 120, view.height() as u32 - 20);
    let turned = difference(&before, &rested, x0, y0, w, ht);
    let same = difference(&moving, &rested, x0, y0, w, ht);
    assert!(turned > 5.0, "the drag did not turn the view: {turned:.2}");
    // The thread's picture shows the same view (at half resolution, one sample per pixel).
    assert!(
        same < 0.4 * turned,
        "the picture thread's view differs from the window's: {same:.2} vs {turned:.2} for the turn"
    );
}

#[test]
fn kittest_panels_hide_and_come_back() {
    let mut h = harness();
    assert!(h.query_by_label("Run").is_some() && h.query_by_label("Show panels").is_none());
    assert!(
        h.query_by_label("P_w (Pa)").is_some(),
        "the plots are shown"
    );
    let with_panels = h.render().expect("render");
    h.get_by_label("Hide panels").click();
    step_until(&mut h, |app| !app.panels);
    assert!(h.query_by_label("Run").is_none(), "controls still shown");
    assert!(h.query_by_label("P_w (Pa)").is_none(), "plots still shown");
    // The view takes the whole window: where the controls were, spheres are drawn now.
    let alone = h.render().expect("render");
    let left = difference(&with_panels, &alone, 0, 100, 300, 500);
    assert!(left > 5.0, "the left of the window did not change: {left}");
    h.get_by_label("Show panels").click();
    step_until(&mut h, |app| app.panels);
    assert!(h.query_by_label("Run").is_some(), "controls back");
}

/// Labels of the window that read as numbers (the plots' tick labels), with where they are.
fn number_labels(h: &Harness<'static, ExplorerApp>) -> Vec<(f64, egui::Rect)> {
    h.query_all_by_role(egui::accesskit::Role::Label)
        .filter_map(|n| {
            // egui gives a label's text as the node's value.
            let v: f64 = n.accesskit_node().value()?.parse().ok()?;
            Some((v, n.rect()))
        })
        .collect()
}

#[test]
fn kittest_plots_show_tick_labels_enlarge_and_save_their_data() {
    let mut h = harness();
    let dir = tempfile::tempdir().unwrap();
    h.state_mut().plots_dir = dir.path().to_path_buf();
    h.get_by_label("Run").click();
    step_until(&mut h, |app| {
        app.frame.as_ref().is_some_and(|f| f.series.rows.len() >= 4)
    });
    h.get_by_label("Pause").click();
    step_until(&mut h, |app| app.frame.as_ref().is_some_and(|f| !f.running));
    // Each small plot: x ticks under it, y ticks beside it, the x axis' title with its unit.
    keep_png("kittest_plots.png", || h.render().unwrap());
    let small = number_labels(&h);
    assert!(small.len() >= 12, "{} tick labels: {small:?}", small.len());
    assert!(h.query_all_by_label("t (s)").count() >= 4);
    assert!(h.query_by_label("v_y (m/s)").is_some());
    // The P_w plot's ticks: in the plot's column, round numbers, some of them along x (time,
    // from 0) and some along y.
    let plot = h.get_by_label("plot of P_w (Pa) against t (s)").rect();
    let mine: Vec<(f64, egui::Rect)> = small
        .iter()
        .copied()
        .filter(|(_, r)| r.center().x > plot.min.x - 60.0 && r.center().x < plot.max.x + 5.0)
        .collect();
    let below = mine
        .iter()
        .filter(|(_, r)| r.min.y >= plot.max.y - 2.0)
        .count();
    let beside = mine
        .iter()
        .filter(|(_, r)| r.max.x <= plot.min.x + 2.0)
        .count();
    assert!(
        below >= 1 && beside >= 2,
        "P_w ticks: {mine:?} around {plot:?}"
    );

    // Enlarged: a window with more ticks, and its data as CSV.
    h.get_by_label("plot of P_w (Pa) against t (s)").click();
    step_until(&mut h, |app| app.enlarged_plot == Some(0));
    h.step();
    keep_png("kittest_plot_enlarged.png", || h.render().unwrap());
    let big = number_labels(&h);
    assert!(
        big.len() >= small.len() + 6,
        "{} → {} tick labels",
        small.len(),
        big.len()
    );
    h.get_by_label("Save CSV").click();
    step_until(&mut h, |app| app.status.starts_with("saved"));
    let rows = h.state().frame.as_ref().unwrap().series.rows.len();
    let files: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(files.len(), 1);
    let text = std::fs::read_to_string(files[0].as_ref().unwrap().path()).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t_s,p_wall_Pa"));
    assert_eq!(lines.count(), rows, "one line per time-series row");
}

#[test]
fn kittest_spheres_shrink_while_a_network_is_shown() {
    let mut h = harness();
    assert!(h.state().opts.show_strong && h.state().sphere_auto);
    assert_eq!(h.state().opts.sphere_scale, 0.5);
    h.get_by_label("strong (F_n > threshold)").click();
    step_until(&mut h, |app| !app.opts.show_strong);
    assert_eq!(
        h.state().opts.sphere_scale,
        1.0,
        "full size without a network"
    );
    h.get_by_label("weak").click();
    step_until(&mut h, |app| app.opts.show_weak);
    assert_eq!(h.state().opts.sphere_scale, 0.5);
    // Set by hand, the size stays.
    h.get_by_label("auto size (0.5 with a network)").click();
    step_until(&mut h, |app| !app.sphere_auto);
    h.get_by_label("weak").click();
    step_until(&mut h, |app| !app.opts.show_weak);
    assert_eq!(h.state().opts.sphere_scale, 0.5);
}
