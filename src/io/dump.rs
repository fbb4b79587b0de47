//! LAMMPS / LIGGGHTS text dump reader and writer.
//!
//! Reads any number of frames of the form
//! ```text
//! ITEM: TIMESTEP
//! 1000
//! ITEM: NUMBER OF ATOMS
//! 2
//! ITEM: BOX BOUNDS pp pp ff
//! 0 10
//! 0 10
//! 0 20
//! ITEM: ATOMS id type x y z radius vx vy vz
//! 1 1 0.5 0.5 0.5 0.1 0 0 0
//! 2 1 1.5 0.5 0.5 0.1 0 0 0
//! ```
//! `ITEM: UNITS` and `ITEM: TIME` blocks before a timestep (`dump_modify units yes`,
//! `time yes`) are read past. Columns may come in any order; `id x y z` and `radius` (or `diameter`)
//! are required, `type`, `vx vy vz`, `omegax omegay omegaz`, `fx fy fz` are
//! optional, unknown columns are ignored. A column named twice (LIGGGHTS's `id type type`)
//! is read once, and every line must give it the same value twice. A box flag `pp` (or `p`) marks a
//! periodic axis; `ff`, `fs`, `mm`, … (letters of f, s, m) or no flag a bounded one; any
//! other flag is refused. Triclinic boxes are rejected.
//! Every error names the file, the line and the reason; no input panics.

use rayon::prelude::*;
use std::fmt;
use std::path::Path;

/// One frame of a dump.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct DumpFrame {
    pub timestep: u64,
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub periodic: [bool; 3],
    /// Whether `ITEM: BOX BOUNDS` named the boundary flags (older dumps give none, and every
    /// axis is then read as bounded; see [`flagless_note`]).
    pub box_flags: bool,
    pub ids: Vec<u64>,
    /// Atom types (1 when the dump has no `type` column).
    pub types: Vec<u32>,
    pub positions: Vec<[f64; 3]>,
    pub radii: Vec<f64>,
    pub velocities: Option<Vec<[f64; 3]>>,
    pub omegas: Option<Vec<[f64; 3]>>,
    pub forces: Option<Vec<[f64; 3]>>,
}

impl DumpFrame {
    /// Type of atom `k` (1 when the dump has no `type` column).
    pub fn type_of(&self, k: usize) -> u32 {
        self.types.get(k).copied().unwrap_or(1)
    }

    /// The frame's box as the engine's domain.
    pub fn domain(&self) -> crate::dem::Domain {
        crate::dem::Domain {
            lo: glam::DVec3::from_array(self.lo),
            hi: glam::DVec3::from_array(self.hi),
            periodic: self.periodic,
        }
    }
}

/// A dump parsing error: file, 1-based line number (0 when not tied to a
/// line, e.g. I/O errors) and reason.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DumpError {
    pub file: String,
    pub line: usize,
    pub reason: String,
}

impl fmt::Display for DumpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line > 0 {
            write!(f, "{}:{}: {}", self.file, self.line, self.reason)
        } else {
            write!(f, "{}: {}", self.file, self.reason)
        }
    }
}

impl std::error::Error for DumpError {}

/// A line for the command to print when frames of `file` gave no boundary flags, so that every
/// axis was read as bounded; `None` when every frame named its flags.
pub fn flagless_note(file: &Path, frames: &[DumpFrame]) -> Option<String> {
    let flagless: Vec<&DumpFrame> = frames.iter().filter(|f| !f.box_flags).collect();
    let first = flagless.first()?;
    Some(format!(
        "{}: `ITEM: BOX BOUNDS` names no boundary flags in {} of {} frames (the first at timestep {}); their axes are read as bounded (not periodic)",
        file.display(),
        flagless.len(),
        frames.len(),
        first.timestep
    ))
}

/// Whether the file is a LAMMPS text dump (starts with `ITEM:`).
pub fn is_dump(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 64];
    let Ok(mut f) = std::fs::File::open(path) else {
        return false;
    };
    let n = f.read(&mut head).unwrap_or(0);
    String::from_utf8_lossy(&head[..n])
        .trim_start()
        .starts_with("ITEM:")
}

/// Read all frames of a text dump file.
pub fn read_dump(path: impl AsRef<Path>) -> Result<Vec<DumpFrame>, DumpError> {
    read(path.as_ref(), true)
}

/// [`read_dump`] without angular velocities and forces: their columns are skipped unread
/// (`omegas` and `forces` stay `None`), which saves most of the parsing for commands that
/// need only positions, radii, types and velocities.
pub fn read_dump_without_spins_forces(path: impl AsRef<Path>) -> Result<Vec<DumpFrame>, DumpError> {
    read(path.as_ref(), false)
}

fn read(path: &Path, spins_forces: bool) -> Result<Vec<DumpFrame>, DumpError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| DumpError {
        file: name.clone(),
        line: 0,
        reason: e.to_string(),
    })?;
    parse(&name, &bytes, spins_forces)
}

/// Parse dump text (`name` is used in error messages).
pub fn parse_dump(name: &str, bytes: &[u8]) -> Result<Vec<DumpFrame>, DumpError> {
    parse(name, bytes, true)
}

fn parse(name: &str, bytes: &[u8], spins_forces: bool) -> Result<Vec<DumpFrame>, DumpError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1;
        DumpError {
            file: name.to_string(),
            line,
            reason: "invalid UTF-8".to_string(),
        }
    })?;
    if rayon::current_num_threads() == 1 {
        return parse_lines(name, text, spins_forces);
    }
    let bounds = frame_bounds(text);
    if bounds.len() <= 2 {
        return parse_lines(name, text, spins_forces);
    }
    // Frames are parsed in parallel, each stretch from one `ITEM: TIMESTEP` line to the next.
    // If any stretch fails (its line numbers count from its own start), the whole file is
    // parsed again in one pass, so that the error is the one a sequential reading meets first.
    let parts: Result<Vec<Vec<DumpFrame>>, DumpError> = bounds
        .par_windows(2)
        .map(|w| parse_lines(name, &text[w[0]..w[1]], spins_forces))
        .collect();
    match parts {
        Ok(parts) => Ok(parts.into_iter().flatten().collect()),
        Err(_) => parse_lines(name, text, spins_forces),
    }
}

/// Parses `text` from start to end, one line after another.
fn parse_lines(name: &str, text: &str, spins_forces: bool) -> Result<Vec<DumpFrame>, DumpError> {
    let mut p = Parser {
        name,
        lines: text.lines().enumerate().peekable(),
        last_line: 0,
        spins_forces,
    };
    let mut frames = Vec::new();
    while p.skip_blank() {
        frames.push(p.frame()?);
    }
    Ok(frames)
}

/// Whether the parser reads `line` as the header `ITEM: want` (e.g. `BOX BOUNDS`), whatever
/// follows it on the line.
pub(crate) fn is_item_header(line: &str, want: &str) -> bool {
    item_rest(line.trim(), want).is_some()
}

/// What follows `ITEM: want` on the trimmed line `l`, trimmed, if `l` is that header.
pub(super) fn item_rest<'a>(l: &'a str, want: &str) -> Option<&'a str> {
    l.strip_prefix("ITEM:")
        .map(str::trim_start)
        .and_then(|r| r.strip_prefix(want))
        .map(str::trim)
}

struct Parser<'a, I: Iterator<Item = (usize, &'a str)>> {
    name: &'a str,
    lines: std::iter::Peekable<I>,
    last_line: usize,
    /// whether angular velocities and forces are read (else their columns are skipped)
    spins_forces: bool,
}

#[derive(Clone, Copy)]
enum Col {
    Id,
    Type,
    X(usize),
    Radius,
    Diameter,
    V(usize),
    Omega(usize),
    F(usize),
    /// A column named again: its value must equal that of the column at this position.
    Again(usize),
    Ignore,
}

impl<'a, I: Iterator<Item = (usize, &'a str)>> Parser<'a, I> {
    fn err(&self, line: usize, reason: impl Into<String>) -> DumpError {
        DumpError {
            file: self.name.to_string(),
            line,
            reason: reason.into(),
        }
    }

    /// Skip blank lines; false at end of input.
    fn skip_blank(&mut self) -> bool {
        while let Some((_, l)) = self.lines.peek() {
            if l.trim().is_empty() {
                self.lines.next();
            } else {
                return true;
            }
        }
        false
    }

    /// Next line (1-based number, trimmed text).
    fn next(&mut self, what: &str) -> Result<(usize, &'a str), DumpError> {
        match self.lines.next() {
            Some((k, l)) => {
                self.last_line = k + 1;
                Ok((k + 1, l.trim()))
            }
            None => Err(self.err(
                self.last_line + 1,
                format!("unexpected end of file, expected {what}"),
            )),
        }
    }

    fn item(&mut self, want: &str) -> Result<(usize, &'a str), DumpError> {
        let (ln, l) = self.next(&format!("'ITEM: {want}'"))?;
        match item_rest(l, want) {
            Some(r) => Ok((ln, r)),
            None => Err(self.err(ln, format!("expected 'ITEM: {want}', found '{}'", short(l)))),
        }
    }

    fn frame(&mut self) -> Result<DumpFrame, DumpError> {
        let mut f = DumpFrame::default();
        // `dump_modify units yes` / `time yes` put these before the timestep; read past them
        while let Some(&(_, l)) = self.lines.peek()
            && is_optional_block(l.trim())
        {
            let (_, header) = self.next("an item")?;
            let (ln, value) = self.next(&format!("the value of '{header}'"))?;
            if header.ends_with("TIME") && parse_f64(value).is_none() {
                return Err(self.err(ln, format!("cannot parse time '{}'", short(value))));
            }
        }
        self.item("TIMESTEP")?;
        let (ln, l) = self.next("the timestep")?;
        f.timestep = parse_num::<u64>(l)
            .ok_or_else(|| self.err(ln, format!("cannot parse timestep '{}'", short(l))))?;
        self.item("NUMBER OF ATOMS")?;
        let (ln, l) = self.next("the number of atoms")?;
        let n = parse_num::<u64>(l)
            .ok_or_else(|| self.err(ln, format!("cannot parse number of atoms '{}'", short(l))))?;
        let n = usize::try_from(n)
            .ok()
            .filter(|&n| n <= 1 << 40)
            .ok_or_else(|| self.err(ln, format!("number of atoms {n} is too large")))?;
        let (ln, flags) = self.item("BOX BOUNDS")?;
        let flags: Vec<&str> = flags.split_whitespace().collect();
        f.box_flags = !flags.is_empty();
        // restricted (`xy xz yz`) and general (`abc origin`) triclinic headers
        if flags
            .iter()
            .any(|w| matches!(*w, "xy" | "xz" | "yz" | "abc" | "origin"))
        {
            return Err(self.err(ln, "triclinic boxes are not supported"));
        }
        if f.box_flags && flags.len() != 3 {
            return Err(self.err(
                ln,
                format!(
                    "expected 3 box flags (one an axis) or none, found {}",
                    flags.len()
                ),
            ));
        }
        for a in 0..3 {
            f.periodic[a] = flags
                .get(a)
                .is_some_and(|w| !w.is_empty() && w.bytes().all(|c| c == b'p'));
            // LAMMPS writes p (periodic at both ends) or two of f, s, m (bounded)
            if let Some(w) = flags
                .get(a)
                .filter(|w| !(f.periodic[a] || w.bytes().all(|c| matches!(c, b'f' | b's' | b'm'))))
            {
                return Err(self.err(
                    ln,
                    format!(
                        "box flag '{}' of {} is neither periodic (pp) nor bounded (f, s, m at each end)",
                        short(w),
                        ["x", "y", "z"][a]
                    ),
                ));
            }
        }
        for a in 0..3 {
            let (ln, l) = self.next("box bounds")?;
            let w: Vec<&str> = l.split_whitespace().collect();
            if w.len() == 3 {
                return Err(self.err(ln, "triclinic boxes are not supported"));
            }
            if w.len() != 2 {
                return Err(self.err(
                    ln,
                    format!("expected 2 box bounds, found {} values", w.len()),
                ));
            }
            for (k, s) in w.iter().enumerate() {
                let v = parse_f64(s).ok_or_else(|| {
                    self.err(ln, format!("cannot parse box bound '{}'", short(s)))
                })?;
                if k == 0 {
                    f.lo[a] = v;
                } else {
                    f.hi[a] = v;
                }
            }
        }
        let (ln, cols) = self.item("ATOMS")?;
        let names: Vec<&str> = cols.split_whitespace().collect();
        let mut map = Vec::with_capacity(names.len());
        let mut seen = [false; 16];
        for (at, name) in names.iter().enumerate() {
            let c = match *name {
                "id" => Col::Id,
                "type" => Col::Type,
                "x" => Col::X(0),
                "y" => Col::X(1),
                "z" => Col::X(2),
                "radius" => Col::Radius,
                "diameter" => Col::Diameter,
                "vx" => Col::V(0),
                "vy" => Col::V(1),
                "vz" => Col::V(2),
                "omegax" => Col::Omega(0),
                "omegay" => Col::Omega(1),
                "omegaz" => Col::Omega(2),
                "fx" => Col::F(0),
                "fy" => Col::F(1),
                "fz" => Col::F(2),
                _ => Col::Ignore,
            };
            let slot = match c {
                Col::Id => Some(0),
                Col::Type => Some(1),
                Col::X(a) => Some(2 + a),
                Col::Radius | Col::Diameter => Some(5),
                Col::V(a) => Some(6 + a),
                Col::Omega(a) => Some(9 + a),
                Col::F(a) => Some(12 + a),
                Col::Again(_) | Col::Ignore => None,
            };
            if let Some(s) = slot {
                if seen[s] {
                    let Some(first) = names[..at].iter().position(|n| n == name) else {
                        return Err(self.err(ln, format!("duplicate column '{name}'")));
                    };
                    map.push(Col::Again(first));
                    continue;
                }
                seen[s] = true;
            }
            map.push(c);
        }
        for (s, what) in [(0, "id"), (2, "x"), (3, "y"), (4, "z"), (5, "radius")] {
            if !seen[s] {
                return Err(self.err(ln, format!("missing column '{what}'")));
            }
        }
        let group = |k: usize| -> Result<bool, DumpError> {
            let c = (seen[k], seen[k + 1], seen[k + 2]);
            match c {
                (true, true, true) => Ok(true),
                (false, false, false) => Ok(false),
                _ => Err(DumpError {
                    file: self.name.to_string(),
                    line: ln,
                    reason: "incomplete vector columns (need all three components)".into(),
                }),
            }
        };
        let (has_v, mut has_w, mut has_f) = (group(6)?, group(9)?, group(12)?);
        if !self.spins_forces {
            (has_w, has_f) = (false, false);
            for c in &mut map {
                if matches!(c, Col::Omega(_) | Col::F(_)) {
                    *c = Col::Ignore;
                }
            }
            // a repeat of a column left unread is left unchecked
            for k in 0..map.len() {
                if let Col::Again(first) = map[k]
                    && matches!(map[first], Col::Ignore)
                {
                    map[k] = Col::Ignore;
                }
            }
        }
        let cap = n.min(1 << 20);
        f.ids.reserve(cap);
        f.types.reserve(cap);
        f.positions.reserve(cap);
        f.radii.reserve(cap);
        let mut v = has_v.then(|| Vec::with_capacity(cap));
        let mut w = has_w.then(|| Vec::with_capacity(cap));
        let mut fo = has_f.then(|| Vec::with_capacity(cap));
        // atom lines are consecutive: atom k stands on line first_line + k
        let mut first_line = 0;
        // a column named again (LIGGGHTS's tutorials write `id type type`) is checked, not read
        let repeats = map.iter().any(|c| matches!(c, Col::Again(_)));
        let mut line_toks: Vec<&str> = Vec::with_capacity(if repeats { map.len() } else { 0 });
        for k in 0..n {
            let (ln, l) = match self.lines.next() {
                Some((k0, l)) if !l.trim_start().starts_with("ITEM:") => {
                    self.last_line = k0 + 1;
                    (k0 + 1, l)
                }
                other => {
                    let at = other.map_or(self.last_line + 1, |(k0, _)| k0 + 1);
                    return Err(self.err(
                        at,
                        format!("number of atoms says {n} but {k} lines followed"),
                    ));
                }
            };
            let mut id = 0u64;
            let mut ty = 1u32;
            let mut x = [0.0; 3];
            let mut r = 0.0;
            let mut vv = [0.0; 3];
            let mut ww = [0.0; 3];
            let mut ff = [0.0; 3];
            let mut toks = l.split_ascii_whitespace();
            // the line's tokens so far, kept only where a column is named again
            line_toks.clear();
            for c in &map {
                let Some(tok) = toks.next() else {
                    return Err(self.err(ln, columns_found(map.len(), l)));
                };
                if repeats {
                    line_toks.push(tok);
                }
                let bad =
                    |what: &str| self.err(ln, format!("cannot parse {what} '{}'", short(tok)));
                match *c {
                    Col::Id => id = parse_num(tok).ok_or_else(|| bad("id"))?,
                    Col::Type => ty = parse_num(tok).ok_or_else(|| bad("type"))?,
                    Col::X(a) => x[a] = parse_f64(tok).ok_or_else(|| bad("coordinate"))?,
                    Col::Radius => r = parse_f64(tok).ok_or_else(|| bad("radius"))?,
                    Col::Diameter => r = 0.5 * parse_f64(tok).ok_or_else(|| bad("diameter"))?,
                    Col::V(a) => vv[a] = parse_f64(tok).ok_or_else(|| bad("velocity"))?,
                    Col::Omega(a) => ww[a] = parse_f64(tok).ok_or_else(|| bad("omega"))?,
                    Col::F(a) => ff[a] = parse_f64(tok).ok_or_else(|| bad("force"))?,
                    Col::Again(first) => same_value(line_toks[first], tok)
                        .then_some(())
                        .ok_or_else(|| {
                            self.err(
                                ln,
                                format!(
                                    "column '{}' is given twice and its values differ ('{}' and '{}')",
                                    names[first],
                                    short(line_toks[first]),
                                    short(tok)
                                ),
                            )
                        })?,
                    Col::Ignore => {}
                }
            }
            if toks.next().is_some() {
                return Err(self.err(ln, columns_found(map.len(), l)));
            }

            if k == 0 {
                first_line = ln;
            }
            f.ids.push(id);
            f.types.push(ty);
            f.positions.push(x);
            f.radii.push(r);
            if let Some(v) = &mut v {
                v.push(vv);
            }
            if let Some(w) = &mut w {
                w.push(ww);
            }
            if let Some(fo) = &mut fo {
                fo.push(ff);
            }
        }
        f.velocities = v;
        f.omegas = w;
        f.forces = fo;
        if let Some((first, again)) = repeated_id(&f.ids) {
            return Err(self.err(
                first_line + again,
                format!(
                    "atom id {} again (first on line {}){}",
                    f.ids[again],
                    first_line + first,
                    if f.ids[again] == 0 {
                        ": each atom needs its own id, and a run with `atom_modify id no` writes 0 for all"
                    } else {
                        ""
                    }
                ),
            ));
        }
        Ok(f)
    }
}

/// Whether two tokens of a column named twice give the same value: the same text, or numbers
/// that compare equal (`2` and `2.0`).
fn same_value(a: &str, b: &str) -> bool {
    a == b || matches!((parse_f64(a), parse_f64(b)), (Some(x), Some(y)) if x == y)
}

fn columns_found(want: usize, line: &str) -> String {
    let total = line.split_ascii_whitespace().count();
    format!("expected {want} columns, found {total}")
}

fn short(s: &str) -> String {
    if s.chars().count() > 40 {
        let t: String = s.chars().take(40).collect();
        format!("{t}…")
    } else {
        s.to_string()
    }
}

fn parse_num<T: std::str::FromStr>(s: &str) -> Option<T> {
    s.trim().parse().ok()
}

/// The first repeated id in file order, as (index of its first occurrence, index of the
/// repeat); `None` when every id is distinct. Ids in ascending order (LAMMPS's `dump_modify
/// sort id`) take one pass.
fn repeated_id(ids: &[u64]) -> Option<(usize, usize)> {
    if ids.windows(2).all(|w| w[0] < w[1]) {
        return None;
    }
    let mut order: Vec<usize> = (0..ids.len()).collect();
    order.sort_unstable_by_key(|&k| (ids[k], k));
    order
        .windows(2)
        .filter(|w| ids[w[0]] == ids[w[1]])
        .map(|w| (w[0], w[1]))
        .min_by_key(|&(_, again)| again)
}

fn parse_f64(s: &str) -> Option<f64> {
    s.trim().parse().ok()
}

mod bounds;
mod write;

use bounds::frame_bounds;
use bounds::is_optional_block;
#[cfg(test)]
use bounds::is_timestep_header;
pub use write::write_dump;

#[cfg(test)]
mod tests;
