//! Files: atomic writes, CSV tables (typed through serde in [`table`]), LAMMPS dumps,
//! checkpoints.

pub mod checkpoint;
pub mod decimal;
pub mod dump;
pub mod roles;
pub mod same;
pub mod table;

use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` through a temporary file and a rename, so a reader (or a crash)
/// never sees a half-written file.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir)?;
    }
    let tmp = tmp_path(path);
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(".tmp");
    path.with_file_name(name)
}

/// A CSV table built in memory and written atomically.
pub struct Csv {
    text: String,
    columns: usize,
}

impl Csv {
    pub fn new(header: &[&str]) -> Csv {
        Csv {
            text: header.join(",") + "\n",
            columns: header.len(),
        }
    }

    pub fn row(&mut self, values: &[f64]) {
        debug_assert_eq!(values.len(), self.columns);
        let cells: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
        self.text.push_str(&cells.join(","));
        self.text.push('\n');
    }

    pub fn text(&self) -> &str {
        &self.text
    }

    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        atomic_write(path, self.text.as_bytes())
    }
}

/// A snapshot as a LAMMPS/LIGGGHTS text dump (the columns OVITO reads). Plate spheres get
/// type 2 (bottom) and 3 (top); grains type 1.
pub fn dump_text(s: &crate::snapshot::Snapshot) -> String {
    use std::fmt::Write as _;
    let d = &s.domain;
    let flag = |k: usize| if d.periodic[k] { "pp" } else { "ff" };
    let mut t = String::with_capacity(200 * s.len() + 400);
    let _ = write!(
        t,
        "ITEM: TIMESTEP\n{}\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS {} {} {}\n",
        s.step,
        s.len(),
        flag(0),
        flag(1),
        flag(2)
    );
    // Bounded axes: report the extent the spheres occupy (the top plate moves).
    for k in 0..3 {
        let (mut lo, mut hi) = (d.lo[k], d.hi[k]);
        if !d.periodic[k] {
            for (p, r) in s.pos.iter().zip(&s.radius) {
                lo = lo.min(p[k] - r);
                hi = hi.max(p[k] + r);
            }
        }
        let _ = writeln!(t, "{lo:e} {hi:e}");
    }
    t.push_str("ITEM: ATOMS id type x y z radius vx vy vz omegax omegay omegaz fx fy fz\n");
    for k in 0..s.len() {
        let (p, v, w, f) = (s.pos[k], s.vel[k], s.omega[k], s.force[k]);
        let _ = writeln!(
            t,
            "{} {} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e}",
            s.ids[k] + 1,
            1 + s.body[k],
            p.x,
            p.y,
            p.z,
            s.radius[k],
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z,
            f.x,
            f.y,
            f.z
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_whole_file_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/a.csv");
        let mut c = Csv::new(&["t", "x"]);
        c.row(&[0.5, 1e-9]);
        c.write(&p).unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "t,x\n0.5,0.000000001\n"
        );
        assert!(!tmp_path(&p).exists());
    }
}
