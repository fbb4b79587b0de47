//! The report's CSV tables: the snapshots' time series, the last snapshot grain by grain, the
//! profiles, the LFFS bins and correlations, the force networks, g(r), the coordination
//! distribution and the claims.

use super::{DYNAMIC_FIELDS, Report};
use crate::analysis::claims::Verdict;
use crate::analysis::grain::GrainFields;
use crate::analysis::network::NetworkStats;
use crate::analysis::series::ROW_HEADER;
use crate::io::{Csv, atomic_write};
use crate::snapshot::Snapshot;
use std::path::{Path, PathBuf};

/// Writes every table; `put` names each file (and lists it).
pub(super) fn write_all(
    r: &Report,
    last: &Snapshot,
    last_fields: &GrainFields,
    bulks: &[Vec<usize>],
    put: &mut impl FnMut(&str) -> PathBuf,
) -> anyhow::Result<()> {
    let mut csv = Csv::new(&ROW_HEADER);
    for (row, b) in r.rows.iter().zip(bulks) {
        csv.row(&row.values(b.len()));
    }
    csv.write(&put("snapshot_series.csv"))?;
    let last_bulk = bulks.last().map_or(&[][..], |b| b.as_slice());
    grains_table(last, last_fields, last_bulk).write(&put("grains_last.csv"))?;
    profile_table(r).write(&put("profiles.csv"))?;
    lffs_bin_table(r).write(&put("lffs_bins.csv"))?;
    correlation_tables(r, put)?;
    network_table(r, put)?;
    let mut csv = Csv::new(&["r_over_d", "g"]);
    for (x, y) in r.gr.r.iter().zip(&r.gr.g) {
        csv.row(&[*x, *y]);
    }
    csv.write(&put("gr.csv"))?;
    let mut csv = Csv::new(&["coordination", "share"]);
    for (z, p) in r.coordination.iter().enumerate() {
        csv.row(&[z as f64, *p]);
    }
    csv.write(&put("coordination_distribution.csv"))?;
    let rows: Vec<Vec<String>> = r
        .claims
        .iter()
        .map(|c| {
            vec![
                c.id.to_string(),
                verdict_code(c.verdict).to_string(),
                format!("\"{}\"", c.measured.replace('"', "'")),
            ]
        })
        .collect();
    write_table(&put("claims.csv"), &["claim", "verdict", "measured"], &rows)?;
    Ok(())
}

/// A CSV with text cells, written atomically.
fn write_table(path: &Path, header: &[&str], rows: &[Vec<String>]) -> std::io::Result<()> {
    let mut t = header.join(",") + "\n";
    for r in rows {
        t.push_str(&r.join(","));
        t.push('\n');
    }
    atomic_write(path, t.as_bytes())
}

fn verdict_code(v: Verdict) -> &'static str {
    match v {
        Verdict::Holds => "holds",
        Verdict::DoesNotHold => "does_not_hold",
        Verdict::Inconclusive => "inconclusive",
    }
}

/// The last snapshot's flowing grains, one row each, `bulk` marking those of `bulk`.
#[allow(clippy::needless_range_loop)]
fn grains_table(last: &Snapshot, g: &GrainFields, bulk: &[usize]) -> Csv {
    let d = g.slab.map_or(1.0, |s| s.d_mean);
    let mut csv = Csv::new(&[
        "id",
        "x_m",
        "y_m",
        "z_over_d",
        "vx",
        "vy",
        "vz",
        "wx",
        "wy",
        "wz",
        "lffs",
        "n3",
        "n4",
        "n5",
        "n6",
        "n7",
        "n8",
        "n9",
        "n10plus",
        "phi_local",
        "coordination",
        "dek_J",
        "elastic_J",
        "shear_rate_per_s",
        "bulk",
    ]);
    let mut is_bulk = vec![false; g.len()];
    for &k in bulk {
        is_bulk[k] = true;
    }
    for k in 0..g.len() {
        let mut v = vec![
            last.ids[k] as f64,
            last.pos[k].x,
            last.pos[k].y,
            g.z[k] / d,
            g.vel[k].x,
            g.vel[k].y,
            g.vel[k].z,
            g.omega[k].x,
            g.omega[k].y,
            g.omega[k].z,
            g.lffs[k],
        ];
        v.extend(g.voronoi[k].iter().map(|&n| n as f64));
        v.extend([
            g.phi[k],
            g.coordination[k] as f64,
            g.dek[k],
            g.elastic[k],
            g.shear_rate[k],
            is_bulk[k] as u8 as f64,
        ]);
        csv.row(&v);
    }
    csv
}

/// Mean and sd of every profile field per z bin.
fn profile_table(r: &Report) -> Csv {
    let mut header = vec!["z_over_d".to_string(), "grains".to_string()];
    for (f, _) in &r.profile.fields {
        header.push(format!("{}_mean", f.key));
        header.push(format!("{}_sd", f.key));
    }
    let hdr: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
    let mut csv = Csv::new(&hdr);
    for b in 0..r.profile.z.len() {
        let mut v = vec![r.profile.z[b], r.profile.count[b] as f64];
        for (_, m) in &r.profile.fields {
            v.push(m[b].mean);
            v.push(m[b].sd);
        }
        csv.row(&v);
    }
    csv
}

/// Mean and s.e. of the LFFS and the dynamic fields per LFFS quantile bin.
fn lffs_bin_table(r: &Report) -> Csv {
    let mut header = vec![
        "bin".to_string(),
        "grains".to_string(),
        "lffs_mean".to_string(),
        "lffs_sem".to_string(),
    ];
    for f in DYNAMIC_FIELDS {
        header.push(format!("{}_mean", f.key));
        header.push(format!("{}_sem", f.key));
    }
    let hdr: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
    let mut csv = Csv::new(&hdr);
    for (k, b) in r.lffs_bins.iter().enumerate() {
        let mut v = vec![k as f64, b.lffs.n as f64, b.lffs.mean, b.lffs.sem];
        for (_, m) in &b.fields {
            v.push(m.mean);
            v.push(m.sem);
        }
        csv.row(&v);
    }
    csv
}

/// `lffs_correlations.csv` (grain and profile correlations with their verdicts) and
/// `profile_correlations.csv`.
fn correlation_tables(r: &Report, put: &mut impl FnMut(&str) -> PathBuf) -> anyhow::Result<()> {
    let rows: Vec<Vec<String>> = r
        .correlations
        .iter()
        .map(|c| {
            vec![
                c.field.key.to_string(),
                c.n_grains.to_string(),
                c.spearman.to_string(),
                c.pearson.to_string(),
                c.grain_threshold.to_string(),
                c.n_bins.to_string(),
                c.profile_pearson.to_string(),
                c.profile_threshold.to_string(),
                verdict_code(c.verdict).to_string(),
            ]
        })
        .collect();
    write_table(
        &put("lffs_correlations.csv"),
        &[
            "field",
            "grains",
            "spearman",
            "pearson",
            "grain_threshold",
            "profile_bins",
            "profile_pearson",
            "profile_threshold",
            "verdict",
        ],
        &rows,
    )?;
    let rows: Vec<Vec<String>> = r
        .profile_correlations
        .iter()
        .map(|(f, p)| vec![f.key.to_string(), p.to_string()])
        .collect();
    write_table(
        &put("profile_correlations.csv"),
        &["field", "pearson_with_lffs_profile"],
        &rows,
    )?;
    Ok(())
}

/// One row of `force_networks.csv`.
fn network_row(tag: String, strain: f64, name: &str, s: &NetworkStats, thr: f64) -> Vec<String> {
    vec![
        tag,
        strain.to_string(),
        name.to_string(),
        thr.to_string(),
        s.count.to_string(),
        s.count_share.to_string(),
        s.mean_force.to_string(),
        s.force_share.to_string(),
        s.shear.to_string(),
        s.shear_share.to_string(),
        s.pressure.to_string(),
        s.pressure_share.to_string(),
        s.anisotropy.to_string(),
        s.dissipation.to_string(),
        s.dissipation_share.to_string(),
    ]
}

/// All, strong and weak networks of every snapshot, then their steady means.
fn network_table(r: &Report, put: &mut impl FnMut(&str) -> PathBuf) -> anyhow::Result<()> {
    let mut rows = Vec::new();
    for (n, row) in r.networks.iter().zip(&r.rows) {
        for (name, s) in [("all", &n.all), ("strong", &n.strong), ("weak", &n.weak)] {
            rows.push(network_row(
                row.step.to_string(),
                row.strain,
                name,
                s,
                n.threshold,
            ));
        }
    }
    let steady = &r.steady_networks;
    for (name, s) in [
        ("all", &steady.all),
        ("strong", &steady.strong),
        ("weak", &steady.weak),
    ] {
        rows.push(network_row(
            "steady_mean".into(),
            f64::NAN,
            name,
            s,
            steady.threshold,
        ));
    }
    write_table(
        &put("force_networks.csv"),
        &[
            "step",
            "strain",
            "network",
            "threshold_N",
            "contacts",
            "count_share",
            "mean_force_N",
            "force_share",
            "shear_stress_yz_Pa",
            "shear_share",
            "pressure_Pa",
            "pressure_share",
            "fabric_anisotropy",
            "dissipation_W_estimate",
            "dissipation_share",
        ],
        &rows,
    )?;
    Ok(())
}
