//! `fivefold bench voro`: `fivefold tessellate` against `voro++ -r` on the same dump and box,
//! each as a whole process on one CPU, in turn, round by round: the tessellation target's
//! figure. Both get the dump's box, so both make the same cells, and the volumes are compared.
//! Where that box leaves room beyond the spheres, the same is done again in the box cut to them.

use crate::io::dump::DumpFrame;
use anyhow::{Context, Result, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// The target: fivefold's whole process at most this share of Voro++'s CPU time (10×).
const TARGET_SHARE: f64 = 0.1;
/// Largest relative volume difference for the same cells: Voro++ prints 6 significant digits.
const VOLUME_AGREEMENT: f64 = 1e-5;
/// Rounds allowed: from the fewest whose extremes give a 95 % interval for the median, to a
/// count whose binomial sums stay well inside f64's range.
const ROUNDS: std::ops::RangeInclusive<usize> = 6..=1000;
/// Scratch folder for the inputs and outputs of both programs.
const WORK: &str = "out/bench-voro";

/// `rounds` rounds of both programs on `dump` (or on the paper run's checkpoint, written as a
/// dump, when there is none).
pub(super) fn voro(dump: Option<&Path>, rounds: usize) -> Result<()> {
    if !ROUNDS.contains(&rounds) {
        bail!(
            "--rounds {rounds}: the voro benchmark takes {} to {} rounds (6 make the first \
             interval for the median of at least 95 %)",
            ROUNDS.start(),
            ROUNDS.end()
        );
    }
    let voro = crate::export::on_path("voro++").context(
        "no `voro++` on PATH (apt-get install voro++, or build github.com/chr1shr/voro)",
    )?;
    let work = PathBuf::from(WORK);
    std::fs::create_dir_all(&work).with_context(|| format!("cannot create {WORK}"))?;
    let (dump, what) = match dump {
        Some(p) => (p.to_path_buf(), p.display().to_string()),
        None => {
            let cp = Path::new("out/paper/checkpoint.bin");
            let s = crate::run::resume(cp).with_context(|| {
                "the voro benchmark needs --dump FILE, or a paper run's checkpoint \
                 (run `fivefold run configs/paper.toml` first)"
            })?;
            let p = work.join("paper.txt");
            crate::io::atomic_write(&p, crate::io::dump_text(&s.snapshot()).as_bytes())?;
            let what = format!(
                "{} written as a dump (its box: the scene's, widened to any sphere beyond it)",
                cp.display()
            );
            (p, what)
        }
    };
    let frames = crate::io::dump::read_dump_without_spins_forces(&dump)?;
    let [frame] = frames.as_slice() else {
        bail!(
            "{}: {} frames; the voro benchmark times a dump of one frame",
            dump.display(),
            frames.len()
        );
    };
    for id in &frame.ids {
        // Voro++ reads ids as a C int.
        if *id > i32::MAX as u64 {
            bail!(
                "{}: atom id {id} is beyond what Voro++ reads (a C int, at most {})",
                dump.display(),
                i32::MAX
            );
        }
    }
    println!(
        "voro: {what}: {} spheres, box {:?} … {:?}, periodic {:?}",
        frame.ids.len(),
        frame.lo,
        frame.hi,
        frame.periodic
    );
    let exe = std::env::current_exe().context("cannot find this program's own executable")?;
    let progs = (exe.as_path(), voro.as_path());
    // Voro++'s input, `id x y z r`: the same spheres for every box.
    let mut pts = String::with_capacity(80 * frame.ids.len());
    for ((id, [x, y, z]), r) in frame.ids.iter().zip(&frame.positions).zip(&frame.radii) {
        let _ = writeln!(pts, "{id} {x} {y} {z} {r}");
    }
    let spheres = (frame, pts.as_str());
    let mut pairs = vec![pair(
        progs,
        &work,
        "dump",
        &dump,
        spheres,
        [frame.lo, frame.hi],
    )?];
    // Where the box leaves room beyond the spheres on a bounded axis (as a LAMMPS box does above
    // a top plate), the same spheres again in the box cut to them: Voro++ is much faster there.
    if let Some(cut) = cut_box(frame) {
        let text = std::fs::read_to_string(&dump)
            .with_context(|| format!("cannot read {}", dump.display()))?;
        match with_box(&text, frame, cut) {
            Some(t) => {
                let p = work.join("cut.txt");
                crate::io::atomic_write(&p, t.as_bytes())?;
                println!(
                    "voro: cut box: {:?} … {:?}, the spheres' extent on the bounded axes",
                    cut[0], cut[1]
                );
                pairs.push(pair(progs, &work, "cut", &p, spheres, cut)?);
            }
            None => {
                println!("voro: no second box: the dump's BOX BOUNDS lines are not `lo hi` pairs")
            }
        }
    }

    let cpu = pin_to_one_cpu();
    // One warm-up each (page cache, binaries), whose cells are compared; then the rounds, the
    // order reversed every other.
    for p in &mut pairs {
        println!(
            "voro: {}: `{}` against `{}`",
            p.label,
            show(&p.ours),
            show(&p.theirs)
        );
        timed(&mut p.ours)?;
        timed(&mut p.theirs)?;
        let (n, empty, worst) = compare_volumes(&p.csv, &p.vol)?;
        if worst > VOLUME_AGREEMENT {
            bail!(
                "{}: the cells differ from Voro++'s (largest relative volume difference \
                 {worst:.1e}, beyond {VOLUME_AGREEMENT:e}): the times would compare different work",
                p.label
            );
        }
        println!(
            "voro: {}: the same cells: {n} volumes, largest relative difference {worst:.1e} (Voro++ prints 6 digits); {empty} empty cells, which Voro++ leaves out",
            p.label
        );
    }
    for r in 0..rounds {
        let order: Vec<usize> = if r % 2 == 0 {
            (0..2 * pairs.len()).collect()
        } else {
            (0..2 * pairs.len()).rev().collect()
        };
        let mut round = vec![[Timing::default(), Timing::default()]; pairs.len()];
        for k in order {
            let p = &mut pairs[k / 2];
            round[k / 2][k % 2] = timed(if k % 2 == 0 {
                &mut p.ours
            } else {
                &mut p.theirs
            })?;
        }
        for (p, t) in pairs.iter_mut().zip(round) {
            p.times.push(t);
        }
    }
    match cpu {
        Ok(c) => println!("voro: {rounds} rounds, all pinned to CPU {c}"),
        Err(why) => println!("voro: {rounds} rounds, not pinned to one CPU: {why}"),
    }
    for p in &pairs {
        report(p);
    }
    Ok(())
}

/// Both programs on one box, and their times round by round ([fivefold, Voro++]).
struct Pair {
    label: String,
    ours: Command,
    theirs: Command,
    csv: PathBuf,
    vol: PathBuf,
    times: Vec<[Timing; 2]>,
}

/// The two commands for `dump` (whose spheres are `frame`'s, `pts_text` their lines for Voro++)
/// in the box `[lo, hi]`, with their own input and output files under `work`, named by `tag`
/// (Voro++ writes its output beside its input).
fn pair(
    (exe, voro): (&Path, &Path),
    work: &Path,
    tag: &str,
    dump: &Path,
    (frame, pts_text): (&DumpFrame, &str),
    [lo, hi]: [[f64; 3]; 2],
) -> Result<Pair> {
    let pts = work.join(format!("pts-{tag}.txt"));
    crate::io::atomic_write(&pts, pts_text.as_bytes())?;
    // A fresh output folder, so that no cells of an earlier dump are compared.
    let out = work.join(format!("fivefold-{tag}"));
    if out.exists() {
        std::fs::remove_dir_all(&out).with_context(|| format!("cannot clear {}", out.display()))?;
    }
    let mut ours = Command::new(exe);
    ours.arg("tessellate")
        .arg(dump)
        .arg("--out")
        .arg(&out)
        .env("RAYON_NUM_THREADS", "1");
    let mut theirs = Command::new(voro);
    theirs.arg("-r");
    for (k, axis) in ["-px", "-py", "-pz"].into_iter().enumerate() {
        if frame.periodic[k] {
            theirs.arg(axis);
        }
    }
    for k in 0..3 {
        theirs.arg(lo[k].to_string()).arg(hi[k].to_string());
    }
    theirs.arg(&pts);
    Ok(Pair {
        label: format!("{tag} box"),
        ours,
        theirs,
        csv: out.join(format!("cells.{}.csv", frame.timestep)),
        vol: pts.with_extension("txt.vol"),
        times: Vec::new(),
    })
}

/// The box cut to the spheres on each bounded axis (never beyond the dump's), when that is
/// smaller than the dump's box by more than a millionth of its size on some axis.
fn cut_box(frame: &DumpFrame) -> Option<[[f64; 3]; 2]> {
    let (mut lo, mut hi) = (frame.lo, frame.hi);
    let mut smaller = false;
    for k in (0..3).filter(|&k| !frame.periodic[k]) {
        let (a, b) = frame
            .positions
            .iter()
            .zip(&frame.radii)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (p, r)| {
                (a.min(p[k] - r), b.max(p[k] + r))
            });
        let tol = 1e-6 * (frame.hi[k] - frame.lo[k]);
        (lo[k], hi[k]) = (a.max(frame.lo[k]), b.min(frame.hi[k]));
        smaller |= lo[k] > frame.lo[k] + tol || hi[k] < frame.hi[k] - tol;
    }
    smaller.then_some([lo, hi])
}

/// The one-frame dump `text` with its bounded axes' `BOX BOUNDS` lines set to `box`, the rest
/// byte for byte; `None` if there is no such header or its lines are not `lo hi` pairs (a
/// triclinic box).
fn with_box(text: &str, frame: &DumpFrame, [lo, hi]: [[f64; 3]; 2]) -> Option<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut found = false;
    let mut it = text.split_inclusive('\n');
    while let Some(l) = it.next() {
        lines.push(l.to_string());
        if crate::io::dump::is_item_header(l, "BOX BOUNDS") {
            found = true;
            for k in 0..3 {
                let line = it.next()?;
                if line.split_whitespace().count() != 2 {
                    return None;
                }
                let end = if line.ends_with("\r\n") { "\r\n" } else { "\n" };
                lines.push(if frame.periodic[k] {
                    line.to_string()
                } else {
                    format!("{} {}{end}", lo[k], hi[k])
                });
            }
        }
    }
    found.then(|| lines.concat())
}

/// The medians and the ratio round by round, with its interval and the verdict.
fn report(p: &Pair) {
    let med = |f: fn(&[Timing; 2]) -> f64| {
        let v: Vec<f64> = p.times.iter().map(f).collect();
        median_interval(&v).0
    };
    println!(
        "voro: {}: medians: fivefold CPU {:.3} s (wall {:.3} s), voro++ CPU {:.3} s (wall {:.3} s)",
        p.label,
        med(|t| t[0].cpu),
        med(|t| t[0].wall),
        med(|t| t[1].cpu),
        med(|t| t[1].wall)
    );
    let shares: Vec<f64> = p.times.iter().map(|t| t[0].cpu / t[1].cpu).collect();
    let (m, lo, hi, coverage) = median_interval(&shares);
    let verdict = if coverage < 0.95 {
        "undecided (the interval covers less than 95 %)"
    } else if hi <= TARGET_SHARE {
        "met"
    } else if lo > TARGET_SHARE {
        "not met"
    } else {
        "undecided (the interval holds the threshold)"
    };
    println!(
        "voro: {}: fivefold / voro++ CPU time, round by round: median {m:.3} [{lo:.3}, {hi:.3}] ({:.1} % interval for the median), {:.1}× Voro++; target ≥ {:.0}× (share ≤ {TARGET_SHARE}): {verdict}",
        p.label,
        coverage * 100.0,
        1.0 / m,
        1.0 / TARGET_SHARE
    );
}

fn show(c: &Command) -> String {
    let mut s = c.get_program().to_string_lossy().into_owned();
    for a in c.get_args() {
        s.push(' ');
        s.push_str(&a.to_string_lossy());
    }
    s
}

/// Seconds of one run: wall clock, and CPU (user + system).
#[derive(Clone, Copy, Default)]
struct Timing {
    wall: f64,
    cpu: f64,
}

/// One run of `cmd`, which must succeed.
fn timed(cmd: &mut Command) -> Result<Timing> {
    let c0 = children_cpu();
    let t0 = Instant::now();
    let out = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .with_context(|| format!("cannot start `{}`", show(cmd)))?;
    let wall = t0.elapsed().as_secs_f64();
    if !out.status.success() {
        bail!(
            "`{}` failed ({}): {}",
            show(cmd),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(Timing {
        wall,
        cpu: children_cpu() - c0,
    })
}

/// CPU seconds of all waited-for children so far.
fn children_cpu() -> f64 {
    // SAFETY: getrusage fills the struct it is given.
    let ru = unsafe {
        let mut ru: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru);
        ru
    };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(ru.ru_utime) + s(ru.ru_stime)
}

/// Keeps this thread, and so the children it starts, on the first CPU it may run on.
#[cfg(target_os = "linux")]
fn pin_to_one_cpu() -> Result<usize, String> {
    let failed = |call: &str| format!("{call}: {}", std::io::Error::last_os_error());
    // SAFETY: the set is a plain bit mask, read and written by the calls it is given to.
    unsafe {
        let size = std::mem::size_of::<libc::cpu_set_t>();
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, size, &mut set) != 0 {
            return Err(failed("sched_getaffinity"));
        }
        let cpu = (0..libc::CPU_SETSIZE as usize)
            .find(|&c| libc::CPU_ISSET(c, &set))
            .ok_or("no CPU in this thread's affinity mask")?;
        libc::CPU_ZERO(&mut set);
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, size, &set) != 0 {
            return Err(failed("sched_setaffinity"));
        }
        Ok(cpu)
    }
}

#[cfg(not(target_os = "linux"))]
fn pin_to_one_cpu() -> Result<usize, String> {
    Err("CPU affinity is set only on Linux".into())
}

/// Each fivefold cell's volume against Voro++'s (its default radical output, `%i %q %v %r`):
/// the number compared, the number of fivefold's empty cells (which Voro++ does not write), and
/// the largest relative difference.
fn compare_volumes(csv: &Path, theirs: &Path) -> Result<(usize, usize, f64)> {
    let text = std::fs::read_to_string(csv)
        .with_context(|| format!("cannot read fivefold's output {}", csv.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .with_context(|| format!("{}: no `{name}` column", csv.display()))
    };
    let (id, vol, is_empty) = (col("id")?, col("volume")?, col("empty")?);
    let mut volume = std::collections::HashMap::new();
    let mut empty = 0;
    for (k, l) in lines.enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        let (i, v) = id_volume(csv, k + 2, f.get(id), f.get(vol))?;
        if f.get(is_empty) == Some(&"1") {
            empty += 1;
            continue;
        }
        if volume.insert(i, v).is_some() {
            bail!("{} line {}: atom id {i} again", csv.display(), k + 2);
        }
    }
    let text = std::fs::read_to_string(theirs)
        .with_context(|| format!("cannot read Voro++'s output {}", theirs.display()))?;
    let mut worst: f64 = 0.0;
    let mut seen = std::collections::HashSet::new();
    for (k, l) in text.lines().enumerate() {
        let f: Vec<&str> = l.split_whitespace().collect();
        let (i, v) = id_volume(theirs, k + 1, f.first(), f.get(4))?;
        let Some(&ours) = volume.get(&i) else {
            bail!("sphere {i}: a Voro++ cell that fivefold has not, or has empty");
        };
        if !seen.insert(i) {
            bail!("{} line {}: sphere {i} again", theirs.display(), k + 1);
        }
        worst = worst.max((ours - v).abs() / ours.abs().max(f64::MIN_POSITIVE));
    }
    if seen.len() != volume.len() {
        bail!(
            "fivefold has {} non-empty cells, Voro++ {}: the cells are not the same",
            volume.len(),
            seen.len()
        );
    }
    Ok((seen.len(), empty, worst))
}

/// A line's id and volume, or an error naming the file and the line.
fn id_volume(file: &Path, line: usize, id: Option<&&str>, v: Option<&&str>) -> Result<(u64, f64)> {
    let parsed = id
        .and_then(|i| i.parse().ok())
        .zip(v.and_then(|v| v.parse().ok()));
    parsed.with_context(|| format!("{} line {line}: no id and volume", file.display()))
}

/// The median of `v` and a distribution-free interval for it: the `k`-th smallest and largest
/// values with the largest `k` whose coverage, 1 − 2 P(B < k) for B ~ Binomial(n, ½), is at least
/// 95 % (the extremes when no `k` reaches it). Returns (median, low, high, coverage).
pub(super) fn median_interval(v: &[f64]) -> (f64, f64, f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, f64::NAN, 0.0);
    }
    let median = if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    };
    // P(B ≤ j) for j = 0 …, by the recurrence C(n, j + 1) = C(n, j) (n − j) / (j + 1).
    let half_n = 0.5f64.powi(n as i32);
    let (mut term, mut below) = (half_n, 0.0);
    let mut k = 1;
    let mut coverage = 1.0 - 2.0 * half_n;
    for j in 0..n / 2 {
        below += term; // P(B ≤ j)
        term *= (n - j) as f64 / (j + 1) as f64;
        let cov = 1.0 - 2.0 * below;
        if cov < 0.95 {
            break;
        }
        (k, coverage) = (j + 1, cov);
    }
    (median, s[k - 1], s[n - k], coverage)
}

#[cfg(test)]
mod tests {
    use super::{DumpFrame, compare_volumes, cut_box, median_interval, with_box};

    fn frame(hi_z: f64) -> DumpFrame {
        DumpFrame {
            lo: [0.0, 0.0, -1.0],
            hi: [4.0, 4.0, hi_z],
            periodic: [true, true, false],
            ids: vec![1, 2],
            positions: vec![[1.0, 1.0, 0.5], [3.0, 5.0, 2.0]],
            radii: vec![0.5, 0.25],
            ..DumpFrame::default()
        }
    }

    #[test]
    fn the_cut_box_is_the_spheres_extent_on_bounded_axes_only() {
        // Room below and above on z: cut to 0 … 2.25; x and y stay periodic and whole, even
        // where a sphere lies beyond them.
        assert_eq!(
            cut_box(&frame(10.0)),
            Some([[0.0, 0.0, 0.0], [4.0, 4.0, 2.25]])
        );
        // A sphere beyond the box does not widen it.
        let mut f = frame(10.0);
        f.positions[1][2] = 12.0;
        assert_eq!(cut_box(&f), Some([[0.0, 0.0, 0.0], [4.0, 4.0, 10.0]]));
        // No room: no second box.
        let mut f = frame(2.25);
        f.lo[2] = 0.0;
        assert_eq!(cut_box(&f), None);
    }

    #[test]
    fn a_new_box_changes_only_the_bounded_axes_lines() {
        let f = frame(10.0);
        let cut = [[0.0, 0.0, 0.0], [4.0, 4.0, 2.25]];
        let text = "ITEM: TIMESTEP\r\n3\r\nITEM: BOX BOUNDS pp pp ff\r\n0 4\r\n0 4\r\n-1 10\r\nITEM: ATOMS id x y z radius\r\n1 1 1 0.5 0.5\r\n";
        let new = with_box(text, &f, cut).unwrap();
        assert_eq!(new, text.replace("-1 10\r\n", "0 2.25\r\n"));
        let tri = "ITEM: BOX BOUNDS xy xz yz pp pp ff\n0 4 0\n0 4 0\n-1 10 0\nITEM: ATOMS id\n";
        assert_eq!(with_box(tri, &f, cut), None);
        assert_eq!(with_box("ITEM: BOX BOUNDS pp pp ff\n0 4\n", &f, cut), None);
    }

    #[test]
    fn volumes_are_matched_by_id_and_mismatches_named() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("cells.5.csv");
        std::fs::write(
            &csv,
            "id,faces,volume,empty\n1,12,2.0,0\n2,13,3.0,0\n4,0,0,1\n",
        )
        .unwrap();
        let vol = dir.path().join("pts.txt.vol");
        let with = |text: &str| {
            std::fs::write(&vol, text).unwrap();
            compare_volumes(&csv, &vol)
        };
        // Another order, one volume 1e-5 off, and fivefold's empty cell 4 not in Voro++'s.
        let (n, empty, worst) = with("2 0 0 0 3.00003 0.5\n1 0 0 0 2 0.5\n").unwrap();
        assert_eq!((n, empty), (2, 1));
        assert!((worst - 1e-5).abs() < 1e-12, "{worst}");
        let err = |text: &str| format!("{:#}", with(text).unwrap_err());
        assert!(err("1 0 0 0 2 0.5\n").contains("fivefold has 2 non-empty cells, Voro++ 1"));
        assert!(err("1 0 0 0 2 0.5\n3 0 0 0 2 0.5\n").contains("sphere 3"));
        assert!(err("1 0 0 0 2 0.5\n4 0 0 0 2 0.5\n").contains("sphere 4"));
        assert!(err("1 0 0 0 2 0.5\n1 0 0 0 2 0.5\n").contains("line 2: sphere 1 again"));
        assert!(err("1 0 0 0 2 0.5\n2 0 0\n").contains("pts.txt.vol line 2"));
        std::fs::write(&csv, "id,faces,volume,empty\n1,12,two,0\n").unwrap();
        assert!(err("1 0 0 0 2 0.5\n").contains("cells.5.csv line 2"));
        std::fs::write(&csv, "id,faces,volume,empty\n1,12,2,0\n1,12,2,0\n").unwrap();
        assert!(err("1 0 0 0 2 0.5\n").contains("line 3: atom id 1 again"));
    }

    #[test]
    fn the_median_interval_has_the_binomial_coverage() {
        // 20 values: the 6th and 15th order statistics, 95.86 % (1 − 2 · 21700 / 2^20).
        let v: Vec<f64> = (1..=20).rev().map(f64::from).collect();
        let (m, lo, hi, c) = median_interval(&v);
        assert_eq!((m, lo, hi), (10.5, 6.0, 15.0));
        assert!(
            (c - (1.0 - 2.0 * 21_700.0 / 1_048_576.0)).abs() < 1e-12,
            "{c}"
        );
        // 8 values: only the extremes reach 95 % (99.2 %).
        let (m, lo, hi, c) = median_interval(&[3.0, 1.0, 2.0, 8.0, 5.0, 4.0, 7.0, 6.0]);
        assert_eq!((m, lo, hi), (4.5, 1.0, 8.0));
        assert!((c - (1.0 - 2.0 / 256.0)).abs() < 1e-12, "{c}");
        // 5 values cannot reach 95 %: the extremes, with what they do cover.
        let (_, lo, hi, c) = median_interval(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!((lo, hi), (1.0, 5.0));
        assert!((c - (1.0 - 2.0 / 32.0)).abs() < 1e-12, "{c}");
        // One value, and none.
        assert_eq!(median_interval(&[2.0]), (2.0, 2.0, 2.0, 0.0));
        assert!(median_interval(&[]).0.is_nan());
        // 1000 values (the most rounds allowed): the normal approximation, n/2 ± 1.96 √n / 2,
        // gives the 469th and 532nd; the exact sum stays finite and just above 95 %.
        let v: Vec<f64> = (1..=1000).map(f64::from).collect();
        let (m, lo, hi, c) = median_interval(&v);
        assert_eq!(m, 500.5);
        assert!(
            (468.0..=470.0).contains(&lo) && hi == 1001.0 - lo,
            "{lo} {hi}"
        );
        assert!((0.95..0.96).contains(&c), "{c}");
    }
}
