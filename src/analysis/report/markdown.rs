//! `report.md`: what was analysed, the claims and their verdicts, LFFS ↔ dynamics, the force
//! networks, the conventional descriptors and the files written.

use super::Report;
use crate::analysis::AnalysisOptions;
use std::fmt::Write as _;

/// The whole report as markdown.
pub(super) fn render(r: &Report, opts: &AnalysisOptions) -> String {
    let mut m = String::new();
    overview(&mut m, r, opts);
    claims(&mut m, r);
    m.push_str(&crate::analysis::referee_out::markdown(&r.referee));
    lffs_dynamics(&mut m, r);
    force_networks(&mut m, r);
    if let Some(d) = &r.dissipation {
        m.push_str(&crate::analysis::dissipation::markdown(d));
    }
    descriptors(&mut m, r);
    let _ = writeln!(m, "\n## Files\n");
    for f in &r.files {
        if let Some(n) = f.file_name() {
            let _ = writeln!(m, "- {}", n.to_string_lossy());
        }
    }
    m
}

/// The title, the snapshots' range and how the steady snapshots and the bulk were chosen.
fn overview(m: &mut String, r: &Report, opts: &AnalysisOptions) {
    let _ = writeln!(m, "# fivefold analysis report\n");
    let first = r.rows.first();
    let last = r.rows.last();
    let _ = writeln!(
        m,
        "{} snapshots, steps {} to {}, strain {:.4} to {:.4} (strain from {}).\n",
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
}

/// The verdicts' table, then each claim with its reason and measurements.
fn claims(m: &mut String, r: &Report) {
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
}

/// The LFFS bins' table and the profiles' correlations with the LFFS profile.
fn lffs_dynamics(m: &mut String, r: &Report) {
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
}

/// The steady networks' shares and the contact stress.
fn force_networks(m: &mut String, r: &Report) {
    let steady = &r.steady_networks;
    let _ = writeln!(
        m,
        "\n## Force networks (steady mean; threshold ⟨F_n⟩ = {:.4e} N)\n\n| network | contacts share | normal-force share | shear-stress share | pressure share | fabric anisotropy | dissipation share (est.) |\n|---|---|---|---|---|---|---|",
        steady.threshold
    );
    for (name, s) in [
        ("strong", &steady.strong),
        ("weak", &steady.weak),
        ("all", &steady.all),
    ] {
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
        steady.all.shear, steady.all.pressure
    );
}

/// g(r)'s highest peak and the coordination distribution (when g(r) has bins).
fn descriptors(m: &mut String, r: &Report) {
    let Some(peak) =
        r.gr.g
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(k, g)| (r.gr.r[k], *g))
    else {
        return;
    };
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
