//! Tests of the dump reader and writer: layouts, errors, mutations, parallel frames.

use super::*;

const SAMPLE: &str = "ITEM: TIMESTEP
1000
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS pp pp ff
0.0 10.0
-1 1e1
0 20
ITEM: ATOMS x y z id diameter type extra vx vy vz
0.5 0.5 0.5 1 0.2 1 7 0.1 0.2 0.3
1.5 0.5 0.5 2 0.3 2 7 0 0 0
2.5 0.5 0.5 3 0.2 1 7 -1 -2 -3
ITEM: TIMESTEP
2000
ITEM: NUMBER OF ATOMS
1
ITEM: BOX BOUNDS fm pp fs
0 1
0 1
0 1
ITEM: ATOMS id radius x y z
9 0.05 0.1 0.2 0.3
";

fn err(s: &str) -> String {
    parse_dump("dump.txt", s.as_bytes())
        .unwrap_err()
        .to_string()
}

#[test]
fn parses_frames_and_columns() {
    let fr = parse_dump("dump.txt", SAMPLE.as_bytes()).unwrap();
    assert_eq!(fr.len(), 2);
    let f = &fr[0];
    assert_eq!(f.timestep, 1000);
    assert_eq!(f.periodic, [true, true, false]);
    assert_eq!(f.lo, [0.0, -1.0, 0.0]);
    assert_eq!(f.hi, [10.0, 10.0, 20.0]);
    assert_eq!(f.ids, vec![1, 2, 3]);
    assert_eq!(f.types, vec![1, 2, 1]);
    assert_eq!(f.radii, vec![0.1, 0.15, 0.1]);
    assert_eq!(f.positions[1], [1.5, 0.5, 0.5]);
    assert_eq!(f.velocities.as_ref().unwrap()[2], [-1.0, -2.0, -3.0]);
    assert!(f.omegas.is_none() && f.forces.is_none());
    let g = &fr[1];
    assert_eq!(g.periodic, [false, true, false]);
    assert_eq!(g.types, vec![1]);
    assert_eq!(g.radii, vec![0.05]);
    assert!(g.velocities.is_none());
}

#[test]
fn spins_and_forces_can_be_skipped_unread() {
    let text = "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp ff\n0 1\n0 1\n0 1\n\
                ITEM: ATOMS id x y z radius vx vy vz omegax omegay omegaz fx fy fz\n\
                1 0.1 0.2 0.3 0.05 1 2 3 4 5 6 7 8 9\n\
                2 0.4 0.5 0.6 0.05 -1 -2 -3 -4 -5 -6 x y z\n";
    assert!(err(text).contains(":11: cannot parse force 'x'"));
    let full = parse(
        "dump.txt",
        text.replace("-6 x y z", "-6 7 8 9").as_bytes(),
        true,
    )
    .unwrap();
    let part = parse("dump.txt", text.as_bytes(), false).unwrap();
    assert_eq!(full[0].omegas.as_ref().unwrap()[0], [4.0, 5.0, 6.0]);
    assert!(part[0].omegas.is_none() && part[0].forces.is_none());
    assert_eq!(part[0].positions, full[0].positions);
    assert_eq!(part[0].radii, full[0].radii);
    assert_eq!(part[0].velocities, full[0].velocities);
    // the columns are still counted
    let short = text.replace("-6 x y z", "-6 x y");
    let e = parse("dump.txt", short.as_bytes(), false).unwrap_err();
    assert_eq!(e.to_string(), "dump.txt:11: expected 14 columns, found 13");
}

#[test]
fn error_messages() {
    let e = err(&SAMPLE.replace("1.5 0.5 0.5 2 0.3 2 7 0 0 0", "1.5 0.5 0.5 2 0.3 2 7 0 0"));
    assert_eq!(e, "dump.txt:11: expected 10 columns, found 9");
    let e = err(&SAMPLE.replace("x y z id diameter", "x y z id mass"));
    assert_eq!(e, "dump.txt:9: missing column 'radius'");
    let e = err(&SAMPLE.replace("NUMBER OF ATOMS\n3", "NUMBER OF ATOMS\n4"));
    assert_eq!(
        e,
        "dump.txt:13: number of atoms says 4 but 3 lines followed"
    );
    let e = err(&SAMPLE.replace("2.5 0.5", "2.5x 0.5"));
    assert_eq!(e, "dump.txt:12: cannot parse coordinate '2.5x'");
    let e = err(&SAMPLE.replace("fm pp fs", "fm pp pf"));
    assert_eq!(
        e,
        "dump.txt:17: box flag 'pf' of z is neither periodic (pp) nor bounded (f, s, m at each end)"
    );
    for flags in ["pp pp", "pp pp ff qq"] {
        let e = err(&SAMPLE.replace("pp pp ff", flags));
        assert!(
            e.starts_with("dump.txt:5: expected 3 box flags (one an axis) or none, found "),
            "{e}"
        );
    }
    let e = err(&SAMPLE.replace("pp pp ff", "abc origin pp pp ff"));
    assert_eq!(e, "dump.txt:5: triclinic boxes are not supported");
    let e = err(&SAMPLE.replace("pp pp ff", "pp qq ff"));
    assert!(
        e.starts_with("dump.txt:5: box flag 'qq' of y is neither"),
        "{e}"
    );
    let e = err(&SAMPLE.replace("pp pp ff", "pp pp ff xy xz yz"));
    assert_eq!(e, "dump.txt:5: triclinic boxes are not supported");
    let e = err(&SAMPLE.replace("0 20\n", "0 20 0.5\n"));
    assert_eq!(e, "dump.txt:8: triclinic boxes are not supported");
    let e = err("ITEM: TIMESTEP\n12\nITEM: NUMBER OF ATOMS\n");
    assert_eq!(
        e,
        "dump.txt:4: unexpected end of file, expected the number of atoms"
    );
    let e = err("hello\n");
    assert_eq!(e, "dump.txt:1: expected 'ITEM: TIMESTEP', found 'hello'");
    let e = err(&SAMPLE.replace("id radius", "id diameter radius"));
    assert!(
        e.starts_with("dump.txt:21: duplicate column 'radius'"),
        "{e}"
    );
    assert!(parse_dump("d", b"").unwrap().is_empty());
    let r = read_dump("/nonexistent/dump.txt").unwrap_err().to_string();
    assert!(r.starts_with("/nonexistent/dump.txt: "), "{r}");
}

/// A repeated atom id is refused at its repeat, with the line of its first occurrence, in
/// any order of ids.
#[test]
fn refuses_a_repeated_atom_id() {
    let e = err(&SAMPLE.replace("2.5 0.5 0.5 3 0.2", "2.5 0.5 0.5 1 0.2"));
    assert_eq!(e, "dump.txt:12: atom id 1 again (first on line 10)");
    let e = err(&SAMPLE.replace("1.5 0.5 0.5 2 0.3", "1.5 0.5 0.5 3 0.3"));
    assert_eq!(e, "dump.txt:12: atom id 3 again (first on line 11)");
    assert_eq!(repeated_id(&[5, 1, 9, 1, 5]), Some((1, 3)));
    assert_eq!(repeated_id(&[3, 1, 2]), None);
    assert_eq!(repeated_id(&[]), None);
}

/// A column named twice (LIGGGHTS's tutorial layout `id type type x y z …`) is read once when
/// every line gives it the same value twice, and refused at the first line where it differs;
/// ids of 0 throughout (`atom_modify id no`) are refused with the reason.
#[test]
fn a_column_named_twice_is_read_once() {
    let liggghts = SAMPLE
        .replace("id diameter type extra", "id diameter type type extra")
        .replace(" 0.2 1 7 ", " 0.2 1 1 7 ")
        .replace(" 0.3 2 7 ", " 0.3 2 2.0 7 ");
    let fr = parse_dump("dump.txt", liggghts.as_bytes()).unwrap();
    assert_eq!(fr, parse_dump("dump.txt", SAMPLE.as_bytes()).unwrap());
    assert!(same_value("nan", "nan") && same_value("2", "2.0") && !same_value("1", "2"));
    // a repeat of a column left unread (spins, forces) is left unchecked
    let spins = "ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n\
                 ITEM: ATOMS id x y z radius omegax omegay omegaz omegax\n1 0.5 0.5 0.5 0.1 1 2 3 4\n";
    assert!(parse("d", spins.as_bytes(), false).is_ok());
    let e = parse("d", spins.as_bytes(), true).unwrap_err().to_string();
    assert_eq!(
        e,
        "d:10: column 'omegax' is given twice and its values differ ('1' and '4')"
    );
    let e = err(&liggghts.replace(" 0.3 2 2.0 7 ", " 0.3 2 1 7 "));
    assert_eq!(
        e,
        "dump.txt:11: column 'type' is given twice and its values differ ('2' and '1')"
    );
    let e = err(&SAMPLE
        .replace(" 0.5 2 0.3", " 0.5 0 0.3")
        .replace(" 0.5 3 0.2", " 0.5 0 0.2")
        .replace(" 0.5 1 0.2", " 0.5 0 0.2"));
    assert!(
        e.starts_with(
            "dump.txt:11: atom id 0 again (first on line 10): each atom needs its own id"
        ),
        "{e}"
    );
}

/// A `BOX BOUNDS` line without flags (older dumps) reads every axis as bounded, and the
/// note says so, counting the frames.
#[test]
fn missing_box_flags_are_read_as_bounded_and_said() {
    let fr = parse_dump(
        "d",
        SAMPLE
            .replace("BOX BOUNDS pp pp ff", "BOX BOUNDS")
            .as_bytes(),
    )
    .unwrap();
    assert_eq!((fr[0].periodic, fr[0].box_flags), ([false; 3], false));
    assert!(fr[1].box_flags);
    assert_eq!(
        flagless_note(Path::new("d.txt"), &fr).unwrap(),
        "d.txt: `ITEM: BOX BOUNDS` names no boundary flags in 1 of 2 frames (the first at timestep 1000); their axes are read as bounded (not periodic)"
    );
    let fr = parse_dump("d", SAMPLE.as_bytes()).unwrap();
    assert_eq!(flagless_note(Path::new("d.txt"), &fr), None);
}

/// `dump_modify units yes` and `time yes` blocks before a timestep are read past, and each
/// frame's stretch for the parallel reading begins at them.
#[test]
fn units_and_time_blocks_are_read_past() {
    let second = SAMPLE.find("ITEM: TIMESTEP\n2000").unwrap();
    let text = format!(
        "ITEM: UNITS\nsi\nITEM: TIME\n0.01\n{}ITEM: TIME\n0.02\n{}",
        &SAMPLE[..second],
        &SAMPLE[second..]
    );
    let plain = parse_dump("d", SAMPLE.as_bytes()).unwrap();
    assert_eq!(parse_dump("d", text.as_bytes()).unwrap(), plain);
    assert_eq!(parse_lines("d", &text, true).unwrap(), plain);
    let at = text.find("ITEM: TIME\n0.02").unwrap();
    assert_eq!(frame_bounds(&text), [0, at, text.len()]);
    let e = err(&text.replace("0.02", "soon"));
    assert!(e.ends_with(": cannot parse time 'soon'"), "{e}");
    // a block header before two TIMESTEP lines: the stretches still start in order
    let odd = text.replace("ITEM: TIME\n0.02\n", "ITEM: UNITS\nITEM: TIMESTEP\n");
    let b = frame_bounds(&odd);
    assert!(b.windows(2).all(|w| w[0] < w[1]), "{b:?}");
    assert_eq!(
        parse_dump("d", odd.as_bytes()).map_err(|e| e.to_string()),
        parse_lines("d", &odd, true).map_err(|e| e.to_string())
    );
}

#[test]
fn round_trip() {
    let mut f = parse_dump("d", SAMPLE.as_bytes()).unwrap().remove(0);
    f.positions[0] = [0.1 + 0.2, 1.0 / 3.0, 5e-324];
    f.radii[2] = std::f64::consts::PI * 1e-7;
    f.omegas = Some(vec![[1.0, -0.0, 2.5e300]; 3]);
    f.forces = Some(vec![[f64::MIN_POSITIVE, 3.0, -7.25]; 3]);
    let mut buf = Vec::new();
    write_dump(&mut buf, &f).unwrap();
    write_dump(&mut buf, &f).unwrap();
    let back = parse_dump("d", &buf).unwrap();
    assert_eq!(back.len(), 2);
    assert_eq!(back[0], f);
    assert_eq!(back[0].positions[0][0].to_bits(), (0.1f64 + 0.2).to_bits());
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig {
        cases: 20_000,
        ..Default::default()
    })]

    /// Property: any edit of a real dump (bytes set, removed, inserted from the format's
    /// own alphabet, or a cut) parses or is refused; nothing panics, and a frame that
    /// parses has one length for every per-atom column.
    #[test]
    fn never_panics_on_mutations(
        edits in proptest::collection::vec(
            (0..4u8, 0.0..1.0f64, proptest::sample::select(
                b" \n\t0123456789.-+eEpfxyzITEM:ATOMSNUBRO\xff".to_vec())),
            1..5,
        )
    ) {
        let mut b = SAMPLE.as_bytes().to_vec();
        for (kind, x, v) in edits {
            if b.is_empty() {
                break;
            }
            let k = ((x * b.len() as f64) as usize).min(b.len() - 1);
            match kind {
                0 => b[k] = v,
                1 => {
                    b.remove(k);
                }
                2 => b.insert(k, v),
                _ => b.truncate(k),
            }
        }
        // frames read in parallel give what one pass gives, errors included
        if let Ok(text) = std::str::from_utf8(&b) {
            let one_pass = format!("{:?}", parse_lines("m", text, true).map_err(|e| e.to_string()));
            let parallel = on_two_threads(|| {
                format!("{:?}", parse_dump("m", &b).map_err(|e| e.to_string()))
            });
            proptest::prop_assert_eq!(parallel, one_pass);
        }
        if let Ok(frames) = parse_dump("m", &b) {
            for f in frames {
                let n = f.ids.len();
                proptest::prop_assert!(f.positions.len() == n && f.radii.len() == n && f.types.len() == n);
                for v in [&f.velocities, &f.omegas, &f.forces].into_iter().flatten() {
                    proptest::prop_assert_eq!(v.len(), n);
                }
            }
        }
    }
}

#[test]
fn frame_bounds_are_the_lines_the_parser_reads_as_timestep_headers() {
    let text = "ITEM: TIMESTEP\r\n1\r\n\
                x TIMESTEP TIMESTEP\n\
                \u{a0} ITEM:\u{2003}TIMESTEP\r\n\
                ITEM: TIMESTEPS\n\
                ITEM: NUMBER OF ATOMS TIMESTEP\n\
                ITEM: TIMESTEP";
    let starts: Vec<&str> = text.split_inclusive('\n').collect();
    let at = |k: usize| starts[..k].iter().map(|l| l.len()).sum::<usize>();
    // the first line is the start of the text; the junk line and the other item are not
    // headers; the Unicode-spaced one, `TIMESTEPS` and the last line without a newline are
    assert_eq!(frame_bounds(text), [0, at(3), at(4), at(6), text.len()]);
    for (k, l) in starts.iter().enumerate().skip(1) {
        assert_eq!(
            is_timestep_header(l),
            [3, 4, 6].contains(&k),
            "line {k}: {l:?}"
        );
    }
}

#[test]
fn frames_read_in_parallel_keep_order_and_line_numbers() {
    on_two_threads(frames_read_in_parallel);
}

/// Runs `f` on a pool of two threads, so that the parallel reading is taken whatever the
/// machine's core count (one thread reads in one pass).
fn on_two_threads<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(f)
}

fn frames_read_in_parallel() {
    assert_eq!(rayon::current_num_threads(), 2);
    // ten frames: the start, nine more headers and the end, so the parallel path is taken
    assert_eq!(frame_bounds(&SAMPLE.repeat(5)).len(), 11);
    let copy =
        |step: usize| SAMPLE.replace("TIMESTEP\n1000", &format!("TIMESTEP\n{}", 1000 + step));
    let text: String = (0..5).map(copy).collect();
    let frames = parse_dump("d", text.as_bytes()).unwrap();
    let steps: Vec<u64> = frames.iter().map(|f| f.timestep).collect();
    assert_eq!(
        steps,
        [1000, 2000, 1001, 2000, 1002, 2000, 1003, 2000, 1004, 2000]
    );
    // an error in the ninth frame names its line in the whole file
    let lines_per_sample = SAMPLE.lines().count();
    let bad: String = (0..5)
        .map(|k| match k {
            4 => copy(k).replace("2.5 0.5", "2.5x 0.5"),
            _ => copy(k),
        })
        .collect();
    assert_eq!(
        err(&bad),
        format!(
            "dump.txt:{}: cannot parse coordinate '2.5x'",
            4 * lines_per_sample + 12
        )
    );
    // a frame cut after its timestep: the one-pass message, which names the next
    // frame's header, not the end of a stretch
    let second = SAMPLE.find("ITEM: TIMESTEP\n2000").unwrap();
    let cut = format!("{}ITEM: TIMESTEP\n2000\n{}", &SAMPLE[..second], copy(1));
    assert_eq!(
        err(&cut),
        format!(
            "dump.txt:{}: expected 'ITEM: NUMBER OF ATOMS', found 'ITEM: TIMESTEP'",
            SAMPLE[..second].lines().count() + 3
        )
    );
}

#[test]
fn huge_atom_counts_are_refused() {
    // huge atom counts must not allocate absurdly
    let e = err(&SAMPLE.replace("NUMBER OF ATOMS\n3", "NUMBER OF ATOMS\n99999999999"));
    assert!(e.contains("lines followed"), "{e}");
}
