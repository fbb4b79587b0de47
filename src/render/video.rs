//! Video of PNG frames through the `ffmpeg` program (std::process, no linked codec): the frames
//! are piped to ffmpeg in order, encoded as H.264 (yuv420p, the format every player takes;
//! MPEG-4 part 2 when the ffmpeg build lacks libx264), into `FILE.tmp.<ext>`, renamed to `FILE`
//! when ffmpeg succeeds.

use anyhow::{Context, Result, bail};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// An external program that is not on the PATH, with how to install it.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "`{program}` is not on the PATH ({why}); install FFmpeg, which provides it (Debian/Ubuntu: `sudo apt install ffmpeg`; Fedora: `sudo dnf install ffmpeg`; macOS: `brew install ffmpeg`; Windows: `winget install ffmpeg`), or leave out --video to write only the PNG frames"
)]
pub struct MissingTool {
    pub program: String,
    pub why: String,
}

/// `program` as found on the PATH (it answers `-version`).
pub fn locate(program: &str) -> Result<PathBuf, MissingTool> {
    let missing = |why: String| MissingTool {
        program: program.to_string(),
        why,
    };
    match Command::new(program)
        .arg("-version")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
    {
        Ok(s) if s.success() => Ok(PathBuf::from(program)),
        Ok(s) => Err(missing(format!("`{program} -version` failed: {s}"))),
        Err(e) => Err(missing(e.to_string())),
    }
}

/// Whether this ffmpeg has the libx264 encoder.
fn has_x264(ffmpeg: &Path) -> bool {
    Command::new(ffmpeg)
        .args(["-hide_banner", "-encoders"])
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).contains("libx264"))
}

/// `FILE.tmp.<ext>` beside `FILE.<ext>` (ffmpeg picks the container from the extension).
fn tmp_video(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mp4".into());
    path.with_file_name(format!("{stem}.tmp.{ext}"))
}

/// Refuses a frame rate that is not a positive number.
pub fn check_fps(fps: f64) -> Result<()> {
    if !(fps.is_finite() && fps > 0.0) {
        bail!("--fps must be a positive number, got {fps}");
    }
    Ok(())
}

/// Encodes `frames` (PNG files of one size, in this order) at `fps` frames per second into
/// `out` with the ffmpeg at `ffmpeg`. Odd sizes are padded to even ones (H.264 needs them).
pub fn encode_png_frames(ffmpeg: &Path, frames: &[PathBuf], fps: f64, out: &Path) -> Result<()> {
    if frames.is_empty() {
        bail!("{}: no frames to encode", out.display());
    }
    check_fps(fps)?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create folder", dir.display()))?;
    }
    let tmp = tmp_video(out);
    let codec: &[&str] = if has_x264(ffmpeg) {
        &["-c:v", "libx264", "-preset", "medium", "-crf", "20"]
    } else {
        &["-c:v", "mpeg4", "-q:v", "3"]
    };
    let mut child = Command::new(ffmpeg)
        .args(["-hide_banner", "-loglevel", "error", "-y"])
        .args(["-f", "image2pipe", "-c:v", "png", "-framerate"])
        .arg(format!("{fps}"))
        .args(["-i", "-"])
        .args(codec)
        .args([
            "-pix_fmt",
            "yuv420p",
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
        ])
        .arg(&tmp)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("cannot start {}", ffmpeg.display()))?;
    let fed = {
        let mut stdin = child.stdin.take().context("ffmpeg's input")?;
        frames.iter().try_for_each(|f| -> Result<()> {
            let bytes =
                std::fs::read(f).with_context(|| format!("{}: cannot read", f.display()))?;
            stdin
                .write_all(&bytes)
                .with_context(|| format!("ffmpeg stopped taking frames at {}", f.display()))
        })
    };
    let done = child.wait_with_output().context("waiting for ffmpeg")?;
    // A partial feed can still end in a successful encoding of the frames fed: no video then.
    if !done.status.success() || fed.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    if !done.status.success() {
        bail!(
            "ffmpeg could not encode {} ({}): {}",
            out.display(),
            done.status,
            String::from_utf8_lossy(&done.stderr).trim()
        );
    }
    fed?;
    std::fs::rename(&tmp, out)
        .with_context(|| format!("cannot rename {} to {}", tmp.display(), out.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_program_is_named_with_how_to_install_it() {
        let e = locate("fivefold-no-such-ffmpeg").unwrap_err();
        let m = e.to_string();
        assert!(
            m.starts_with("`fivefold-no-such-ffmpeg` is not on the PATH"),
            "{m}"
        );
        assert!(
            m.contains("apt install ffmpeg") && m.contains("brew install ffmpeg"),
            "{m}"
        );
    }

    #[test]
    fn the_temporary_file_keeps_the_container_extension() {
        assert_eq!(
            tmp_video(Path::new("a/run.mp4")),
            PathBuf::from("a/run.tmp.mp4")
        );
        assert_eq!(
            tmp_video(Path::new("run.mkv")),
            PathBuf::from("run.tmp.mkv")
        );
    }
}
