//! Faults: SIGKILL and resume, SIGINT, injected numerical faults, mutated scene files.

use fivefold::run;
use fivefold::scene::Scene;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use std::process::Command;

const SMOKE: &str = include_str!("../../configs/smoke.toml");
const BIN: &str = env!("CARGO_BIN_EXE_fivefold");

fn scene_file(dir: &std::path::Path) -> std::path::PathBuf {
    let p = dir.join("scene.toml");
    std::fs::write(
        &p,
        SMOKE.replace(
            "timeseries_every = 50",
            "timeseries_every = 50\ncheckpoint_every = 2000",
        ),
    )
    .unwrap();
    p
}

/// Waits (up to a minute) until the run in `dir` has written its first checkpoint.
fn wait_for_checkpoint(dir: &std::path::Path) {
    let t0 = std::time::Instant::now();
    while !run::checkpoint_path(dir).exists() {
        assert!(
            t0.elapsed().as_secs() < 60,
            "no checkpoint appeared in {}",
            dir.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

fn load(dir: &std::path::Path) -> run::RunState {
    run::resume(&run::checkpoint_path(dir)).unwrap()
}

#[test]
fn sigkill_then_resume_ends_bitwise_equal_to_an_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = scene_file(tmp.path());
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let ok = Command::new(BIN)
        .args([
            "run",
            scene.to_str().unwrap(),
            "--quiet",
            "--out",
            a.to_str().unwrap(),
        ])
        .status()
        .unwrap();
    assert!(ok.success());

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(std::process::id() as u64);
    let wait = rng.gen_range(0..1500);
    let mut child = Command::new(BIN)
        .args([
            "run",
            scene.to_str().unwrap(),
            "--quiet",
            "--out",
            b.to_str().unwrap(),
        ])
        .spawn()
        .unwrap();
    // A random moment after the first checkpoint.
    wait_for_checkpoint(&b);
    std::thread::sleep(std::time::Duration::from_millis(wait));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    // Nothing half-written: the checkpoint loads and the CSV has whole rows only.
    let killed = load(&b);
    let csv = std::fs::read_to_string(b.join("timeseries.csv")).unwrap();
    assert!(
        csv.lines().all(|l| l.split(',').count() == 12),
        "truncated CSV row"
    );
    assert_eq!(csv.lines().count(), killed.series.len() + 1);
    println!(
        "killed {wait} ms after the first checkpoint; last checkpoint at step {}",
        killed.world.step
    );

    let ok = Command::new(BIN)
        .args([
            "run",
            scene.to_str().unwrap(),
            "--quiet",
            "--resume",
            "--out",
            b.to_str().unwrap(),
        ])
        .status()
        .unwrap();
    assert!(ok.success());
    let (sa, sb) = (load(&a), load(&b));
    assert_eq!(sa.world.step, sb.world.step);
    let bits = |v: &[glam::DVec3]| {
        v.iter()
            .flat_map(|x| x.to_array().map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&sa.world.pos), bits(&sb.world.pos));
    assert_eq!(bits(&sa.world.vel), bits(&sb.world.vel));
    assert_eq!(bits(&sa.world.springs), bits(&sb.world.springs));
    assert_eq!(sa.series, sb.series);
    assert_eq!(
        std::fs::read(a.join("timeseries.csv")).unwrap(),
        std::fs::read(b.join("timeseries.csv")).unwrap()
    );
}

#[test]
fn sigint_stops_cleanly_with_a_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = scene_file(tmp.path());
    let out = tmp.path().join("c");
    let child = Command::new(BIN)
        .args([
            "run",
            scene.to_str().unwrap(),
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_checkpoint(&out);
    std::thread::sleep(std::time::Duration::from_millis(200));
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let res = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    if res.status.success() {
        // The machine was fast enough to finish first: nothing to interrupt.
        assert!(load(&out).finished);
        return;
    }
    assert!(err.contains("interrupted at step"), "{err}");
    let s = load(&out);
    assert!(
        err.contains(&format!("interrupted at step {}", s.world.step)),
        "checkpoint must hold the last step: {err}"
    );
}

fn world() -> fivefold::dem::World {
    let b = Scene::parse(SMOKE, "smoke.toml")
        .unwrap()
        .build("smoke.toml")
        .unwrap();
    b.world
}

#[test]
fn injected_nan_is_named_with_step_and_grain() {
    let mut w = world();
    for _ in 0..100 {
        w.step().unwrap();
    }
    w.limits.check_interval = 1;
    w.vel[42] = glam::DVec3::splat(f64::NAN);
    let id = w.id[42];
    let mut err = None;
    for _ in 0..20 {
        if let Err(e) = w.step() {
            err = Some(e);
            break;
        }
    }
    let e = err.expect("NaN must be caught").to_string();
    println!("{e}");
    assert!(
        e.contains("non-finite") && e.contains(&format!("grain {id}")) && e.contains("step"),
        "{e}"
    );
}

#[test]
fn teleported_grain_is_named_with_both_ids() {
    let mut w = world();
    for _ in 0..100 {
        w.step().unwrap();
    }
    // Put grain 7 nearly on top of grain 8; check every step so the first victim pair is named.
    w.limits.check_interval = 1;
    w.pos[7] = w.pos[8] + glam::DVec3::new(1e-4, 0.0, 0.0);
    let (a, b) = (w.id[7], w.id[8]);
    let mut err = None;
    for _ in 0..20 {
        if let Err(e) = w.step() {
            err = Some(e);
            break;
        }
    }
    let e = err.expect("teleport must be caught").to_string();
    println!("{e}");
    assert!(
        e.contains("overlap")
            && (e.contains(&format!("grains {a} and {b}"))
                || e.contains(&format!("grains {b} and {a}"))),
        "{e}"
    );
}

/// A byte-level edit of a file: where (as a share of its length), what, and which byte.
#[derive(Clone, Debug)]
enum Edit {
    Set(f64, u8),
    Remove(f64),
    Insert(f64, u8),
}

fn apply_edits(base: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = base.to_vec();
    for e in edits {
        let at = |x: f64, len: usize| ((x * len as f64) as usize).min(len.saturating_sub(1));
        match *e {
            Edit::Set(x, v) if !b.is_empty() => {
                let k = at(x, b.len());
                b[k] = v;
            }
            Edit::Remove(x) if !b.is_empty() => {
                let k = at(x, b.len());
                b.remove(k);
            }
            Edit::Insert(x, v) => {
                let k = at(x, b.len() + 1);
                b.insert(k, v);
            }
            _ => {}
        }
    }
    b
}

fn edit_strategy() -> impl Strategy<Value = Vec<Edit>> {
    // Bytes that make TOML's own syntax: numbers, signs, brackets, quotes, new lines.
    let byte = prop_oneof![
        any::<u8>(),
        proptest::sample::select(b"0123456789.-+e[]=\"\n".to_vec()),
    ];
    let edit = prop_oneof![
        (0.0..1.0f64, byte.clone()).prop_map(|(x, v)| Edit::Set(x, v)),
        (0.0..1.0f64).prop_map(Edit::Remove),
        (0.0..1.0f64, byte).prop_map(|(x, v)| Edit::Insert(x, v)),
    ];
    proptest::collection::vec(edit, 1..6)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Property: any edit of a real scene file either builds or is refused with an error that
    /// names the file; nothing panics.
    #[test]
    fn mutated_scene_files_never_panic(edits in edit_strategy()) {
        let text = String::from_utf8_lossy(&apply_edits(SMOKE.as_bytes(), &edits)).to_string();
        let r = std::panic::catch_unwind(|| match Scene::parse(&text, "m.toml") {
            Ok(s) if s.grains.generate.as_ref().is_none_or(|g| g.count <= 2000) => {
                s.build("m.toml").map(|_| ())
            }
            Ok(_) => Ok(()),
            Err(e) => Err(e),
        });
        prop_assert!(r.is_ok(), "panic on:\n{}", text);
        if let Ok(Err(e)) = r {
            prop_assert!(e.to_string().starts_with("m.toml"), "{}", e);
        }
    }
}

#[test]
fn a_fault_during_a_run_leaves_the_last_good_state_as_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::parse(SMOKE, "smoke.toml").unwrap();
    let mut s = run::start(&scene, "smoke.toml", SMOKE).unwrap().0;
    let plan = run::OutputPlan::from_scene(&scene, dir.path().to_path_buf());
    s.inject_nan = Some((2600, 3));
    let err = run::drive(&mut s, &plan, None).unwrap_err();
    let text = err.to_string();
    println!("{text}");
    assert!(
        text.contains("non-finite") && text.contains("last good state, step 2000"),
        "{text}"
    );
    let good = run::resume(&run::checkpoint_path(dir.path())).unwrap();
    assert_eq!(good.world.step, 2000);
    assert_eq!(
        good.series.last().map(|r| r.step),
        Some(2000),
        "series matches the checkpoint"
    );
    assert!(good.world.vel.iter().all(|v| v.is_finite()));
}

/// A dump that holds one timestep twice with different atoms, types or box is refused before
/// any cells are written: each frame writes `cells.<timestep>.csv`, so the second would
/// overwrite the first. A repeat (a restart's appended dump), exact or with its atoms in
/// another order, is tessellated once.
#[test]
fn tessellate_refuses_a_repeated_timestep_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    let frame = "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp ff\n0 1\n0 1\n0 1\n\
                 ITEM: ATOMS id type x y z radius\n1 1 0.2 0.5 0.5 0.1\n2 1 0.7 0.5 0.5 0.1\n";
    let dump = dir.path().join("twice.txt");
    let moved = frame.replace("0.7 0.5 0.5", "0.6 0.5 0.5");
    std::fs::write(&dump, format!("{frame}{moved}")).unwrap();
    let out = dir.path().join("tess");
    let args = |dump: std::path::PathBuf| fivefold::cmd::tessellate::TessellateArgs {
        dump,
        out: out.clone(),
        min_face_area: 0.01,
        min_edge_length: 0.05,
        vtk: false,
        walls: None,
    };
    let refusal = |second: &str| {
        std::fs::write(&dump, format!("{frame}{second}")).unwrap();
        let e = fivefold::cmd::tessellate::run(&args(dump.clone()))
            .unwrap_err()
            .to_string();
        assert!(!out.join("cells.5.csv").exists(), "{e}");
        e
    };
    let e = refusal(&moved);
    assert!(
        e.ends_with("twice.txt: timestep 5 stands in frames 1 and 2 (counting from 1), and they differ: atom id 2 lies 1.000e-1 m from its place in the other. Each frame writes cells.<timestep>.csv; remove one of them"),
        "{e}"
    );
    let retyped = frame.replace("2 1 0.7", "2 2 0.7");
    assert!(
        refusal(&retyped).contains("they differ: atom id 2 has type 1 against 2."),
        "{}",
        refusal(&retyped)
    );
    let fewer = frame
        .replace("ATOMS\n2\n", "ATOMS\n1\n")
        .replace("2 1 0.7 0.5 0.5 0.1\n", "");
    assert!(
        refusal(&fewer).contains("they differ: 2 spheres against 1."),
        "{}",
        refusal(&fewer)
    );
    let taller = frame.replace("0 1\nITEM: ATOMS", "0 1.5\nITEM: ATOMS");
    assert!(
        refusal(&taller).contains("they differ: the box's high z bound is 1 m against 1.5 m."),
        "{}",
        refusal(&taller)
    );
    // the frame twice, the same both times (once without its box flags, which read the same
    // for this box's ff z), is tessellated once: one row in the summary
    let bounded = frame.replace("BOX BOUNDS pp pp ff", "BOX BOUNDS ff ff ff");
    let flagless = frame.replace("BOX BOUNDS pp pp ff", "BOX BOUNDS");
    // MPI ranks write atoms in their own order, and a coordinate rounded by %g differs in its
    // last digit
    let reordered = frame.replace(
        "1 1 0.2 0.5 0.5 0.1\n2 1 0.7 0.5 0.5 0.1\n",
        "2 1 0.7 0.5 0.500001 0.1\n1 1 0.2 0.5 0.5 0.1\n",
    );
    assert_ne!(reordered, frame);
    for (name, first, second) in [
        ("again.txt", frame, frame),
        ("flagless.txt", flagless.as_str(), bounded.as_str()),
        ("reordered.txt", frame, reordered.as_str()),
    ] {
        let again = dir.path().join(name);
        std::fs::write(&again, format!("{first}{second}")).unwrap();
        let _ = std::fs::remove_dir_all(&out);
        fivefold::cmd::tessellate::run(&args(again)).unwrap();
        assert!(out.join("cells.5.csv").exists());
        let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
        assert_eq!(summary.lines().count(), 2, "{summary}");
    }
}
