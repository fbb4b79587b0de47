//! The energy series (`energy.csv`): the energy ledger's totals with the kinetic and elastic
//! energy at the same steps, one schema for writer and reader, and the balance over an
//! interval (SPEC §7): W_plates + S = D + ΔE_kin + ΔE_el, residual (W + S − D − ΔE) / W.

use crate::dem::World;
use crate::dem::validation::contact_energy;
use crate::io::Csv;
use crate::io::table::{self, TableError};
use crate::observe::StageKind;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One row of `energy.csv`. Work and dissipation are totals since `since_step` (the ledger's
/// start: a resumed run starts a new one), energies are the state's at `step`; all in J.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct EnergyRow {
    pub step: u64,
    pub time: f64,
    pub stage: StageKind,
    pub strain: f64,
    pub since_step: u64,
    pub plate_work: f64,
    pub normal_damping_strong: f64,
    pub normal_damping_weak: f64,
    pub tangential_damping_strong: f64,
    pub tangential_damping_weak: f64,
    pub sliding_strong: f64,
    pub sliding_weak: f64,
    pub planes: f64,
    pub stiffening: f64,
    pub kinetic: f64,
    pub elastic: f64,
}

impl EnergyRow {
    /// The row of `world` now (`None` while its ledger is off).
    pub fn of(world: &World, stage: StageKind, strain: f64) -> Option<EnergyRow> {
        let l = world.energy_ledger()?;
        Some(EnergyRow {
            step: world.step,
            time: world.time,
            stage,
            strain,
            since_step: l.since_step,
            plate_work: l.plate_work,
            normal_damping_strong: l.normal.strong,
            normal_damping_weak: l.normal.weak,
            tangential_damping_strong: l.tangential.strong,
            tangential_damping_weak: l.tangential.weak,
            sliding_strong: l.sliding.strong,
            sliding_weak: l.sliding.weak,
            planes: l.planes,
            stiffening: l.stiffening,
            kinetic: world.kinetic_energy(),
            elastic: contact_energy(world),
        })
    }

    /// Dissipated by each mechanism, both networks together.
    pub fn normal_damping(&self) -> f64 {
        self.normal_damping_strong + self.normal_damping_weak
    }

    pub fn tangential_damping(&self) -> f64 {
        self.tangential_damping_strong + self.tangential_damping_weak
    }

    pub fn sliding(&self) -> f64 {
        self.sliding_strong + self.sliding_weak
    }

    /// Dissipated by the strong network, by the weak one.
    pub fn strong(&self) -> f64 {
        self.normal_damping_strong + self.tangential_damping_strong + self.sliding_strong
    }

    pub fn weak(&self) -> f64 {
        self.normal_damping_weak + self.tangential_damping_weak + self.sliding_weak
    }

    pub fn dissipation(&self) -> f64 {
        self.strong() + self.weak() + self.planes
    }
}

/// `rows` as `energy.csv` holds them.
pub fn energy_csv(rows: &[EnergyRow]) -> Csv {
    // Cannot fail: every field is a number.
    table::to_csv(rows).expect("an energy row holds numbers only")
}

/// Reads an `energy.csv` (columns by header name).
pub fn read_energy(path: &Path) -> Result<Vec<EnergyRow>, TableError> {
    table::read_csv(path)
}

/// The energy balance between two rows of one ledger.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Balance {
    pub from_step: u64,
    pub to_step: u64,
    pub strain: (f64, f64),
    /// Plate work W, J.
    pub work: f64,
    /// Dissipation D: total, by the strong and the weak network, by mechanism, J.
    pub dissipation: f64,
    pub strong: f64,
    pub weak: f64,
    pub normal_damping: f64,
    pub tangential_damping: f64,
    pub sliding: f64,
    pub planes: f64,
    /// The springs' stiffening S, J.
    pub stiffening: f64,
    /// ΔE_kin and ΔE_el, J.
    pub d_kinetic: f64,
    pub d_elastic: f64,
    /// (W + S − D − ΔE) / W.
    pub residual: f64,
}

/// The balance from row `a` to row `b`, or `None` when they belong to different ledgers (a
/// resume in between) or `b` is not later.
pub fn balance(a: &EnergyRow, b: &EnergyRow) -> Option<Balance> {
    if a.since_step != b.since_step || b.step <= a.step {
        return None;
    }
    let work = b.plate_work - a.plate_work;
    let dissipation = b.dissipation() - a.dissipation();
    let stiffening = b.stiffening - a.stiffening;
    let d_kinetic = b.kinetic - a.kinetic;
    let d_elastic = b.elastic - a.elastic;
    Some(Balance {
        from_step: a.step,
        to_step: b.step,
        strain: (a.strain, b.strain),
        work,
        dissipation,
        strong: b.strong() - a.strong(),
        weak: b.weak() - a.weak(),
        normal_damping: b.normal_damping() - a.normal_damping(),
        tangential_damping: b.tangential_damping() - a.tangential_damping(),
        sliding: b.sliding() - a.sliding(),
        planes: b.planes - a.planes,
        stiffening,
        d_kinetic,
        d_elastic,
        residual: (work + stiffening - dissipation - d_kinetic - d_elastic) / work,
    })
}

/// The longest stretch of rows of one ledger that lie at strain ≥ `from_strain` in `stage`
/// (e.g. steady shear): its first and last row.
pub fn stretch(rows: &[EnergyRow], stage: StageKind, from_strain: f64) -> Option<(usize, usize)> {
    let mut best: Option<(usize, usize)> = None;
    let mut start: Option<usize> = None;
    for (k, r) in rows.iter().enumerate() {
        let inside = r.stage == stage && r.strain >= from_strain;
        let joins = start.is_some_and(|s| rows[s].since_step == r.since_step);
        match (inside, joins) {
            (true, true) => {}
            (true, false) => start = Some(k),
            (false, _) => start = None,
        }
        if let Some(s) = start
            && best.is_none_or(|(a, b)| k - s > b - a)
        {
            best = Some((s, k));
        }
    }
    best.filter(|(a, b)| b > a)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: u64, since: u64, work: f64, lost: f64, kinetic: f64) -> EnergyRow {
        EnergyRow {
            step,
            since_step: since,
            stage: StageKind::Shear,
            strain: step as f64 * 1e-3,
            plate_work: work,
            sliding_weak: 0.75 * lost,
            normal_damping_strong: 0.25 * lost,
            kinetic,
            ..EnergyRow::default()
        }
    }

    #[test]
    fn a_closed_balance_has_no_residual_and_a_leak_shows() {
        let a = row(100, 0, 1.0, 0.5, 0.1);
        let b = row(200, 0, 3.0, 2.4, 0.2);
        let bal = balance(&a, &b).unwrap();
        assert!((bal.work - 2.0).abs() < 1e-12 && (bal.dissipation - 1.9).abs() < 1e-12);
        assert!(bal.residual.abs() < 1e-12, "{bal:?}");
        assert!((bal.weak / bal.dissipation - 0.75).abs() < 1e-12);
        // 10 % of the work unaccounted for.
        let leak = row(200, 0, 3.2, 2.4, 0.2);
        assert!((balance(&a, &leak).unwrap().residual - 0.2 / 2.2).abs() < 1e-12);
        // Across a resume the totals do not compare.
        assert!(balance(&a, &row(200, 150, 3.0, 2.4, 0.2)).is_none());
    }

    #[test]
    fn the_stretch_stays_in_one_ledger_and_the_stage() {
        let mut rows: Vec<EnergyRow> = (0..10).map(|k| row(100 * k, 0, 0.0, 0.0, 0.0)).collect();
        rows[0].stage = StageKind::Compaction;
        for r in &mut rows[6..] {
            r.since_step = 550; // resumed
        }
        assert_eq!(stretch(&rows, StageKind::Shear, 0.0), Some((1, 5)));
        assert_eq!(stretch(&rows, StageKind::Shear, 0.75), Some((8, 9)));
    }

    #[test]
    fn energy_csv_reads_back() {
        let rows = vec![row(100, 0, 1.5, 0.25, 1e-3), row(200, 0, 2.5, 1.25, 2e-3)];
        let dir = std::env::temp_dir().join(format!("fivefold-energy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("energy.csv");
        energy_csv(&rows).write(&path).unwrap();
        assert_eq!(read_energy(&path).unwrap(), rows);
        std::fs::remove_dir_all(&dir).ok();
    }
}
