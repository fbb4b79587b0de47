//! The tables, figures and report section of [`super::referee`]: `history.csv` / `.png`,
//! `lffs_autocorrelation.csv` / `.png`, `region_correlations.csv` / `.png`.

use super::plot::{self, Curve, Panel};
use super::referee::{HISTORY_HEADER, REGION_FIELDS, RENEWAL_STRAIN, Referee};
use crate::io::Csv;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Writes the CSV tables (and the figures when asked) through `put`, which names a file in the
/// output folder and records it.
pub fn write(
    r: &Referee,
    put: &mut impl FnMut(&str) -> PathBuf,
    figures: bool,
) -> anyhow::Result<()> {
    let mut csv = Csv::new(&HISTORY_HEADER);
    for h in &r.history {
        csv.row(&h.values());
    }
    csv.write(&put("history.csv"))?;

    let mut csv = Csv::new(&["lag", "strain", "c", "snapshot_pairs", "grains"]);
    for p in &r.persistence.points {
        csv.row(&[p.lag as f64, p.strain, p.c, p.frame_pairs as f64, p.grains]);
    }
    csv.write(&put("lffs_autocorrelation.csv"))?;

    // Field index as a column (names are in the header comment of the report): the table
    // stays numeric for Csv.
    let mut t = String::from(
        "field,w_over_d,samples,xi_over_d,block_side_over_d,blocks,blocks_below_xi,pearson,pearson_lo,pearson_hi,spearman,spearman_lo,spearman_hi,partial_spearman,partial_lo,partial_hi\n",
    );
    for x in &r.regions {
        let _ = writeln!(
            t,
            "{},{},{},{:.4},{:.4},{},{},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5}",
            REGION_FIELDS[x.field].key,
            x.width,
            x.samples,
            x.xi,
            x.block_side,
            x.blocks,
            x.undersized() as u8,
            x.pearson.estimate,
            x.pearson.lo,
            x.pearson.hi,
            x.spearman.estimate,
            x.spearman.lo,
            x.spearman.hi,
            x.partial.estimate,
            x.partial.lo,
            x.partial.hi
        );
    }
    crate::io::atomic_write(&put("region_correlations.csv"), t.as_bytes())?;

    if figures {
        write_figures(r, put)?;
    }
    Ok(())
}

fn write_figures(r: &Referee, put: &mut impl FnMut(&str) -> PathBuf) -> anyhow::Result<()> {
    let t: Vec<f64> = r.history.iter().map(|h| h.time).collect();
    let c = |name: &str, f: &dyn Fn(&super::referee::HistoryRow) -> f64| Curve {
        name: name.into(),
        x: t.clone(),
        y: r.history.iter().map(f).collect(),
        err: None,
        points: r.history.len() < 3,
    };
    // The first shear snapshot, as a vertical marker on every panel.
    let shear_t = r.history.iter().find(|h| h.stage == 1).map(|h| h.time);
    let mark = |lo: f64, hi: f64| -> Vec<Curve> {
        shear_t
            .map(|ts| Curve {
                name: "shear starts".into(),
                x: vec![ts, ts],
                y: vec![lo, hi],
                err: None,
                points: false,
            })
            .into_iter()
            .collect()
    };
    let span = |f: &dyn Fn(&super::referee::HistoryRow) -> f64| {
        let v = r.history.iter().map(f).filter(|x| x.is_finite());
        let lo = v.clone().fold(f64::INFINITY, f64::min);
        let hi = v.fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    let panel = |title: &str, y: &str, mut curves: Vec<Curve>, lohi: (f64, f64)| {
        curves.extend(mark(lohi.0, lohi.1));
        Panel {
            title: title.into(),
            x_label: "time t (s)".into(),
            y_label: y.into(),
            curves,
            transposed: false,
        }
    };
    let panels = vec![
        panel(
            "LFFS of the bulk grains",
            "LFFS (1)",
            vec![
                c("mean", &|h| h.lffs_mean),
                c("10 % quantile", &|h| h.lffs_q10),
                c("median", &|h| h.lffs_q50),
                c("90 % quantile", &|h| h.lffs_q90),
            ],
            (span(&|h| h.lffs_q10).0, span(&|h| h.lffs_q90).1),
        ),
        panel(
            "LFFS spread",
            "sd of LFFS (1)",
            vec![c("sd across grains", &|h| h.lffs_sd)],
            span(&|h| h.lffs_sd),
        ),
        panel(
            "Packing fraction",
            "φ (1)",
            vec![c("grains / volume between plates", &|h| h.phi_global)],
            span(&|h| h.phi_global),
        ),
        panel(
            "Coordination",
            "Z (1)",
            vec![c("bulk mean", &|h| h.coordination)],
            span(&|h| h.coordination),
        ),
    ];
    plot::panels(
        &put("history.png"),
        "From the generated state through compaction and shear",
        &panels,
        2,
    )?;

    let p = &r.persistence;
    let mut xs = vec![0.0];
    xs.extend(p.points.iter().map(|q| q.strain));
    let mut ys = vec![1.0];
    ys.extend(p.points.iter().map(|q| q.c));
    let xmax = xs.iter().copied().fold(0.0, f64::max).max(RENEWAL_STRAIN);
    let e = super::persistence::level();
    plot::panels(
        &put("lffs_autocorrelation.png"),
        "Per-grain LFFS autocorrelation under steady shear (bulk grains)",
        &[Panel {
            title: "C(Δγ)".into(),
            x_label: "strain lag Δγ (1)".into(),
            y_label: "C (1)".into(),
            curves: vec![
                Curve {
                    name: "C(Δγ), mean over snapshot pairs".into(),
                    x: xs,
                    y: ys,
                    err: None,
                    points: false,
                },
                Curve {
                    name: "1/e".into(),
                    x: vec![0.0, xmax],
                    y: vec![e, e],
                    err: None,
                    points: false,
                },
                Curve {
                    name: "0".into(),
                    x: vec![0.0, xmax],
                    y: vec![0.0, 0.0],
                    err: None,
                    points: false,
                },
            ],
            transposed: false,
        }],
        1,
    )?;

    let th = r.region_options.threshold;
    let panels: Vec<Panel> = REGION_FIELDS
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let mine: Vec<_> = r.regions.iter().filter(|x| x.field == k).collect();
            let w: Vec<f64> = mine.iter().map(|x| x.width).collect();
            let curve = |name: &str, y: Vec<f64>, points: bool| Curve {
                name: name.into(),
                x: w.clone(),
                y,
                err: None,
                points,
            };
            let wmax = w.iter().copied().fold(1.0, f64::max);
            Panel {
                title: format!("LFFS vs {}", f.label),
                x_label: "coarse-graining width w (mean diameters d)".into(),
                y_label: "correlation coefficient (1)".into(),
                curves: vec![
                    Curve {
                        err: Some(plot::ErrorBars::Interval(
                            mine.iter().map(|x| x.partial.lo).collect(),
                            mine.iter().map(|x| x.partial.hi).collect(),
                        )),
                        ..curve(
                            "partial Spearman (plates fixed), 95 % block-bootstrap interval",
                            mine.iter().map(|x| x.partial.estimate).collect(),
                            true,
                        )
                    },
                    curve(
                        "Spearman (raw)",
                        mine.iter().map(|x| x.spearman.estimate).collect(),
                        false,
                    ),
                    Curve {
                        name: format!("threshold −{th}"),
                        x: vec![1.0, wmax],
                        y: vec![-th, -th],
                        err: None,
                        points: false,
                    },
                ],
                transposed: false,
            }
        })
        .collect();
    plot::panels(
        &put("region_correlations.png"),
        "Claim 3 by region: r(w) of coarse-grained LFFS against each field (steady shear)",
        &panels,
        3,
    )?;
    Ok(())
}

/// The report's section on the referee's measurements (after the claims).
pub fn markdown(r: &Referee) -> String {
    let mut m = String::new();
    let o = &r.region_options;
    let _ = writeln!(
        m,
        "\n## Claim 3 by region: r(w)\n\nLFFS and each field coarse-grained with a Gaussian of width w (its standard deviation, in mean diameters d; cut at 3w; periodic in x and y, bounded by the plates), evaluated at every grain, over {} steady snapshots. Coefficients: Pearson and Spearman of the coarse fields, and the partial Spearman coefficient with the distance to the nearest plate held fixed (ranks minus their trend in that distance, bins of {} d). Intervals: {:.0} % percentile, spatial block bootstrap ({} draws); the blocks tile the cell with sides at least the largest correlation length ξ of the coarse fields at that width (ξ: where their spatial autocorrelation falls below 1/e), two blocks per axis at the fewest, and pool the snapshots. Verdict: |ρ_partial| ≥ {} at some w ≥ {} d with its interval excluding 0; the number of grains does not enter.\n",
        r.region_snapshots.len(),
        o.plate_bin,
        100.0 * o.bootstrap.level,
        o.bootstrap.replicates,
        o.threshold,
        o.min_width
    );
    let _ = writeln!(
        m,
        "| field | w (d) | grains × snapshots | ξ (d) | blocks (side, d) | Pearson [95 %] | Spearman [95 %] | partial Spearman [95 %] |\n|---|---|---|---|---|---|---|---|"
    );
    let iv =
        |i: &super::bootstrap::Interval| format!("{:+.3} [{:+.3}, {:+.3}]", i.estimate, i.lo, i.hi);
    for x in &r.regions {
        let _ = writeln!(
            m,
            "| {} | {} | {} | {:.1} | {} ({:.1}{}) | {} | {} | {} |",
            REGION_FIELDS[x.field].label.replace('|', "\\|"),
            x.width,
            x.samples,
            x.xi,
            x.blocks,
            x.block_side,
            if x.undersized() { ", < ξ" } else { "" },
            iv(&x.pearson),
            iv(&x.spearman),
            iv(&x.partial)
        );
    }
    let p = &r.persistence;
    let _ = writeln!(
        m,
        "\n## Claim 2 (b): per-grain LFFS under steady shear\n\nC(Δγ): Pearson coefficient of the bulk grains' LFFS (matched by id) between snapshots Δγ apart, averaged over the pairs of steady snapshots; decorrelation strain where C falls below 1/e. {} steady snapshots.\n\n| Δγ | C | snapshot pairs | grains per pair |\n|---|---|---|---|",
        p.frames
    );
    let show: Vec<_> = p
        .points
        .iter()
        .filter(|q| q.lag <= 10 || q.lag % 5 == 0)
        .collect();
    for q in show {
        let _ = writeln!(
            m,
            "| {:.3} | {:.3} | {} | {:.0} |",
            q.strain, q.c, q.frame_pairs, q.grains
        );
    }
    let _ = writeln!(
        m,
        "\n## History of the structure\n\n| step | t (s) | stage | γ | mean LFFS | sd | φ | Z |\n|---|---|---|---|---|---|---|---|"
    );
    let n = r.history.len();
    let every = n.div_ceil(24).max(1);
    for (k, h) in r.history.iter().enumerate() {
        if k % every == 0 || k + 1 == n {
            let _ = writeln!(
                m,
                "| {} | {:.4} | {} | {:.3} | {:.4} | {:.4} | {:.4} | {:.3} |",
                h.step,
                h.time,
                match h.stage {
                    0 => "compaction",
                    1 => "shear",
                    2 => "free",
                    _ => "?",
                },
                h.strain,
                h.lffs_mean,
                h.lffs_sd,
                h.phi_global,
                h.coordination
            );
        }
    }
    m
}
