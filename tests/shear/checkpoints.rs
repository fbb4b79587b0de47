//! Damaged checkpoints: bit flips and truncations are refused and the run falls back to the
//! previous checkpoint, bitwise; the wall-clock cadence; plain messages.

use fivefold::io::checkpoint::{self, HEADER_LEN};
use fivefold::run::{self, OutputPlan, RunState};
use fivefold::scene::Scene;
use rand::{Rng, SeedableRng};
use std::path::Path;
use std::process::Command;

const SMOKE: &str = include_str!("../../configs/smoke.toml");
const BIN: &str = env!("CARGO_BIN_EXE_fivefold");

fn bits(v: &[glam::DVec3]) -> Vec<u64> {
    v.iter()
        .flat_map(|x| x.to_array().map(f64::to_bits))
        .collect()
}

fn assert_same(a: &RunState, b: &RunState) {
    assert_eq!(a.world.step, b.world.step);
    assert_eq!(bits(&a.world.pos), bits(&b.world.pos));
    assert_eq!(bits(&a.world.vel), bits(&b.world.vel));
    assert_eq!(bits(&a.world.omega), bits(&b.world.omega));
    assert_eq!(bits(&a.world.springs), bits(&b.world.springs));
    assert_eq!(a.series, b.series);
}

/// Runs `text` for `steps` steps into `dir`, with a checkpoint every `every` steps.
fn run_steps(text: &str, dir: &Path, every: u64, steps: u64) -> RunState {
    let scene = Scene::parse(text, "s.toml").unwrap();
    let mut s = run::start(&scene, "s.toml", text).unwrap().0;
    let mut plan = OutputPlan::from_scene(&scene, dir.to_path_buf());
    plan.checkpoint_every = every;
    run::drive(&mut s, &plan, Some(steps)).unwrap();
    s
}

/// A small checkpoint (200 grains): 1,000 single-bit flips spread evenly over the file, every
/// bit of the header and 100 random truncations are each refused, and the folder resumes from the previous checkpoint,
/// bitwise; never a panic, never the changed state.
#[test]
fn bit_flips_and_truncations_fall_back_to_the_previous_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let text = SMOKE.replace("count = 1100", "count = 200");
    run_steps(&text, dir, 100, 250);
    let cp = run::checkpoint_path(dir);
    let good = std::fs::read(&cp).unwrap();
    let prev = std::fs::read(checkpoint::previous_path(&cp)).unwrap();
    let prev_state = run::resume_bytes("prev", &prev).unwrap();
    assert_eq!(prev_state.world.step, 200);
    assert_eq!(run::resume_bytes("cp", &good).unwrap().world.step, 250);
    println!("checkpoint of {} bytes", good.len());

    let check_falls_back = |damaged: &[u8], what: &str| {
        std::fs::write(&cp, damaged).unwrap();
        let r = run::resume_dir(dir).unwrap_or_else(|e| panic!("{what}: {e}"));
        let why = r.refused.as_ref().map(|e| e.to_string());
        assert!(why.is_some(), "{what}: the damaged checkpoint was accepted");
        assert_eq!(r.file, checkpoint::previous_path(&cp), "{what}");
        // The state resumed is the previous checkpoint, bit for bit.
        assert_eq!(checkpoint::encode(&r.state).unwrap(), prev, "{what}");
        r.settle(dir).unwrap();
        why.unwrap()
    };
    let total_bits = 8 * good.len();
    let mut reasons = std::collections::BTreeMap::<String, usize>::new();
    for k in 0..1000 {
        let bit = k * total_bits / 1000 + k % 7;
        let mut b = good.clone();
        b[bit / 8] ^= 1 << (bit % 8);
        let why = check_falls_back(&b, &format!("bit {bit}"));
        let key = why.split_once(": ").map_or(why.as_str(), |(_, k)| k);
        let key = key.trim_start_matches("damaged checkpoint: ");
        *reasons
            .entry(key.split(" (").next().unwrap().to_string())
            .or_default() += 1;
    }
    println!("1000 bit flips refused: {reasons:?}");
    // And every bit of the header.
    for bit in 0..8 * HEADER_LEN {
        let mut b = good.clone();
        b[bit / 8] ^= 1 << (bit % 8);
        check_falls_back(&b, &format!("header bit {bit}"));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(22);
    for _ in 0..100 {
        let len = rng.gen_range(0..good.len());
        check_falls_back(&good[..len], &format!("truncated to {len} bytes"));
    }
    // The refused file was moved aside; with no checkpoint.bin the previous one is used too.
    assert!(!cp.exists());
    assert!(run::resume_dir(dir).unwrap().refused.unwrap().is_missing());

    // Both damaged: refused with both reasons, each naming its file.
    std::fs::write(&cp, &good[..good.len() / 2]).unwrap();
    let mut p = prev.clone();
    p[HEADER_LEN + 100] ^= 8;
    std::fs::write(checkpoint::previous_path(&cp), &p).unwrap();
    let err = run::resume_dir(dir).unwrap_err().to_string();
    assert!(
        err.contains("checkpoint.bin: damaged checkpoint: unexpected end of file")
            && err.contains("checkpoint.prev.bin: damaged checkpoint: payload checksum"),
        "{err}"
    );
}

/// Behind the checksum, validation refuses what the invariants can see by itself: the same
/// flips, resealed with a correct checksum, are decoded and validated; none may panic, and
/// every one that passes must be a state the engine steps without a panic.
#[test]
fn validation_alone_refuses_resealed_bit_flips_it_can_see() {
    let tmp = tempfile::tempdir().unwrap();
    let text = SMOKE.replace("count = 1100", "count = 200");
    run_steps(&text, tmp.path(), 0, 250);
    let good = std::fs::read(run::checkpoint_path(tmp.path())).unwrap();
    let payload = &good[HEADER_LEN..];
    let (mut refused, mut passed) = (0, 0);
    let total_bits = 8 * payload.len();
    for k in 0..1000 {
        let bit = k * total_bits / 1000 + k % 7;
        let mut b = payload.to_vec();
        b[bit / 8] ^= 1 << (bit % 8);
        match run::resume_bytes("resealed", &checkpoint::seal(*b"RUN_", &b)) {
            Err(_) => refused += 1,
            Ok(mut s) => {
                passed += 1;
                for _ in 0..3 {
                    let _ = s.advance();
                }
            }
        }
    }
    println!("resealed flips: {refused} refused by decoding and validation, {passed} passed");
    // The flips that pass change bits of free state (velocities, low bits of positions) that no
    // invariant fixes; the checksum is what refuses those. 453 of 1,000 are refused here.
    assert!(refused >= 400, "{refused} refused, {passed} passed");
}

/// The run that falls back ends bitwise equal to an uninterrupted run.
#[test]
fn fallback_run_ends_bitwise_equal_to_an_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let straight = run_steps(SMOKE, &a, 0, 3000);
    // Checkpoints at 1000, 2000 and at the stop, 2500; the last is damaged.
    run_steps(SMOKE, &b, 1000, 2500);
    let cp = run::checkpoint_path(&b);
    let mut bytes = std::fs::read(&cp).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x10;
    std::fs::write(&cp, &bytes).unwrap();
    let r = run::resume_dir(&b).unwrap();
    assert!(r.refused.is_some());
    assert_eq!(
        r.settle(&b).unwrap(),
        Some(b.join("checkpoint.refused.bin"))
    );
    let mut s = r.state;
    assert_eq!(s.world.step, 2000);
    // The folder agrees with the state resumed.
    let csv = std::fs::read_to_string(b.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), s.series.len() + 1);
    let scene = Scene::parse(SMOKE, "s.toml").unwrap();
    let plan = OutputPlan::from_scene(&scene, b.clone());
    run::drive(&mut s, &plan, Some(1000)).unwrap();
    assert_same(&straight, &s);
}

/// Waits (up to two minutes) for `path` to appear.
fn wait_for(path: &Path) {
    let t0 = std::time::Instant::now();
    while !path.exists() {
        assert!(
            t0.elapsed().as_secs() < 120,
            "{} never appeared",
            path.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

fn fivefold(args: &[&str]) -> std::process::Output {
    Command::new(BIN).args(args).output().unwrap()
}

/// A run with the default outputs (no step interval) but a tiny wall-clock interval, killed
/// right after its first checkpoint, resumes from it and ends bitwise equal to a straight run.
#[test]
fn killed_after_the_first_wall_clock_checkpoint_resumes_from_it() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene.toml");
    assert!(!SMOKE.contains("checkpoint_every"));
    std::fs::write(
        &scene,
        SMOKE.replace(
            "timeseries_every = 50",
            "timeseries_every = 50\ncheckpoint_minutes = 0.002",
        ),
    )
    .unwrap();
    let scene = scene.to_str().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let mut child = Command::new(BIN)
        .args(["run", scene, "--quiet", "--out", b.to_str().unwrap()])
        .spawn()
        .unwrap();
    wait_for(&run::checkpoint_path(&b));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let killed = run::resume(&run::checkpoint_path(&b)).unwrap();
    let k = killed.world.step;
    assert!(k > 0 && !killed.finished, "step {k}");
    println!("first wall-clock checkpoint at step {k}");

    let more = 300;
    let out = fivefold(&[
        "run",
        scene,
        "--quiet",
        "--resume",
        "--steps",
        &more.to_string(),
        "--out",
        b.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&format!("at step {k}")), "{err}");
    let out = fivefold(&[
        "run",
        scene,
        "--quiet",
        "--steps",
        &(k + more).to_string(),
        "--out",
        a.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let load = |d: &Path| run::resume(&run::checkpoint_path(d)).unwrap();
    assert_same(&load(&a), &load(&b));
    assert_eq!(
        std::fs::read(a.join("timeseries.csv")).unwrap(),
        std::fs::read(b.join("timeseries.csv")).unwrap()
    );
}

/// `--resume` with nothing to resume says so in one line, naming the folder; a damaged
/// checkpoint with a good previous one is named and the run goes on from the previous one.
#[test]
fn resume_messages_are_plain() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene.toml");
    let text = SMOKE.replace("count = 1100", "count = 200");
    std::fs::write(&scene, &text).unwrap();
    let scene = scene.to_str().unwrap();
    let dir = tmp.path().join("empty");
    let out = fivefold(&[
        "run",
        scene,
        "--resume",
        "--quiet",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("nothing to resume") && lines[0].contains(dir.to_str().unwrap()),
        "{err}"
    );
    assert!(!lines[0].contains("os error"), "{err}");

    let d = tmp.path().join("d");
    run_steps(&text, &d, 100, 250);
    let cp = run::checkpoint_path(&d);
    let mut b = std::fs::read(&cp).unwrap();
    b[HEADER_LEN + 1000] ^= 1;
    std::fs::write(&cp, &b).unwrap();
    let out = fivefold(&[
        "run",
        scene,
        "--resume",
        "--quiet",
        "--steps",
        "10",
        "--out",
        d.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("checkpoint.bin: damaged checkpoint: payload checksum mismatch")
            && err.contains("checkpoint.prev.bin")
            && err.contains("at step 200"),
        "{err}"
    );
}

/// The default cadence is five minutes of wall time; the explorer's live changes (pressure,
/// shear velocity, halting) leave a state that still validates.
#[test]
fn default_cadence_and_live_changes_validate() {
    let scene = Scene::parse(SMOKE, "s.toml").unwrap();
    assert_eq!(scene.output.checkpoint_minutes, 5.0);
    let plan = OutputPlan::from_scene(&scene, "x".into());
    assert_eq!(
        plan.checkpoint_wall,
        Some(std::time::Duration::from_secs(300))
    );
    let tmp = tempfile::tempdir().unwrap();
    let text = SMOKE.replace("count = 1100", "count = 200");
    let mut s = run_steps(&text, tmp.path(), 0, 100);
    s.validate().unwrap();
    s.set_pressure(2.0e4);
    s.set_shear_velocity(0.25);
    s.validate().unwrap();
    s.halt();
    s.validate().unwrap();
    // A changed constant is refused with the reason.
    s.world.material.friction = 0.4;
    let err = s.validate().unwrap_err().to_string();
    assert!(err.contains("material"), "{err}");
}
