//! [`analyze`]: everything from a sequence of snapshots, written into one folder; and
//! [`cmd_analyze`], the command behind `fivefold analyze`.

use super::AnalysisOptions;
use super::claims::{self, Claim, FieldCorrelation, Verdict};
use super::grain::{FieldOptions, GrainFields, grain_fields};
use super::network::{NetworkStats, Networks, networks};
use super::plot::{self, Curve, Panel};
use super::profile::{self, FieldDef, PROFILE_FIELDS, Profile, profiles};
use super::referee::{Referee, referee};
use super::series::{ROW_HEADER, SnapshotRow, StrainSource, row_of, snapshot_strains};
use super::stats::{Moments, moments, pearson, quantile_bins};
use super::structure::{PairDistribution, coordination_distribution, pair_distribution};
use crate::io::{Csv, atomic_write};
use crate::run::{SeriesRow, steady_state};
use crate::snapshot::Snapshot;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Conditional means of the dynamic fields in one LFFS quantile bin.
#[derive(Clone, Debug)]
pub struct LffsBin {
    pub lffs: Moments,
    pub fields: Vec<(FieldDef, Moments)>,
}

/// The fields the LFFS ↔ dynamics claim speaks of.
pub const DYNAMIC_FIELDS: [FieldDef; 4] = [
    profile::SHEAR_RATE,
    profile::SPIN,
    profile::DEK,
    profile::ELASTIC,
];

/// What [`analyze`] found (everything it wrote, in memory).
#[derive(Clone, Debug)]
pub struct Report {
    pub claims: Vec<Claim>,
    pub rows: Vec<SnapshotRow>,
    pub strain_source: StrainSource,
    /// Indices of the steady snapshots and how they were chosen.
    pub steady: Vec<usize>,
    pub steady_reason: String,
    pub profile: Profile,
    pub lffs_bins: Vec<LffsBin>,
    pub correlations: Vec<FieldCorrelation>,
    /// Pearson correlation of each profile field's bulk z-profile with the LFFS profile.
    pub profile_correlations: Vec<(FieldDef, f64)>,
    /// Per snapshot.
    pub networks: Vec<Networks>,
    /// Mean over the steady snapshots.
    pub steady_networks: Networks,
    pub gr: PairDistribution,
    pub coordination: Vec<f64>,
    /// Claims 2 (both readings) and 3 (regions) as a referee tests them, and the history.
    pub referee: Referee,
    pub files: Vec<PathBuf>,
}

impl Report {
    pub fn claim(&self, id: &str) -> Option<&Claim> {
        self.claims.iter().find(|c| c.id == id)
    }
}

fn bulk_of(g: &GrainFields, exclusion: f64) -> Vec<usize> {
    let Some(slab) = g.slab else {
        return vec![];
    };
    let (lo, hi) = (
        exclusion * slab.d_mean,
        slab.height() - exclusion * slab.d_mean,
    );
    let b: Vec<usize> = (0..g.len())
        .filter(|&k| g.z[k] >= lo && g.z[k] <= hi && g.lffs[k].is_finite())
        .collect();
    if b.is_empty() {
        (0..g.len()).filter(|&k| g.lffs[k].is_finite()).collect()
    } else {
        b
    }
}

fn mean_stats(v: &[&NetworkStats]) -> NetworkStats {
    let n = v.len().max(1) as f64;
    let avg = |f: &dyn Fn(&NetworkStats) -> f64| v.iter().map(|s| f(s)).sum::<f64>() / n;
    NetworkStats {
        count: (v.iter().map(|s| s.count).sum::<usize>() as f64 / n).round() as usize,
        count_share: avg(&|s| s.count_share),
        mean_force: avg(&|s| s.mean_force),
        force_share: avg(&|s| s.force_share),
        stress: v
            .iter()
            .map(|s| s.stress)
            .fold(glam::DMat3::ZERO, |a, b| a + b)
            * (1.0 / n),
        shear: avg(&|s| s.shear),
        shear_share: avg(&|s| s.shear_share),
        pressure: avg(&|s| s.pressure),
        pressure_share: avg(&|s| s.pressure_share),
        fabric: v
            .iter()
            .map(|s| s.fabric)
            .fold(glam::DMat3::ZERO, |a, b| a + b)
            * (1.0 / n),
        anisotropy: avg(&|s| s.anisotropy),
        dissipation: avg(&|s| s.dissipation),
        dissipation_share: avg(&|s| s.dissipation_share),
    }
}

fn mean_networks(v: &[&Networks]) -> Networks {
    Networks {
        threshold: v.iter().map(|n| n.threshold).sum::<f64>() / v.len().max(1) as f64,
        all: mean_stats(&v.iter().map(|n| &n.all).collect::<Vec<_>>()),
        strong: mean_stats(&v.iter().map(|n| &n.strong).collect::<Vec<_>>()),
        weak: mean_stats(&v.iter().map(|n| &n.weak).collect::<Vec<_>>()),
    }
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

/// Analyses `snapshots` (in time order), with the run's time series when known, writing CSV
/// tables, PNG figures and `report.md` into `out`.
pub fn analyze(
    snapshots: &[Snapshot],
    series: Option<&[SeriesRow]>,
    out: &Path,
    opts: &AnalysisOptions,
) -> anyhow::Result<Report> {
    anyhow::ensure!(!snapshots.is_empty(), "no snapshots to analyse");
    std::fs::create_dir_all(out)?;
    let fopts = FieldOptions {
        bin_width: opts.bin_width,
        neighbours: opts.neighbours,
        filters: opts.filters,
    };
    let (strains, strain_source) = snapshot_strains(snapshots, series);
    let mut fields = Vec::with_capacity(snapshots.len());
    let mut bulks = Vec::with_capacity(snapshots.len());
    let mut nets = Vec::with_capacity(snapshots.len());
    let mut rows = Vec::with_capacity(snapshots.len());
    for (k, s) in snapshots.iter().enumerate() {
        let g = grain_fields(s, &fopts)?;
        let bulk = bulk_of(&g, opts.wall_exclusion);
        let volume = g.slab.map_or(0.0, |sl| sl.volume());
        let n = networks(s, volume);
        rows.push(row_of(s, &g, &bulk, &n, strains[k]));
        fields.push(g);
        bulks.push(bulk);
        nets.push(n);
    }

    // Steady snapshots.
    let gmax = strains.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let ss = series.and_then(|r| steady_state(r, opts.steady_block));
    let mut steady: Vec<usize> = Vec::new();
    let mut steady_reason = String::new();
    if let Some(ss) = ss {
        steady = (0..snapshots.len())
            .filter(|&k| strains[k] >= ss.strain)
            .collect();
        steady_reason = format!(
            "snapshots at strain ≥ {:.3}, where the run's time series reaches steady state (μ_eff = {:.4} ± {:.4}, P_w = {:.4e} ± {:.3e} Pa)",
            ss.strain, ss.mu_mean, ss.mu_std, ss.p_mean, ss.p_std
        );
    }
    if steady.is_empty() && gmax > 0.0 {
        steady = (0..snapshots.len())
            .filter(|&k| strains[k] >= 0.5 * gmax)
            .collect();
        steady_reason = format!(
            "no steady state detected in a time series; assumed: snapshots in the upper half of the strain range (strain ≥ {:.3})",
            0.5 * gmax
        );
    }
    if steady.is_empty() {
        let n = snapshots.len();
        steady = (n / 2..n).collect();
        if n == 1 {
            steady = vec![0];
        }
        steady_reason = "no strains known; assumed: the later half of the snapshots".into();
    }

    // Profiles over the steady snapshots.
    let pool: Vec<&GrainFields> = steady.iter().map(|&k| &fields[k]).collect();
    let prof = profiles(&pool, opts.bin_width, &PROFILE_FIELDS);
    let d_h: f64 = steady
        .iter()
        .filter_map(|&k| fields[k].slab.map(|s| s.height() / s.d_mean))
        .sum::<f64>()
        / steady.len() as f64;
    let bulk_bins: Vec<usize> = (0..prof.z.len())
        .filter(|&b| {
            prof.z[b] >= opts.wall_exclusion
                && prof.z[b] <= d_h - opts.wall_exclusion
                && prof.count[b] >= 2
        })
        .collect();
    let bulk_bins: Vec<usize> = if bulk_bins.len() >= 3 {
        bulk_bins
    } else {
        (0..prof.z.len()).filter(|&b| prof.count[b] >= 2).collect()
    };
    let prof_bulk = |key: &str| -> Vec<f64> {
        let m = prof.means(key);
        bulk_bins.iter().map(|&b| m[b]).collect()
    };
    let prof_lffs = prof_bulk("lffs");
    let prof_lffs_sem: Vec<f64> = {
        let m = prof.field("lffs").unwrap_or(&[]);
        bulk_bins.iter().map(|&b| m[b].sem).collect()
    };
    let profile_correlations: Vec<(FieldDef, f64)> = PROFILE_FIELDS
        .iter()
        .filter(|f| f.key != "lffs")
        .map(|f| {
            let v = prof_bulk(f.key);
            let (a, b): (Vec<f64>, Vec<f64>) = prof_lffs
                .iter()
                .zip(&v)
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .map(|(a, b)| (*a, *b))
                .unzip();
            (*f, pearson(&a, &b))
        })
        .collect();

    // Grain pools of the steady bulk.
    let (fields_ref, bulks_ref) = (&fields, &bulks);
    let pooled = |f: &FieldDef| -> Vec<f64> {
        let get = f.get;
        steady
            .iter()
            .flat_map(|&k| bulks_ref[k].iter().map(move |&i| get(&fields_ref[k], i)))
            .collect()
    };
    let lffs_pool = pooled(&profile::LFFS);
    let field_pools: Vec<Vec<f64>> = DYNAMIC_FIELDS.iter().map(pooled).collect();
    let lffs_bins: Vec<LffsBin> = quantile_bins(&lffs_pool, opts.lffs_bins.max(1))
        .iter()
        .map(|idx| LffsBin {
            lffs: moments(&idx.iter().map(|&i| lffs_pool[i]).collect::<Vec<_>>()),
            fields: DYNAMIC_FIELDS
                .iter()
                .zip(&field_pools)
                .map(|(f, v)| {
                    let x: Vec<f64> = idx
                        .iter()
                        .map(|&i| v[i])
                        .filter(|v| v.is_finite())
                        .collect();
                    (*f, moments(&x))
                })
                .collect(),
        })
        .collect();
    let correlations: Vec<FieldCorrelation> = DYNAMIC_FIELDS
        .iter()
        .zip(&field_pools)
        .map(|(f, v)| claims::correlate(*f, &lffs_pool, v, &prof_lffs, &prof_bulk(f.key)))
        .collect();

    // Structure.
    let mut gr = PairDistribution::default();
    let mut gr_n = 0usize;
    for &k in &steady {
        let s = &snapshots[k];
        let Some(slab) = fields[k].slab else { continue };
        let p = pair_distribution(
            &s.domain,
            &s.pos[..s.n_free],
            slab.d_mean,
            opts.gr_max,
            opts.gr_dr,
        );
        if gr_n == 0 {
            gr = p;
            gr_n = 1;
        } else if p.g.len() == gr.g.len() {
            for (a, b) in gr.g.iter_mut().zip(&p.g) {
                *a += b;
            }
            gr_n += 1;
        }
    }
    if gr_n > 1 {
        for a in gr.g.iter_mut() {
            *a /= gr_n as f64;
        }
    }
    let z_pool: Vec<u32> = steady
        .iter()
        .flat_map(|&k| {
            bulks_ref[k]
                .iter()
                .map(move |&i| fields_ref[k].coordination[i])
        })
        .collect();
    let coordination = coordination_distribution(&z_pool);

    // Networks.
    let steady_networks = mean_networks(&steady.iter().map(|&k| &nets[k]).collect::<Vec<_>>());

    // Claims.
    let th = &opts.thresholds;
    let sn = &steady_networks;
    // The grain-level forms of claims 2 and 3 stay in `correlations` and the tables; the
    // verdicts come from the referee's readings.
    let referee = referee(
        snapshots,
        &fields,
        &bulks,
        &rows,
        &strains,
        series,
        &steady,
        th,
        &opts.regions,
    );
    let claims = vec![
        claims::heterogeneity(&lffs_pool, &prof_lffs, &prof_lffs_sem, th),
        referee.claim_2a.clone(),
        referee.claim_2b.clone(),
        referee.claim_3.clone(),
        claims::sfn_backbone(
            sn.strong.count_share,
            sn.strong.shear_share,
            sn.strong.force_share,
            sn.all.shear,
            sn.all.pressure,
            th,
        ),
        claims::wfn_dissipative(
            sn.weak.count_share,
            sn.weak.shear_share,
            sn.weak.dissipation_share,
            sn.all.dissipation,
        ),
    ];

    let mut report = Report {
        claims,
        rows,
        strain_source,
        steady,
        steady_reason,
        profile: prof,
        lffs_bins,
        correlations,
        profile_correlations,
        networks: nets,
        steady_networks,
        gr,
        coordination,
        referee,
        files: vec![],
    };
    let last = snapshots.len() - 1;
    write_outputs(
        &mut report,
        &snapshots[last],
        &fields[last],
        &bulks[last],
        &bulks,
        series,
        out,
        opts,
    )?;
    Ok(report)
}

#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
fn write_outputs(
    r: &mut Report,
    last: &Snapshot,
    g: &GrainFields,
    last_bulk: &[usize],
    bulks: &[Vec<usize>],
    series: Option<&[SeriesRow]>,
    out: &Path,
    opts: &AnalysisOptions,
) -> anyhow::Result<()> {
    let mut files = Vec::new();
    let mut put = |name: &str| {
        let p = out.join(name);
        files.push(p.clone());
        p
    };

    // Time series.
    let mut csv = Csv::new(&ROW_HEADER);
    for (row, b) in r.rows.iter().zip(bulks) {
        csv.row(&row.values(b.len()));
    }
    csv.write(&put("snapshot_series.csv"))?;

    // Per grain, last snapshot.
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
    for &k in last_bulk {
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
    csv.write(&put("grains_last.csv"))?;

    // Profiles.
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
    csv.write(&put("profiles.csv"))?;

    // LFFS bins.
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
    csv.write(&put("lffs_bins.csv"))?;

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

    // Networks.
    let net_row = |tag: String, strain: f64, name: &str, s: &NetworkStats, thr: f64| {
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
    };
    let mut rows = Vec::new();
    for (n, row) in r.networks.iter().zip(&r.rows) {
        for (name, s) in [("all", &n.all), ("strong", &n.strong), ("weak", &n.weak)] {
            rows.push(net_row(
                row.step.to_string(),
                row.strain,
                name,
                s,
                n.threshold,
            ));
        }
    }
    let sn = &r.steady_networks;
    for (name, s) in [("all", &sn.all), ("strong", &sn.strong), ("weak", &sn.weak)] {
        rows.push(net_row(
            "steady_mean".into(),
            f64::NAN,
            name,
            s,
            sn.threshold,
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

    // Structure.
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

    if opts.figures {
        figures(r, series, &mut put)?;
    }
    super::referee_out::write(&r.referee, &mut put, opts.figures)?;
    let md_path = put("report.md");
    r.files = files;
    let md = markdown(r, opts);
    atomic_write(&md_path, md.as_bytes())?;
    Ok(())
}

fn figures(
    r: &Report,
    series: Option<&[SeriesRow]>,
    put: &mut impl FnMut(&str) -> PathBuf,
) -> anyhow::Result<()> {
    // Profiles: value on x, height on y, ± sd.
    let panels: Vec<Panel> = r
        .profile
        .fields
        .iter()
        .map(|(f, m)| Panel {
            title: format!("{} profile", f.label),
            x_label: format!("{} ({})", f.label, f.unit),
            y_label: "z / d".into(),
            curves: vec![Curve {
                name: "mean ± sd".into(),
                x: m.iter().map(|m| m.mean).collect(),
                y: r.profile.z.clone(),
                err: Some(m.iter().map(|m| m.sd).collect()),
                points: false,
            }],
            transposed: true,
        })
        .collect();
    plot::panels(
        &put("profiles.png"),
        "Profiles across the gap (steady snapshots)",
        &panels,
        4,
    )?;

    // LFFS bins.
    let x: Vec<f64> = r.lffs_bins.iter().map(|b| b.lffs.mean).collect();
    let panels: Vec<Panel> = DYNAMIC_FIELDS
        .iter()
        .enumerate()
        .map(|(k, f)| Panel {
            title: format!("{} by LFFS quantile", f.label),
            x_label: "LFFS (bin mean)".into(),
            y_label: format!("{} ({})", f.label, f.unit),
            curves: vec![Curve {
                name: "bin mean ± s.e.".into(),
                x: x.clone(),
                y: r.lffs_bins.iter().map(|b| b.fields[k].1.mean).collect(),
                err: Some(r.lffs_bins.iter().map(|b| b.fields[k].1.sem).collect()),
                points: true,
            }],
            transposed: false,
        })
        .collect();
    plot::panels(
        &put("lffs_bins.png"),
        "Dynamics conditioned on LFFS (bulk, steady)",
        &panels,
        2,
    )?;

    // Time series.
    let strain: Vec<f64> = r.rows.iter().map(|w| w.strain).collect();
    let curve = |name: &str, f: &dyn Fn(&SnapshotRow) -> f64| Curve {
        name: name.into(),
        x: strain.clone(),
        y: r.rows.iter().map(f).collect(),
        err: None,
        points: r.rows.len() < 3,
    };
    let shear_rows: Vec<&SeriesRow> = series
        .map(|s| s.iter().filter(|w| w.stage == 1).collect())
        .unwrap_or_default();
    let run_curve = |name: &str, f: &dyn Fn(&SeriesRow) -> f64| Curve {
        name: name.into(),
        x: shear_rows.iter().map(|w| w.strain).collect(),
        y: shear_rows.iter().map(|w| f(w)).collect(),
        err: None,
        points: false,
    };
    let with_run = |mut c: Vec<Curve>, extra: Curve| {
        if !extra.x.is_empty() {
            c.push(extra);
        }
        c
    };
    let panel = |title: &str, y: &str, curves: Vec<Curve>| Panel {
        title: title.into(),
        x_label: "shear strain γ".into(),
        y_label: y.into(),
        curves,
        transposed: false,
    };
    let panels = vec![
        panel(
            "LFFS",
            "LFFS (1)",
            vec![
                curve("mean", &|w| w.lffs_mean),
                curve("spatial sd", &|w| w.lffs_sd),
            ],
        ),
        panel(
            "Packing fraction",
            "φ (1)",
            with_run(
                vec![
                    curve("local mean", &|w| w.phi_local_mean),
                    curve("global", &|w| w.phi_global),
                ],
                run_curve("run series", &|w| w.phi),
            ),
        ),
        panel(
            "Coordination",
            "Z (1)",
            with_run(
                vec![curve("bulk mean", &|w| w.coordination)],
                run_curve("run series", &|w| w.coordination),
            ),
        ),
        panel(
            "Pentagonal faces",
            "share of faces (1)",
            vec![curve("n5 / faces", &|w| w.pentagon_share)],
        ),
        panel(
            "Wall pressure",
            "P_w (Pa)",
            with_run(
                vec![curve("snapshots", &|w| w.p_wall)],
                run_curve("run series", &|w| w.p_wall),
            ),
        ),
        panel(
            "Friction",
            "μ_eff (1)",
            with_run(
                vec![curve("snapshots", &|w| w.mu_eff)],
                run_curve("run series", &|w| w.mu_eff),
            ),
        ),
        panel(
            "Kinetic energy",
            "E_k (J)",
            with_run(
                vec![curve("snapshots", &|w| w.kinetic)],
                run_curve("run series (translational)", &|w| w.kinetic),
            ),
        ),
        panel(
            "Elastic energy",
            "E_el (J)",
            vec![curve("Σ contacts", &|w| w.elastic)],
        ),
    ];
    plot::panels(&put("timeseries.png"), "Against shear strain", &panels, 4)?;

    // g(r).
    plot::panels(
        &put("gr.png"),
        "Pair distribution function (steady snapshots)",
        &[Panel {
            title: "g(r)".into(),
            x_label: "r / d".into(),
            y_label: "g(r) (1)".into(),
            curves: vec![Curve {
                name: "flowing grains".into(),
                x: r.gr.r.clone(),
                y: r.gr.g.clone(),
                err: None,
                points: false,
            }],
            transposed: false,
        }],
        1,
    )?;

    // Coordination distribution.
    let cats: Vec<String> = (0..r.coordination.len()).map(|z| z.to_string()).collect();
    let cat_refs: Vec<&str> = cats.iter().map(|s| s.as_str()).collect();
    plot::bars(
        &put("coordination.png"),
        "Coordination number distribution (bulk, steady)",
        "share of grains (1)",
        &cat_refs,
        &[("P(Z)", r.coordination.clone())],
    )?;

    // Force networks.
    let sn = &r.steady_networks;
    let shares = |s: &NetworkStats| {
        vec![
            s.count_share,
            s.force_share,
            s.shear_share,
            s.pressure_share,
            s.dissipation_share,
        ]
    };
    plot::bars(
        &put("force_networks.png"),
        "Strong (F_n > ⟨F_n⟩) and weak networks (steady mean)",
        "share of the total (1)",
        &[
            "contacts",
            "normal force",
            "shear stress",
            "pressure",
            "dissipation (est.)",
        ],
        &[("strong", shares(&sn.strong)), ("weak", shares(&sn.weak))],
    )?;
    plot::bars(
        &put("fabric.png"),
        "Fabric anisotropy |F − tr F/3 I| (steady mean)",
        "anisotropy (1)",
        &["all", "strong", "weak"],
        &[(
            "deviatoric norm",
            vec![sn.all.anisotropy, sn.strong.anisotropy, sn.weak.anisotropy],
        )],
    )?;
    Ok(())
}

fn markdown(r: &Report, opts: &AnalysisOptions) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "# fivefold analysis report\n");
    let first = r.rows.first();
    let last = r.rows.last();
    let _ = writeln!(
        m,
        "{} snapshots, steps {} to {}, strain {:.4} to {:.4} (strain from: {:?}).\n",
        r.rows.len(),
        first.map_or(0, |w| w.step),
        last.map_or(0, |w| w.step),
        first.map_or(0.0, |w| w.strain),
        last.map_or(0.0, |w| w.strain),
        r.strain_source
    );
    let _ = writeln!(
        m,
        "Steady snapshots: {} ({}).\n\nBulk: grains more than {} mean diameters from the plates; z bins of {} d; {} LFFS quantile bins; local velocity gradient from {:?} neighbours, reported as √(2 D:D).\n",
        r.steady.len(),
        r.steady_reason,
        opts.wall_exclusion,
        opts.bin_width,
        opts.lffs_bins,
        opts.neighbours
    );
    let _ = writeln!(m, "## Claims\n\n| # | claim | verdict |\n|---|---|---|");
    for c in &r.claims {
        let _ = writeln!(
            m,
            "| {} | {} | **{}** |",
            c.id,
            c.statement.replace('|', "\\|"),
            c.verdict
        );
    }
    for c in &r.claims {
        let _ = writeln!(
            m,
            "\n### Claim {}: {}\n\n**Verdict: {}** — {}.\n\nMeasured: {}.",
            c.id, c.statement, c.verdict, c.why, c.measured
        );
    }
    m.push_str(&super::referee_out::markdown(&r.referee));
    let _ = writeln!(
        m,
        "\n## LFFS ↔ dynamics (bulk grains of the steady snapshots)\n\n| LFFS bin mean | grains | γ̇_local (1/s) | \\|ω\\| (rad/s) | δE_k (J) | E_el (J) |\n|---|---|---|---|---|---|"
    );
    for b in &r.lffs_bins {
        let cell = |k: usize| {
            let x = &b.fields[k].1;
            format!("{:.4e} ± {:.2e}", x.mean, x.sem)
        };
        let _ = writeln!(
            m,
            "| {:.4} | {} | {} | {} | {} | {} |",
            b.lffs.mean,
            b.lffs.n,
            cell(0),
            cell(1),
            cell(2),
            cell(3)
        );
    }
    let _ = writeln!(
        m,
        "\nCorrelation of the bulk z-profiles with the LFFS profile (Pearson):\n"
    );
    for (f, p) in &r.profile_correlations {
        let _ = writeln!(m, "- {}: {:+.3}", f.label, p);
    }
    let sn = &r.steady_networks;
    let _ = writeln!(
        m,
        "\n## Force networks (steady mean; threshold ⟨F_n⟩ = {:.4e} N)\n\n| network | contacts share | normal-force share | shear-stress share | pressure share | fabric anisotropy | dissipation share (est.) |\n|---|---|---|---|---|---|---|",
        sn.threshold
    );
    for (name, s) in [("strong", &sn.strong), ("weak", &sn.weak), ("all", &sn.all)] {
        let _ = writeln!(
            m,
            "| {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            name,
            s.count_share,
            s.force_share,
            s.shear_share,
            s.pressure_share,
            s.anisotropy,
            s.dissipation_share
        );
    }
    let _ = writeln!(
        m,
        "\nContact stress of all contacts: σ_yz (symmetrised) = {:.4e} Pa, pressure = {:.4e} Pa (compression positive; σ = (1/V) Σ f lᵀ with f the force on j from i, l the branch i→j, V the volume between the plates).",
        sn.all.shear, sn.all.pressure
    );
    if let Some(peak) =
        r.gr.g
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(k, g)| (r.gr.r[k], *g))
    {
        let _ = writeln!(
            m,
            "\n## Conventional descriptors\n\ng(r): highest peak {:.3} at r = {:.3} d. Coordination distribution (bulk): {}.",
            peak.1,
            peak.0,
            r.coordination
                .iter()
                .enumerate()
                .filter(|(_, p)| **p > 0.0)
                .map(|(z, p)| format!("Z={z}: {:.3}", p))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let _ = writeln!(m, "\n## Files\n");
    for f in &r.files {
        if let Some(n) = f.file_name() {
            let _ = writeln!(m, "- {}", n.to_string_lossy());
        }
    }
    m
}

/// Reads `timeseries.csv` of a run folder (columns by header name).
pub fn read_series(path: &Path) -> anyhow::Result<Vec<SeriesRow>> {
    let text = std::fs::read_to_string(path)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(str::trim)
        .collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let idx: Vec<Option<usize>> = crate::run::SERIES_HEADER.iter().map(|h| col(h)).collect();
    let mut rows = Vec::new();
    for (ln, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        let get = |k: usize| -> anyhow::Result<f64> {
            match idx[k] {
                Some(c) => cells
                    .get(c)
                    .ok_or_else(|| {
                        anyhow::anyhow!("{}:{}: too few columns", path.display(), ln + 2)
                    })?
                    .trim()
                    .parse::<f64>()
                    .map_err(|e| anyhow::anyhow!("{}:{}: {e}", path.display(), ln + 2)),
                None => Ok(0.0),
            }
        };
        rows.push(SeriesRow {
            step: get(0)? as u64,
            time: get(1)?,
            stage: get(2)? as u8,
            strain: get(3)?,
            p_wall: get(4)?,
            height: get(5)?,
            tau: get(6)?,
            mu_eff: get(7)?,
            kinetic: get(8)?,
            coordination: get(9)?,
            phi: get(10)?,
            plate_vz: get(11)?,
        });
    }
    Ok(rows)
}

/// `fivefold analyze`: `inputs` are LAMMPS text dumps (every frame, with the seed material) or
/// run folders holding `snap.*.bin` snapshots and `timeseries.csv`. Snapshots are analysed in
/// step order; the report goes to `out`.
pub fn cmd_analyze(inputs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(
        !inputs.is_empty(),
        "no inputs: give dump files or run folders"
    );
    let mut snaps: Vec<Snapshot> = Vec::new();
    let mut series: Vec<SeriesRow> = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(input)?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                        n.starts_with("snap.") && n.ends_with(".bin") && !n.ends_with(".prev.bin")
                    })
                })
                .collect();
            files.sort();
            anyhow::ensure!(
                !files.is_empty(),
                "{}: no snap.*.bin snapshots in this folder",
                input.display()
            );
            for f in files {
                snaps.push(crate::io::checkpoint::load::<Snapshot>(&f)?);
            }
            let ts = input.join("timeseries.csv");
            if ts.exists() {
                series.extend(read_series(&ts)?);
            }
        } else {
            let frames = crate::io::dump::read_dump(input)?;
            for f in &frames {
                snaps.push(super::snapshot_from_dump(f, &crate::dem::Material::SEED));
            }
        }
    }
    snaps.sort_by_key(|s| s.step);
    let report = analyze(
        &snaps,
        (!series.is_empty()).then_some(series.as_slice()),
        out,
        &AnalysisOptions::default(),
    )?;
    println!(
        "analysis of {} snapshots: {}",
        snaps.len(),
        out.join("report.md").display()
    );
    for c in &report.claims {
        println!("  claim {}: {}", c.id, c.verdict);
    }
    Ok(())
}
