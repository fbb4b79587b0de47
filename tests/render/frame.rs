use super::common::{renderer, snapshot_300};
use fivefold::render::view::{ColorBy, ViewOptions, build_view};
use std::collections::HashMap;
use std::path::PathBuf;

fn render(opts: &ViewOptions, w: u32, h: u32) -> image::RgbaImage {
    let s = snapshot_300();
    let v = build_view(s, opts);
    let frame = v.frame(opts, v.default_camera());
    renderer().render_rgba(&frame, w, h).unwrap()
}

fn lffs_strong() -> ViewOptions {
    ViewOptions {
        color_by: ColorBy::Lffs,
        show_strong: true,
        ..ViewOptions::default()
    }
}

#[test]
fn default_scene_frame_is_not_blank_and_has_a_sane_histogram() {
    let img = render(&lffs_strong(), 640, 360);
    let bg = img.get_pixel(2, 2).0;
    let total = (img.width() * img.height()) as usize;
    let mut buckets: HashMap<[u8; 3], usize> = HashMap::new();
    let mut foreground = 0;
    for p in img.pixels() {
        let d: i32 = (0..3).map(|k| (p.0[k] as i32 - bg[k] as i32).abs()).sum();
        if d > 30 {
            foreground += 1;
        }
        *buckets
            .entry([p.0[0] / 32, p.0[1] / 32, p.0[2] / 32])
            .or_default() += 1;
    }
    let share = foreground as f64 / total as f64;
    // The cell fills the middle of the picture; the rest is background.
    assert!((0.1..0.8).contains(&share), "foreground share {share}");
    // Many colours (shading × colour map), none dominating apart from the background.
    assert!(buckets.len() >= 20, "only {} colour buckets", buckets.len());
    let mut counts: Vec<usize> = buckets.values().copied().collect();
    counts.sort_unstable_by(|a, b| b.cmp(a));
    assert!(
        counts[1] < total / 4,
        "second colour covers {} of {total}",
        counts[1]
    );
    // The viridis range appears: some bluish-purple and some yellow-green grains.
    let purple = img
        .pixels()
        .filter(|p| p.0[2] > p.0[1] + 20 && p.0[0] > 40)
        .count();
    let yellow = img
        .pixels()
        .filter(|p| p.0[0] > 150 && p.0[1] > 150 && p.0[2] < 100)
        .count();
    assert!(
        purple > 100 && yellow > 100,
        "purple {purple}, yellow {yellow}"
    );
}

#[test]
fn colour_by_changes_the_picture() {
    let a = render(&lffs_strong(), 320, 180);
    let b = render(
        &ViewOptions {
            color_by: ColorBy::Species,
            ..lffs_strong()
        },
        320,
        180,
    );
    let differing = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
    assert!(differing > 1000, "only {differing} pixels differ");
}

/// Compares with `reference/default_300_lffs.png`; set FIVEFOLD_UPDATE_REFERENCE=1 to rewrite it
/// (and look at it) after an intended change of the picture.
#[test]
fn matches_the_reference_image() {
    let img = render(&lffs_strong(), 480, 270);
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/render/reference/default_300_lffs.png");
    if std::env::var_os("FIVEFOLD_UPDATE_REFERENCE").is_some() || !path.exists() {
        img.save(&path).unwrap();
        eprintln!("wrote {}", path.display());
        return;
    }
    let reference = image::open(&path).unwrap().to_rgba8();
    assert_eq!(reference.dimensions(), img.dimensions());
    let mut sum = 0u64;
    let mut large = 0usize;
    for (p, q) in img.pixels().zip(reference.pixels()) {
        let d: u32 = (0..3)
            .map(|k| (p.0[k] as i32 - q.0[k] as i32).unsigned_abs())
            .sum();
        sum += d as u64;
        if d > 60 {
            large += 1;
        }
    }
    let n = (img.width() * img.height()) as f64;
    let mean = sum as f64 / (3.0 * n);
    // Small driver/rasteriser differences pass; a changed picture (colours, camera, a missing
    // network) does not.
    assert!(
        mean < 2.0 && (large as f64) < 0.01 * n,
        "differs from {}: mean |Δ| {mean:.2} per channel, {large} pixels off by > 60",
        path.display()
    );
}

/// Share of the picture's pixels in the strong network's colours (orange to red, shaded): red
/// well above green and blue, which neither viridis, the grey plates nor the background reach.
fn network_share(img: &image::RgbaImage) -> f64 {
    let n = img
        .pixels()
        .filter(|p| {
            let [r, g, b, _] = p.0.map(i32::from);
            r > 100 && r > g + 50 && r > b + 80
        })
        .count();
    n as f64 / (img.width() * img.height()) as f64
}

/// The default frame (`fivefold run --frames-every`, and `fivefold` without a display) of a
/// compacting packing shows its strong network; at full size the spheres hide it.
#[test]
fn the_strong_network_shows_in_a_default_frame() {
    let s = super::common::default_state(20_000).snapshot();
    let opts = fivefold::cmd::run::frame_view_options();
    assert!(opts.show_strong && opts.sphere_scale < 1.0);
    let picture = |o: &ViewOptions| {
        let v = build_view(&s, o);
        assert!(v.strong > 200, "{} strong contacts", v.strong);
        let img = renderer()
            .render_rgba(&v.frame(o, v.default_camera()), 640, 360)
            .unwrap();
        (network_share(&img), img, v)
    };
    let (shrunk, img, v) = picture(&opts);
    let (full, full_img, _) = picture(&ViewOptions {
        sphere_scale: 1.0,
        ..opts
    });
    let dir = std::env::temp_dir();
    let _ = img.save(dir.join("fivefold_default_frame_network.png"));
    let _ = full_img.save(dir.join("fivefold_default_frame_full_size.png"));
    eprintln!("network pixels: {shrunk:.4} of the default frame, {full:.4} at full size");
    assert!(
        v.label.as_ref().is_some_and(|l| l.note.contains("0.5")),
        "{:?}",
        v.label
    );
    assert!(
        shrunk > 0.012 && full < 0.006 && shrunk > 5.0 * full,
        "network pixels: {shrunk:.4} of the default frame, {full:.4} at full size"
    );
}

/// `run --frames-every` beside `--rerun`: both the pictures and the recording are written.
#[cfg(feature = "rerun")]
#[test]
fn frames_and_a_rerun_recording_come_from_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("run.rrd");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fivefold"))
        .args([
            "run",
            "configs/smoke.toml",
            "--steps",
            "2000",
            "--frames-every",
            "1000",
            "--quiet",
        ])
        .arg("--rerun")
        .arg(&rrd)
        .arg("--out")
        .arg(dir.path().join("run"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut frames: Vec<String> = std::fs::read_dir(dir.path().join("run/frames"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    frames.sort();
    assert_eq!(
        frames,
        [
            "frame_0000000000.png",
            "frame_0000001000.png",
            "frame_0000002000.png"
        ]
    );
    assert!(std::fs::metadata(&rrd).unwrap().len() > 1000);
}
