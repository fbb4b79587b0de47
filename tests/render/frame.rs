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
