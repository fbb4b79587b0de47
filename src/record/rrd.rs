//! Recording of runs to Rerun `.rrd` files (feature `rerun`).
//!
//! Entities (all on the timelines `step`, a sequence, and `sim_time`, a duration in seconds):
//!
//! | entity            | archetype      | content                                              |
//! |-------------------|----------------|------------------------------------------------------|
//! | `grains`          | `Points3D`     | one point per grain, radius = grain radius, coloured |
//! |                   | + `AnyValues`  | raw per-grain fields `spin` (|ω|, rad/s), `vx`, `vy`, `vz` (m/s), `coordination`, `lffs` (when computed) |
//! | `walls`           | `Points3D`     | the glued plate spheres, grey                        |
//! | `network/strong`  | `LineStrips3D` | contacts with normal force above the mean (SFN)      |
//! | `network/weak`    | `LineStrips3D` | the other contacts (WFN)                             |
//! | `box`             | `Boxes3D`      | the simulation box                                   |
//! | `series/*`        | `Scalars`      | `p_wall`, `mu_eff`, `tau`, `kinetic_energy`, `coordination`, `strain`, `phi`, `height`, `mean_lffs` |
//! | `log`             | `TextLog`      | stage changes                                        |
//!
//! Networks use the contacts that involve at least one grain (as [`crate::analysis::network`]
//! does): each contact is one two-point strip from i's centre along the minimum-image branch
//! vector, so contacts across a periodic boundary stick out of the box on i's side.
//!
//! Every entity is written with one log call per frame (big batches, never one call per grain).
//!
//! The recording goes to `FILE.tmp` and is renamed to `FILE` by [`Recorder::finish`], after the
//! file sink has been closed (its footer written). A run that is killed, or a recorder dropped
//! without `finish`, leaves only `FILE.tmp` behind, never a half-written `FILE`.
//!
//! A recorder can also (or only) stream live to a viewer ([`live`]): the same entities and
//! timelines go to a second stream with the file's recording id. Frames the viewer cannot take
//! are left out of the live stream only; the file always gets every frame.

use super::live;
use crate::observe::{SeriesRow, StageKind};
use crate::snapshot::Snapshot;
use anyhow::{Context, Result};
use rerun::{
    AnyValues, Boxes3D, Color, LineStrips3D, Points3D, RecordingStream, RecordingStreamBuilder,
    Scalars, TextLog, ViewCoordinates,
};
use std::path::{Path, PathBuf};

/// Application id of the recordings.
pub const APP_ID: &str = "fivefold";

/// What the grains are coloured by (the raw fields are always logged, so the viewer can
/// recolour).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Coloring {
    /// |ω|, viridis from 0 to the 99th percentile of the frame.
    #[default]
    Spin,
    /// v_y, blue–white–red, symmetric about 0 (range: the fastest plate, else the 99th
    /// percentile of |v_y|).
    Vy,
}

impl Coloring {
    pub fn from_name(name: &str) -> Option<Coloring> {
        match name.to_ascii_lowercase().as_str() {
            "spin" | "omega" => Some(Coloring::Spin),
            "vy" | "v_y" => Some(Coloring::Vy),
            _ => None,
        }
    }
}

/// What to compute and log per frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecordOptions {
    pub coloring: Coloring,
    /// Tessellate every logged frame (≈ 100 ms for 18 k grains), log the per-grain LFFS and its
    /// mean, and colour the grains by LFFS (viridis, 1st–99th percentile of the frame).
    pub lffs: bool,
    /// Log the strong and weak force networks.
    pub networks: bool,
}

impl Default for RecordOptions {
    fn default() -> Self {
        RecordOptions {
            coloring: Coloring::Spin,
            lffs: false,
            networks: true,
        }
    }
}

/// An open recording: a file, a live stream, or both.
pub struct Recorder {
    file: Option<FileOut>,
    live: Option<live::Live>,
    last_stage: Option<StageKind>,
    frames: u64,
    rows: u64,
}

/// The file half of a recording.
struct FileOut {
    rec: Option<RecordingStream>,
    tmp: PathBuf,
    path: PathBuf,
}

/// What [`Recorder::finish`] leaves.
#[derive(Debug, Default)]
pub struct Finished {
    /// The recording file, under its final name.
    pub file: Option<PathBuf>,
    /// The live stream's counters.
    pub live: Option<live::LiveStats>,
    /// Live events not taken before.
    pub events: Vec<live::LiveEvent>,
}

/// `FILE.tmp` next to `FILE`.
pub fn tmp_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".tmp");
    PathBuf::from(s)
}

fn v3(p: glam::DVec3) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

/// Value at quantile `q` (0..1) of the finite values, None when there are none.
fn quantile(values: impl Iterator<Item = f64>, q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    let k = ((v.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(k, f64::total_cmp);
    Some(*x)
}

fn gradient_color(g: colorous::Gradient, t: f64) -> Color {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let c = g.eval_continuous(t);
    Color::from_rgb(c.r, c.g, c.b)
}

/// Colours of `values` mapped linearly from `lo..hi` (NaN: grey).
fn colors(values: &[f64], lo: f64, hi: f64, g: colorous::Gradient, reverse: bool) -> Vec<Color> {
    let span = if hi > lo { hi - lo } else { 1.0 };
    values
        .iter()
        .map(|&x| {
            if !x.is_finite() {
                return Color::from_rgb(128, 128, 128);
            }
            let t = (x - lo) / span;
            gradient_color(g, if reverse { 1.0 - t } else { t })
        })
        .collect()
}

impl Recorder {
    /// Opens `path.tmp` for writing; [`Recorder::finish`] renames it to `path`.
    pub fn create(path: &Path) -> Result<Recorder> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("{}: cannot create folder", dir.display()))?;
        }
        let tmp = tmp_path(path);
        let rec = RecordingStreamBuilder::new(APP_ID)
            .save(&tmp)
            .with_context(|| format!("{}: cannot open a Rerun recording", tmp.display()))?;
        rec.log_static("/", &ViewCoordinates::RIGHT_HAND_Z_UP())?;
        Ok(Recorder {
            file: Some(FileOut {
                rec: Some(rec),
                tmp,
                path: path.to_path_buf(),
            }),
            live: None,
            last_stage: None,
            frames: 0,
            rows: 0,
        })
    }

    /// A recorder with only a live stream.
    pub fn live_only(live: live::Live) -> Recorder {
        Recorder {
            file: None,
            live: Some(live),
            last_stage: None,
            frames: 0,
            rows: 0,
        }
    }

    /// Opens a live stream beside the file (with the file's recording id). Without a live
    /// stream (nothing answers, no viewer to start) the recorder goes on with the file alone;
    /// the event says what happened either way.
    pub fn add_live(&mut self, opts: &live::LiveOptions) -> live::LiveEvent {
        let id = self
            .file
            .as_ref()
            .and_then(|f| f.rec.as_ref())
            .and_then(|r| r.store_info())
            .map(|i| i.store_id);
        match live::Live::open(opts, id.as_ref()) {
            Ok((l, ev)) => {
                self.live = Some(l);
                ev
            }
            Err(ev) => ev,
        }
    }

    /// The final file name, when recording to a file.
    pub fn path(&self) -> Option<&Path> {
        self.file.as_ref().map(|f| f.path.as_path())
    }

    /// The live stream, if one is open.
    pub fn live(&self) -> Option<&live::Live> {
        self.live.as_ref()
    }

    /// Live events since the last call (none without a live stream).
    pub fn take_events(&mut self) -> Vec<live::LiveEvent> {
        self.live
            .as_ref()
            .map(|l| l.take_events())
            .unwrap_or_default()
    }

    /// Snapshots logged so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Series rows logged so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The streams a message goes to: the file's, and the live one unless it refuses
    /// (`frame`: a frame, which a congested viewer skips).
    fn streams(&self, frame: bool) -> Streams<'_> {
        let mut v = Vec::with_capacity(2);
        if let Some(r) = self.file.as_ref().and_then(|f| f.rec.as_ref()) {
            v.push(r);
        }
        if let Some(l) = &self.live
            && let Some(r) = l.stream()
            && !l.lost()
            && (!frame || l.accepts_frame())
        {
            v.push(r);
        }
        Streams(v)
    }

    /// Logs one state: grains, plate spheres, force networks and the box.
    pub fn log_snapshot(&mut self, s: &Snapshot, opts: &RecordOptions) -> Result<()> {
        let rec = self.streams(true);
        if rec.0.is_empty() {
            return Ok(());
        }
        rec.set_time(s.step, s.time);
        let n = s.n_free.min(s.len());
        let d = &s.domain;

        // Grains.
        let pos: Vec<[f32; 3]> = s.pos[..n].iter().map(|p| v3(d.wrap(*p))).collect();
        let radii: Vec<f32> = s.radius[..n].iter().map(|&r| r as f32).collect();
        let spin: Vec<f64> = s.omega[..n].iter().map(|w| w.length()).collect();
        let vy: Vec<f64> = s.vel[..n].iter().map(|v| v.y).collect();
        let lffs: Option<Vec<f64>> = if opts.lffs && n > 0 {
            let t = crate::analysis::grain::tessellation(s, &crate::tess::Filters::default())?;
            Some(
                t.cells[..n]
                    .iter()
                    .map(|c| if c.empty { f64::NAN } else { c.lffs })
                    .collect(),
            )
        } else {
            None
        };
        let cols = match (&lffs, opts.coloring) {
            (Some(l), _) => {
                let lo = quantile(l.iter().copied(), 0.01).unwrap_or(0.0);
                let hi = quantile(l.iter().copied(), 0.99).unwrap_or(1.0);
                colors(l, lo, hi, colorous::VIRIDIS, false)
            }
            (None, Coloring::Spin) => {
                let hi = quantile(spin.iter().copied(), 0.99).unwrap_or(1.0);
                colors(&spin, 0.0, hi, colorous::VIRIDIS, false)
            }
            (None, Coloring::Vy) => {
                let plate = s
                    .plates
                    .iter()
                    .map(|p| p.velocity.y.abs())
                    .fold(0.0, f64::max);
                let m = if plate > 0.0 {
                    plate
                } else {
                    quantile(vy.iter().map(|v| v.abs()), 0.99).unwrap_or(1.0)
                };
                // RED_BLUE runs red → blue: reversed, −m is blue and +m red.
                colors(&vy, -m, m, colorous::RED_BLUE, true)
            }
        };
        rec.log(
            "grains",
            &Points3D::new(pos).with_radii(radii).with_colors(cols),
        )?;
        let coordination = crate::analysis::grain::grain_coordination(s);
        let mut fields = AnyValues::default()
            .with_component::<rerun::components::Scalar>("spin", spin)
            .with_component::<rerun::components::Scalar>(
                "vx",
                s.vel[..n].iter().map(|v| v.x).collect::<Vec<_>>(),
            )
            .with_component::<rerun::components::Scalar>("vy", vy)
            .with_component::<rerun::components::Scalar>(
                "vz",
                s.vel[..n].iter().map(|v| v.z).collect::<Vec<_>>(),
            )
            .with_component::<rerun::components::Scalar>(
                "coordination",
                coordination
                    .iter()
                    .map(|&c| f64::from(c))
                    .collect::<Vec<_>>(),
            );
        if let Some(l) = &lffs {
            fields = fields.with_component::<rerun::components::Scalar>("lffs", l.clone());
        }
        rec.log("grains", &fields)?;

        // Plate spheres.
        let wall_pos: Vec<[f32; 3]> = s.pos[n..].iter().map(|p| v3(d.wrap(*p))).collect();
        let wall_radii: Vec<f32> = s.radius[n..].iter().map(|&r| r as f32).collect();
        rec.log(
            "walls",
            &Points3D::new(wall_pos)
                .with_radii(wall_radii)
                .with_colors([Color::from_rgb(150, 150, 150)]),
        )?;

        // Force networks.
        if opts.networks {
            let nf = n as u32;
            let grain: Vec<&crate::snapshot::Contact> =
                s.contacts.iter().filter(|c| c.i < nf || c.j < nf).collect();
            let threshold = if grain.is_empty() {
                0.0
            } else {
                grain.iter().map(|c| c.normal_force).sum::<f64>() / grain.len() as f64
            };
            let r_mean = if n > 0 {
                s.radius[..n].iter().sum::<f64>() / n as f64
            } else {
                0.0
            };
            let mut strong = Vec::new();
            let mut strong_r = Vec::new();
            let mut weak = Vec::new();
            for c in &grain {
                let a = d.wrap(s.pos[c.i as usize]);
                let strip = [v3(a), v3(a + c.branch)];
                if c.normal_force > threshold {
                    strong.push(strip);
                    let rel = if threshold > 0.0 {
                        c.normal_force / threshold
                    } else {
                        1.0
                    };
                    strong_r.push((0.08 * r_mean * rel.min(5.0)) as f32);
                } else {
                    weak.push(strip);
                }
            }
            rec.log(
                "network/strong",
                &LineStrips3D::new(strong)
                    .with_radii(strong_r)
                    .with_colors([Color::from_rgb(200, 30, 30)]),
            )?;
            rec.log(
                "network/weak",
                &LineStrips3D::new(weak)
                    .with_radii([(0.04 * r_mean) as f32])
                    .with_colors([Color::from_rgb(110, 150, 220)]),
            )?;
        }

        // Box.
        rec.log(
            "box",
            &Boxes3D::from_mins_and_sizes([v3(d.lo)], [v3(d.length())])
                .with_colors([Color::from_rgb(200, 200, 200)]),
        )?;

        if let Some(l) = &lffs {
            let finite: Vec<f64> = l.iter().copied().filter(|x| x.is_finite()).collect();
            if !finite.is_empty() {
                let mean = finite.iter().sum::<f64>() / finite.len() as f64;
                rec.log("series/mean_lffs", &Scalars::single(mean))?;
            }
        }
        self.frames += 1;
        Ok(())
    }

    /// Logs one row of the time series (and a text entry when the stage changes).
    pub fn log_series(&mut self, r: &SeriesRow) -> Result<()> {
        let rec = self.streams(false);
        rec.set_time(r.step, r.time);
        for (name, v) in [
            ("series/p_wall", r.p_wall),
            ("series/mu_eff", r.mu_eff),
            ("series/tau", r.tau),
            ("series/kinetic_energy", r.kinetic),
            ("series/coordination", r.coordination),
            ("series/strain", r.strain),
            ("series/phi", r.phi),
            ("series/height", r.height),
        ] {
            rec.log(name, &Scalars::single(v))?;
        }
        if self.last_stage != Some(r.stage) {
            rec.log(
                "log",
                &TextLog::new(format!("stage {} at step {}", r.stage.name(), r.step)),
            )?;
        }
        self.last_stage = Some(r.stage);
        self.rows += 1;
        Ok(())
    }

    /// Flushes and closes the live stream (within its flush timeout), then the file (footer
    /// included), and renames `FILE.tmp` to `FILE`.
    pub fn finish(mut self) -> Result<Finished> {
        let mut done = Finished::default();
        if let Some(l) = self.live.take() {
            let (stats, events) = l.close();
            done.live = Some(stats);
            done.events = events;
        }
        if let Some(f) = self.file.as_mut() {
            if let Some(rec) = f.rec.take() {
                rec.flush_blocking()
                    .with_context(|| format!("{}: flushing the recording", f.tmp.display()))?;
                // The last handle: dropping it joins the sink thread, which writes the footer
                // and closes the file.
                drop(rec);
            }
            std::fs::rename(&f.tmp, &f.path).with_context(|| {
                format!("cannot rename {} to {}", f.tmp.display(), f.path.display())
            })?;
            done.file = Some(f.path.clone());
        }
        Ok(done)
    }
}

/// The streams one message goes to.
struct Streams<'a>(Vec<&'a RecordingStream>);

impl Streams<'_> {
    fn set_time(&self, step: u64, time: f64) {
        for rec in &self.0 {
            rec.set_time_sequence("step", i64::try_from(step).unwrap_or(i64::MAX));
            rec.set_duration_secs("sim_time", time);
        }
    }

    fn log<AS: ?Sized + rerun::AsComponents>(&self, entity: &str, what: &AS) -> Result<()> {
        for rec in &self.0 {
            rec.log(entity, what)?;
        }
        Ok(())
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if let Some(f) = &self.file
            && f.rec.is_some()
        {
            eprintln!(
                "warning: Rerun recording not finished; what was logged is in {}",
                f.tmp.display()
            );
        }
    }
}
