//! `fivefold tessellate`: radical tessellation of a LAMMPS/LIGGGHTS text dump.

use crate::dem::Domain;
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
        // a restart may write its header with flags where the first had none
        let exact = kept[at]
            == DumpFrame {
                box_flags: kept[at].box_flags,
                ..f.clone()
            };
        let how = match (exact, agreement.bitwise, agreement.same_order) {
            (true, ..) => "exactly",
            (false, true, true) => {
                "with the same atoms and box (other values differ: box bounds within 1e-3 mean diameters, or columns the cells do not use)"
            }
            (false, true, false) => "with the same atoms and box, in another order",
            (false, false, _) => "with the same atoms and box, within 1e-3 mean diameters",
        };
        println!(
            "timestep {}: frame {} repeats frame {} {how} (a restart's appended dump?): tessellated once",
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
    let domain = |f: &DumpFrame| Domain {
        lo: DVec3::from_array(f.lo),
        hi: DVec3::from_array(f.hi),
        periodic: f.periodic,
    };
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
    same_box(&domain(a), &domain(b), &a.radii, Precision::OneWriter)?;
    same_spheres(
        &domain(a),
        spheres(a, &pa),
        spheres(b, &pb),
        Precision::OneWriter,
    )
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
