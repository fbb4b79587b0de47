//! Writing a frame as a LAMMPS text dump that the reader reads back bit for bit.

use super::DumpFrame;
use std::io::Write;

/// Write one frame (boundary flags always written: a frame read without them comes back
/// with `box_flags` set) as
/// `ITEM: ATOMS id type x y z radius vx vy vz omegax omegay omegaz fx fy fz`
/// (missing vectors are written as zeros). Numbers use Rust's shortest
/// round-trip formatting, so reading back gives bit-identical values.
pub fn write_dump(w: &mut impl Write, f: &DumpFrame) -> std::io::Result<()> {
    let n = f.positions.len();
    let bad = |what: &str| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("frame has {n} positions but a different number of {what}"),
        )
    };
    if f.ids.len() != n || f.radii.len() != n {
        return Err(bad("ids or radii"));
    }
    if !f.types.is_empty() && f.types.len() != n {
        return Err(bad("types"));
    }
    for (o, what) in [
        (&f.velocities, "velocities"),
        (&f.omegas, "omegas"),
        (&f.forces, "forces"),
    ] {
        if o.as_ref().is_some_and(|v| v.len() != n) {
            return Err(bad(what));
        }
    }
    let flag = |p: bool| if p { "pp" } else { "ff" };
    writeln!(w, "ITEM: TIMESTEP\n{}", f.timestep)?;
    writeln!(w, "ITEM: NUMBER OF ATOMS\n{n}")?;
    writeln!(
        w,
        "ITEM: BOX BOUNDS {} {} {}",
        flag(f.periodic[0]),
        flag(f.periodic[1]),
        flag(f.periodic[2])
    )?;
    for a in 0..3 {
        writeln!(w, "{:?} {:?}", f.lo[a], f.hi[a])?;
    }
    writeln!(
        w,
        "ITEM: ATOMS id type x y z radius vx vy vz omegax omegay omegaz fx fy fz"
    )?;
    let zero = [0.0; 3];
    for k in 0..n {
        let p = f.positions[k];
        let v = f.velocities.as_ref().map_or(zero, |v| v[k]);
        let o = f.omegas.as_ref().map_or(zero, |v| v[k]);
        let fo = f.forces.as_ref().map_or(zero, |v| v[k]);
        writeln!(
            w,
            "{} {} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
            f.ids[k],
            f.type_of(k),
            p[0],
            p[1],
            p[2],
            f.radii[k],
            v[0],
            v[1],
            v[2],
            o[0],
            o[1],
            o[2],
            fo[0],
            fo[1],
            fo[2]
        )?;
    }
    Ok(())
}
