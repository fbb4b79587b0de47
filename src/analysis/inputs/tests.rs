//! Tests of reading the inputs: repeated steps, numbering, images, the same input twice.
use super::*;

/// Grains far larger than a periodic length are refused before any analysis, naming the
/// file and the timestep; a dump periodic in z and one grain thick (LAMMPS 2D) is read.
#[test]
fn grains_far_larger_than_a_periodic_length_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let dump = |r: f64, z_len: f64| {
        format!(
            "ITEM: TIMESTEP\n7\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 {z_len}\n\
             ITEM: ATOMS id type x y z radius\n1 1 0.25 0.5 0 {r}\n2 1 0.75 0.5 0 {r}\n"
        )
    };
    let huge = dir.path().join("huge.txt");
    std::fs::write(&huge, dump(1e300, 1.0)).unwrap();
    let e = load_inputs(&[huge], None).unwrap_err().to_string();
    assert!(
        e.contains("huge.txt: timestep 7: the widest coarse-graining (5 mean diameters")
            && e.contains("periodic images of the box, more than 1e5"),
        "{e}"
    );
    let thin = dir.path().join("thin.txt");
    std::fs::write(&thin, dump(0.05, 0.1)).unwrap();
    assert_eq!(load_inputs(&[thin], None).unwrap().snapshots.len(), 1);
    // (2⌈3σ/L⌉ + 1) a periodic axis: 5 × 5 × 31 for σ = 0.5 over 1 × 1 × 0.1
    let g = super::super::coarse::Geometry {
        lo: glam::DVec3::ZERO,
        len: glam::DVec3::new(1.0, 1.0, 0.1),
        periodic: [true, true, true],
    };
    assert_eq!(super::super::coarse::images(&g, 0.5), 775.0);
}

/// One input given twice, even under another spelling of its path, is refused.
#[test]
fn an_input_given_twice_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("d.txt");
    std::fs::write(
        &d,
        "ITEM: TIMESTEP\n7\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n\
         ITEM: ATOMS id type x y z radius\n1 1 0.5 0.5 0.5 0.1\n",
    )
    .unwrap();
    let other = dir.path().join(".").join("d.txt");
    let e = load_inputs(&[d.clone(), other], None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("d.txt is given twice (also as "), "{e}");
    assert_eq!(load_inputs(&[d], None).unwrap().snapshots.len(), 1);
}

fn frame(step: u64, x: f64, grains: usize) -> String {
    let mut t = format!(
        "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{grains}\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n\
         ITEM: ATOMS id type x y z radius\n"
    );
    for k in 0..grains {
        t += &format!("{} 1 {x} {} 0.5 0.05\n", k + 1, 0.1 + 0.2 * k as f64);
    }
    t
}

/// A step given twice is analysed once when both hold the same spheres (a restart's
/// repeat, in any atom order, within text rounding), and refused when they differ, naming
/// both files; inputs of different grain counts are read (atoms may leave a run).
#[test]
fn a_step_given_twice_is_read_once_or_refused() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: String| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let a = write("a.txt", frame(10, 0.5, 2) + &frame(20, 0.5, 2));
    // the repeat lists its atoms in the other order, rounded 1e-5 mean diameters away
    let shuffled = {
        let f = frame(20, 0.500001, 2);
        let (head, atoms) = f.split_at(f.find("radius\n").unwrap() + 7);
        let mut lines: Vec<&str> = atoms.lines().collect();
        lines.reverse();
        format!("{head}{}\n", lines.join("\n"))
    };
    let again = write("again.txt", shuffled + &frame(30, 0.5, 2));
    let all = load_inputs(&[a.clone(), again.clone()], None).unwrap();
    let steps: Vec<u64> = all.snapshots.iter().map(|s| s.step).collect();
    assert_eq!(steps, [10, 20, 30]);
    assert_eq!(all.notes.len(), 1, "{:?}", all.notes);
    assert!(
        all.notes[0].starts_with("step 20 is given twice with the same spheres (")
            && all.notes[0].contains("again.txt); it is analysed once, from "),
        "{:?}",
        all.notes
    );
    // the tolerance is 1e-3 mean diameters (1e-4 m) here: 5e-5 m passes, 2e-4 m does not
    let near = write("near.txt", frame(20, 0.50005, 2));
    assert_eq!(
        load_inputs(&[a.clone(), near], None)
            .unwrap()
            .snapshots
            .len(),
        2
    );
    let other = write("other.txt", frame(20, 0.5002, 2));
    let e = load_inputs(&[a.clone(), other], None)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("step 20 is given twice with different spheres (")
            && e.contains("a.txt and ")
            && e.contains("other.txt: atom id 1 lies 2.000e-4 m from its place in the other): snapshots of different runs"),
        "{e}"
    );
    // far from 0, six digits round by more than 1e-3 diameters: 1e-5 of the value counts
    let far = |x: f64| {
        format!(
            "ITEM: TIMESTEP\n50\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n1000 1001\n0 1\n0 1\n\
             ITEM: ATOMS id type x y z radius\n1 1 {x} 0.5 0.5 0.05\n"
        )
    };
    let full = write("full.txt", far(1000.5039));
    let rounded = write("rounded.txt", far(1000.5));
    assert_eq!(
        load_inputs(&[full, rounded], None).unwrap().snapshots.len(),
        1
    );
    let within = write("within.txt", frame(10, 0.5, 2) + &frame(10, 0.7, 2));
    let e = load_inputs(&[within], None).unwrap_err().to_string();
    assert!(
        e.contains("within.txt: step 10 is given twice with different spheres")
            && e.ends_with("remove one of the two frames"),
        "{e}"
    );
    let more = write("more.txt", frame(40, 0.5, 3));
    let all = load_inputs(&[a, more], None).unwrap();
    assert_eq!(all.snapshots.len(), 3);
    assert!(
        all.notes
            .iter()
            .any(|n| n.contains("more.txt differs from ")
                && n.ends_with("a.txt (2 grains against 3); they are analysed as one run")),
        "{:?}",
        all.notes
    );
}

/// A run folder's full-precision snapshot is kept over a dump of the same state, whichever
/// comes first.
#[test]
fn the_full_precision_snapshot_is_kept() {
    let dir = tempfile::tempdir().unwrap();
    let dump = dir.path().join("d.txt");
    std::fs::write(&dump, frame(20, 0.5, 2)).unwrap();
    let mut exact = load_inputs(std::slice::from_ref(&dump), None)
        .unwrap()
        .snapshots
        .remove(0);
    exact.pos[0].x = 0.500_01;
    let run = dir.path().join("run");
    std::fs::create_dir(&run).unwrap();
    crate::io::checkpoint::save(&run.join("snap.0000000020.bin"), &exact).unwrap();
    for inputs in [[dump.clone(), run.clone()], [run.clone(), dump.clone()]] {
        let all = load_inputs(&inputs, None).unwrap();
        assert_eq!(all.snapshots.len(), 1);
        assert_eq!(all.snapshots[0].pos[0].x, 0.500_01);
        assert!(
            all.notes
                .iter()
                .any(|n| n.contains("it is analysed once, from ")
                    && n.contains("snap.0000000020.bin")),
            "{:?}",
            all.notes
        );
    }
}

/// A dump numbered from 0 keeps its ids (with a line), one numbered from 1 (LAMMPS) takes
/// id − 1, and ids a 32-bit snapshot id cannot hold are refused.
#[test]
fn dump_ids_from_0_or_1_are_kept_apart() {
    let dir = tempfile::tempdir().unwrap();
    let with_ids = |ids: [u64; 2]| {
        let p = dir.path().join(format!("ids-{}-{}.txt", ids[0], ids[1]));
        let text = frame(20, 0.5, 2)
            .replace("\n1 1 ", &format!("\n{} 1 ", ids[0]))
            .replace("\n2 1 ", &format!("\n{} 1 ", ids[1]));
        std::fs::write(&p, text).unwrap();
        load_inputs(&[p], None).map(|a| {
            let mut ids = a.snapshots[0].ids.clone();
            ids.sort_unstable();
            (ids, a.notes)
        })
    };
    let (ids, notes) = with_ids([1, 2]).unwrap();
    assert_eq!((ids, notes.len()), (vec![0, 1], 0));
    let (ids, notes) = with_ids([0, 1]).unwrap();
    assert_eq!(ids, [0, 1]);
    assert!(notes[0].starts_with("atom ids start from 0 in ") && notes[0].ends_with("ids-0-1.txt, so every dump's ids are kept as they are (LAMMPS numbers from 1, and fivefold's snapshot ids are its atom ids minus 1)"), "{notes:?}");
    assert_eq!(with_ids([1, 1 << 32]).unwrap().0, [0, u32::MAX]);
    let e = with_ids([1, (1 << 32) + 1]).unwrap_err().to_string();
    assert!(
        e.ends_with(
            "timestep 20: atom id 4294967297 is beyond 4294967296, the largest id fivefold keeps"
        ),
        "{e}"
    );
    let e = with_ids([0, 1 << 32]).unwrap_err().to_string();
    assert!(
        e.ends_with("atom id 4294967296 is beyond 4294967295, the largest id fivefold keeps"),
        "{e}"
    );
}

/// One numbering for all dump inputs of a run: a later dump without atom 0 (it left the
/// box) keeps its ids as the earlier one numbered from 0 does, so the same atom keeps its
/// snapshot id, and its exact repeat is read once.
#[test]
fn dump_inputs_of_one_run_share_a_numbering() {
    let dir = tempfile::tempdir().unwrap();
    let three = frame(0, 0.5, 3)
        .replace("\n1 1 ", "\n0 1 ")
        .replace("\n2 1 ", "\n1 1 ")
        .replace("\n3 1 ", "\n2 1 ");
    let later = frame(1000, 0.5, 2);
    let a = dir.path().join("a.txt");
    std::fs::write(&a, three + &later).unwrap();
    let b = dir.path().join("b.txt");
    std::fs::write(&b, &later).unwrap();
    for inputs in [vec![a.clone(), b.clone()], vec![b.clone(), a.clone()]] {
        let all = load_inputs(&inputs, None).unwrap();
        assert_eq!(all.snapshots.len(), 2);
        let mut ids = all.snapshots[1].ids.clone();
        ids.sort_unstable();
        assert_eq!(ids, [1, 2]);
        assert!(
            all.notes
                .iter()
                .any(|n| n.starts_with("atom ids start from 0 in "))
        );
    }
}

/// A coordinate that is not finite matches only itself.
#[test]
fn a_coordinate_that_is_not_finite_matches_only_itself() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, x: &str| {
        let p = dir.path().join(name);
        std::fs::write(
            &p,
            frame(20, 0.5, 2).replacen("0.5 0.1 ", &format!("{x} 0.1 "), 1),
        )
        .unwrap();
        p
    };
    let (finite, inf) = (write("p.txt", "0.5"), write("q.txt", "inf"));
    for inputs in [[finite.clone(), inf.clone()], [inf.clone(), finite.clone()]] {
        let e = load_inputs(&inputs, None).unwrap_err().to_string();
        assert!(
            e.contains("atom id 1 has a coordinate that is not finite, or too large to compare, in one of them"),
            "{e}"
        );
    }
    let again = write("r.txt", "inf");
    assert_eq!(load_inputs(&[inf, again], None).unwrap().snapshots.len(), 1);
}

/// Two inputs whose steps interleave without a step in common (two runs written at other
/// intervals) get one note; a run and its continuation, a dump of one step, or a restart that
/// repeats a step of the run do not.
#[test]
fn inputs_whose_steps_interleave_are_noted() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, steps: &[u64]| {
        let p = dir.path().join(name);
        let text: String = steps.iter().map(|&t| frame(t, 0.5, 2)).collect();
        std::fs::write(&p, text).unwrap();
        p
    };
    let run = write("run.txt", &[10, 20, 30]);
    let other = write("other.txt", &[15, 25]);
    let third = write("third.txt", &[12, 14]);
    let all = load_inputs(&[run.clone(), other, third], None).unwrap();
    assert_eq!(all.snapshots.len(), 7);
    let interleave: Vec<&String> = all
        .notes
        .iter()
        .filter(|n| n.contains("interleave"))
        .collect();
    assert_eq!(interleave.len(), 1, "{:?}", all.notes);
    let n = interleave[0];
    assert!(
        n.starts_with("the steps of ")
            && n.contains("run.txt (10–30) and ")
            && n.contains("other.txt (15–25), of ")
            && n.contains("third.txt (12–14) interleave without a step in common"),
        "{n}"
    );
    for (name, steps) in [
        ("next.txt", &[40, 50][..]),
        ("one.txt", &[25][..]),
        ("restart.txt", &[20, 25, 30, 35][..]),
    ] {
        let more = write(name, steps);
        let all = load_inputs(&[run.clone(), more], None).unwrap();
        assert!(
            !all.notes.iter().any(|n| n.contains("interleave")),
            "{name}: {:?}",
            all.notes
        );
    }
}
