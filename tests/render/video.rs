//! `fivefold render … --video`: the frames encoded by ffmpeg, read back with ffprobe (CI
//! installs FFmpeg; without it here the test says so and skips).

use fivefold::cmd::render::{RenderArgs, run};
use fivefold::render::view::ColorBy;
use std::process::Command;

/// (frames, width, height) of the first video stream, counted by decoding.
fn probe(path: &std::path::Path) -> (u64, u32, u32) {
    let out = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-count_frames",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=nb_read_frames,width,height",
            "-of",
            "default=noprint_wrappers=1",
        ])
        .arg(path)
        .output()
        .expect("ffprobe runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let get = |key: &str| -> u64 {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{key}=")))
            .unwrap_or_else(|| panic!("no {key} in {text}"))
            .trim()
            .parse()
            .unwrap()
    };
    (
        get("nb_read_frames"),
        get("width") as u32,
        get("height") as u32,
    )
}

#[test]
fn render_video_has_one_frame_per_png_at_their_size() {
    let missing = ["ffmpeg", "ffprobe"]
        .into_iter()
        .find(|p| fivefold::render::video::locate(p).is_err());
    if let Some(p) = missing {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("CI=true and `{p}` is missing (install ffmpeg)");
        }
        eprintln!("skipped: `{p}` is not on the PATH (install ffmpeg)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("clip/run.mp4");
    let args = RenderArgs {
        input: "default".into(),
        out: dir.path().join("frames"),
        every: 10,
        steps: 40,
        color_by: ColorBy::Lffs,
        colormap: fivefold::render::ColorMap::Viridis,
        range: None,
        strong: true,
        weak: false,
        slab: None,
        size: (320, 180),
        sphere_scale: None,
        no_walls: false,
        quiet: true,
        video: Some(video.clone()),
        walls: None,
        fps: 5.0,
    };
    run(&args).unwrap();
    let pngs = std::fs::read_dir(&args.out).unwrap().count();
    assert_eq!(pngs, 5, "frames at steps 0, 10, 20, 30, 40");
    assert_eq!(probe(&video), (5, 320, 180));
    assert!(!dir.path().join("clip/run.tmp.mp4").exists());
}
