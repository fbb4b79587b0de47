//! `fivefold tessellate`: radical tessellation of a LAMMPS/LIGGGHTS text dump.

use crate::io::dump::DumpFrame;
use crate::io::roles::{TypeRoles, decide_roles};
use crate::io::same::{Agreement, Difference, Precision, Spheres, same_box, same_spheres};
use crate::tess::{Filters, TessInput, Tessellation, summarize, tessellate, write_cells_csv};
use anyhow::{Context, Result, bail};
use glam::DVec3;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct TessellateArgs {
    /// LAMMPS/LIGGGHTS text dump (ITEM: BOX BOUNDS with pp/ff flags; ATOMS with id x y z radius).
    pub dump: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "out/tessellate")]
    pub out: PathBuf,
    /// Drop faces below this share of the cell's face area.
    #[arg(long, default_value_t = 0.01)]
    pub min_face_area: f64,
    /// Merge edges shorter than this share of the cell's mean edge length.
    #[arg(long, default_value_t = 0.05)]
    pub min_edge_length: f64,
    /// Also write each frame's cells as polygons for ParaView (`cells.<timestep>.vtp`, with
    /// LFFS and volume per face, and the collection `cells.pvd`).
    #[arg(long)]
    pub vtk: bool,
    /// Atom types that are wall or plate spheres, e.g. `3` or `2,3` (all others are grains;
    /// statistics cover the grains). Without it the roles are detected and the rule printed.
    #[arg(long, value_parser = super::parse_walls)]
    pub walls: Option<super::Walls>,
}

/// Columns of `summary.csv`, one row per frame.
const SUMMARY_COLUMNS: [&str; 16] = [
    "timestep",
    "grains",
    "empty_cells",
    "touching_boundary",
    "mean_faces",
    "mean_edges_per_face",
    "mean_lffs",
    "sd_lffs",
    "mean_phi_local",
    "n3",
    "n4",
    "n5",
    "n6",
    "n7",
    "n8",
    "wall_s",
];

/// `fivefold tessellate DUMP`: one per-grain CSV and one summary line per frame.
pub fn run(a: &TessellateArgs) -> Result<()> {
    for (name, v) in [
        ("--min-face-area", a.min_face_area),
        ("--min-edge-length", a.min_edge_length),
    ] {
        if !(0.0..1.0).contains(&v) {
            bail!("{name}: must lie in [0, 1), got {v}");
        }
    }
    let frames = crate::io::dump::read_dump_without_spins_forces(&a.dump)?;
    if frames.is_empty() {
        bail!("{}: no frames", a.dump.display());
    }
    if let Some(note) = crate::io::dump::flagless_note(&a.dump, &frames) {
        println!("{note}");
    }
    // One cells.<timestep>.csv a frame. A restart with `dump_modify append yes` writes its
    // first frame again (its atoms perhaps in another order): a repeat is tessellated once, a
    // different frame refused.
    // timestep → (its place among the kept frames, its frame number in the file)
    let mut seen = std::collections::BTreeMap::new();
    let mut kept: Vec<DumpFrame> = Vec::with_capacity(frames.len());
    for (k, f) in frames.into_iter().enumerate() {
        let Some(&(at, first)) = seen.get(&f.timestep) else {
            seen.insert(f.timestep, (kept.len(), k));
            kept.push(f);
            continue;
        };
        let agreement = match same_frame(&kept[at], &f) {
            Ok(agreement) => agreement,
            Err(d) => {
                let atom = d.id.map_or(String::new(), |id| format!("atom id {id} "));
                bail!(
                    "{}: timestep {} stands in frames {} and {} (counting from 1), and they differ: {atom}{}. Each frame writes cells.<timestep>.csv; remove one of them",
                    a.dump.display(),
                    f.timestep,
                    first + 1,
                    k + 1,
                    d.what
                );
            }
        };
        let how = repeat_wording(
            agreement,
            same_box_bits(&kept[at], &f),
            same_other_columns(&kept[at], &f),
        );
        println!(
            "timestep {}: frame {} repeats frame {} {how}: tessellated once (a restart's appended dump?)",
            f.timestep,
            k + 1,
            first + 1
        );
    }
    let frames = kept;
    let roles = decide_roles(&frames, a.walls.as_ref().map(|w| w.0.as_slice()))
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.dump.display()))?;
    println!("{roles}");
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create", a.out.display()))?;
    let filters = Filters {
        min_face_area_fraction: a.min_face_area,
        min_edge_length_fraction: a.min_edge_length,
    };
    let mut summary = crate::io::Csv::new(&SUMMARY_COLUMNS);
    let mut cells_pvd = crate::record::vtk::Collection {
        path: a.out.join("cells.pvd"),
        entries: Vec::new(),
    };
    let bar = indicatif::ProgressBar::new(frames.len() as u64);
    for f in &frames {
        let (line, t) = tessellate_frame(a, f, &roles, &filters, &mut summary)?;
        if a.vtk {
            let file = write_cells_vtp(a, f, &roles, &t)?;
            // A dump has no simulated time: the collection's time is the timestep.
            cells_pvd.push(f.timestep as f64, &file);
            cells_pvd.write()?;
        }
        bar.suspend(|| println!("{line}"));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let path = a.out.join("summary.csv");
    summary.write(&path)?;
    println!(
        "wrote {} and per-grain cells.<timestep>.csv",
        path.display()
    );
    if a.vtk {
        println!(
            "wrote {} (times are timesteps) and cells.<timestep>.vtp",
            cells_pvd.path.display()
        );
    }
    Ok(())
}

/// Tessellates one frame, writes its `cells.<timestep>.csv`, adds its row to `summary` and
/// returns its summary line with the cells.
fn tessellate_frame(
    a: &TessellateArgs,
    f: &DumpFrame,
    roles: &TypeRoles,
    filters: &Filters,
    summary: &mut crate::io::Csv,
) -> Result<(String, Tessellation)> {
    let t0 = std::time::Instant::now();
    let input = input_of(f);
    let t = tessellate(&input, filters).map_err(|e| {
        // the dump's own atom id, where the error names a sphere by its index
        let atom = e
            .sphere()
            .and_then(|i| f.ids.get(i))
            .map_or(String::new(), |id| format!(" (atom id {id})"));
        anyhow::anyhow!("{}: timestep {}{atom}: {e}", a.dump.display(), f.timestep)
    })?;
    let wall = t0.elapsed().as_secs_f64();
    // Statistics cover the grains of every grain type.
    let s = summarize(&t, |i| !roles.is_wall(f.type_of(i)));
    let path = a.out.join(format!("cells.{}.csv", f.timestep));
    write_cells_csv(&path, &f.ids, &t)
        .with_context(|| format!("{}: cannot write", path.display()))?;
    let fr = s.face_order_fraction;
    summary.row(&[
        f.timestep as f64,
        s.cells as f64,
        s.empty as f64,
        s.touching_boundary as f64,
        s.mean_faces,
        s.mean_edges_per_face,
        s.mean_lffs,
        s.sd_lffs,
        s.mean_phi_local,
        fr[0],
        fr[1],
        fr[2],
        fr[3],
        fr[4],
        fr[5],
        wall,
    ]);
    let line = format!(
        "timestep {}: {} cells ({} empty, {} at a wall) in {:.1} ms; mean faces {:.3}, LFFS {:.3} ± {:.3}, φ_local {:.3}",
        f.timestep,
        s.cells,
        s.empty,
        s.touching_boundary,
        wall * 1e3,
        s.mean_faces,
        s.mean_lffs,
        s.sd_lffs,
        s.mean_phi_local
    );
    Ok((line, t))
}

/// Whether two frames of one timestep hold the same atoms in the same box: [`same_box`] and
/// [`same_spheres`] with the atom types, in any atom order (MPI ranks write in their own
/// order), at [`Precision::OneWriter`] (one dump's frames come from one program).
fn same_frame(a: &DumpFrame, b: &DumpFrame) -> Result<Agreement, Difference> {
    let places = |f: &DumpFrame| f.positions.iter().map(|&p| DVec3::from_array(p)).collect();
    let (pa, pb): (Vec<DVec3>, Vec<DVec3>) = (places(a), places(b));
    fn spheres<'a>(f: &'a DumpFrame, pos: &'a [DVec3]) -> Spheres<'a> {
        Spheres {
            ids: &f.ids,
            pos,
            radii: &f.radii,
            // the reader gives type 1 where a dump has no type column
            kinds: Some(&f.types),
        }
    }
    same_box(&a.domain(), &b.domain(), &a.radii, Precision::OneWriter)?;
    same_spheres(
        &a.domain(),
        spheres(a, &pa),
        spheres(b, &pb),
        Precision::OneWriter,
    )
}

/// How a repeated frame agrees with the first, for the line that says it is read once.
fn repeat_wording(agreement: Agreement, box_bits: bool, other_columns: bool) -> String {
    let mut how = Vec::new();
    if !agreement.same_order {
        how.push("in another order");
    }
    if !agreement.bitwise {
        how.push("places within 1e-3 mean diameters, radii within 1e-5");
    }
    if !box_bits {
        how.push("box bounds within 1e-3 mean diameters");
    }
    if !other_columns {
        how.push("other columns differ, which the cells do not use");
    }
    if how.is_empty() {
        "exactly".into()
    } else {
        format!("with the same atoms and box ({})", how.join("; "))
    }
}

/// The two frames' box bounds agree bit for bit (a restart may write the flags where the
/// first frame had none, so those are not compared).
fn same_box_bits(a: &DumpFrame, b: &DumpFrame) -> bool {
    let bits = |f: &DumpFrame| [f.lo, f.hi].map(|v| v.map(f64::to_bits));
    bits(a) == bits(b)
}

/// The columns the cells do not use (velocities, spins, forces) agree bit for bit, atom by
/// atom matched by id; called once [`same_frame`] has matched the ids.
fn same_other_columns(a: &DumpFrame, b: &DumpFrame) -> bool {
    let at: std::collections::HashMap<u64, usize> =
        a.ids.iter().enumerate().map(|(k, &id)| (id, k)).collect();
    let column = |x: &Option<Vec<[f64; 3]>>, y: &Option<Vec<[f64; 3]>>| match (x, y) {
        (None, None) => true,
        (Some(x), Some(y)) => b.ids.iter().enumerate().all(|(kb, id)| {
            let bits = |v: &[f64; 3]| v.map(f64::to_bits);
            at.get(id)
                .and_then(|&ka| x.get(ka).zip(y.get(kb)))
                .is_some_and(|(u, v)| bits(u) == bits(v))
        }),
        _ => false,
    };
    column(&a.velocities, &b.velocities)
        && column(&a.omegas, &b.omegas)
        && column(&a.forces, &b.forces)
}

/// The input of one dump frame.
fn input_of(f: &DumpFrame) -> TessInput<'_> {
    TessInput {
        positions: &f.positions,
        radii: &f.radii,
        lo: f.lo,
        hi: f.hi,
        periodic: f.periodic,
    }
}

/// Writes the grains' cells of one frame as polygons (`cells.<timestep>.vtp`, wall and plate
/// spheres left out by `roles`), with the measures of its tessellation `stats`, and returns the
/// file name.
fn write_cells_vtp(
    a: &TessellateArgs,
    f: &DumpFrame,
    roles: &TypeRoles,
    stats: &Tessellation,
) -> Result<String> {
    use rayon::prelude::*;
    let input = input_of(f);
    let geometry = crate::tess::Tessellator::new(&input)
        .with_context(|| format!("{}: timestep {}", a.dump.display(), f.timestep))?;
    let cells: Vec<_> = (0..f.positions.len())
        .into_par_iter()
        .filter(|&i| !roles.is_wall(f.type_of(i)))
        .filter_map(|i| geometry.cell(i).map(|c| (c, i)))
        .collect();
    let piece = crate::record::vtk::cells_piece(
        cells.iter().map(|(c, i)| (c, &stats.cells[*i], f.ids[*i])),
    );
    let file = format!("cells.{}.vtp", f.timestep);
    crate::record::vtk::write_vtp(&a.out.join(&file), piece)?;
    Ok(file)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_repeat_line_names_each_way_the_frames_differ() {
        let exact = Agreement {
            bitwise: true,
            same_order: true,
        };
        assert_eq!(repeat_wording(exact, true, true), "exactly");
        let moved = Agreement {
            bitwise: false,
            same_order: false,
        };
        assert_eq!(
            repeat_wording(moved, false, false),
            "with the same atoms and box (in another order; places within 1e-3 mean diameters, radii within 1e-5; box bounds within 1e-3 mean diameters; other columns differ, which the cells do not use)"
        );
        assert_eq!(
            repeat_wording(exact, true, false),
            "with the same atoms and box (other columns differ, which the cells do not use)"
        );
    }

    fn frame(text: &str) -> DumpFrame {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.txt");
        std::fs::write(&p, text).unwrap();
        crate::io::dump::read_dump(&p).unwrap().remove(0)
    }

    #[test]
    fn other_columns_and_box_bits_are_compared_atom_by_atom_and_nan_is_itself() {
        let head = "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp ff\n0 1\n0 1\n0 1\nITEM: ATOMS id type x y z radius vx vy vz\n";
        let a = frame(&format!(
            "{head}1 1 0.2 0.5 0.5 0.1 nan 0 0\n2 1 0.7 0.5 0.5 0.1 1 0 0\n"
        ));
        // the same atoms in the other order, the NaN velocity included
        let b = frame(&format!(
            "{head}2 1 0.7 0.5 0.5 0.1 1 0 0\n1 1 0.2 0.5 0.5 0.1 nan 0 0\n"
        ));
        assert!(same_other_columns(&a, &b) && same_box_bits(&a, &b));
        let agreement = same_frame(&a, &b).unwrap();
        assert_eq!(
            repeat_wording(agreement, true, true),
            "with the same atoms and box (in another order)"
        );
        let c = frame(&format!(
            "{head}2 1 0.7 0.5 0.5 0.1 2 0 0\n1 1 0.2 0.5 0.5 0.1 nan 0 0\n"
        ));
        assert!(!same_other_columns(&a, &c));
        let taller = frame(&format!(
            "{}1 1 0.2 0.5 0.5 0.1 nan 0 0\n2 1 0.7 0.5 0.5 0.1 1 0 0\n",
            head.replace("0 1\nITEM", "0 1.00001\nITEM")
        ));
        assert!(!same_box_bits(&a, &taller));
        assert!(same_frame(&a, &taller).is_ok());
    }
}
