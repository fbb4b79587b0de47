//! `fivefold packings`: static random packings made by the engine over a range of packing
//! fractions (friction during compaction from 0 to 1), their bulk LFFS against φ, and where a
//! sheared steady state sits against them.

use crate::analysis::AnalysisOptions;
use crate::analysis::anchors::{self, StaticPacking};
use crate::run::{self, OutputPlan};
use crate::scene::Scene;
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;

/// The embedded template: the paper's grains and material in a 0.1 × 0.1 m cell.
const TEMPLATE: &str = include_str!("../../configs/static-packing.toml");

#[derive(Args, Debug, Clone)]
pub struct PackingsArgs {
    /// Scene whose compaction makes each packing (default: the embedded configs/static-packing.toml).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Friction coefficients during compaction, one packing each.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0,0.05,0.1,0.2,0.3,0.5,1,2"
    )]
    pub friction: Vec<f64>,
    /// Grains per packing (overrides the scene's count).
    #[arg(long)]
    pub grains: Option<u64>,
    /// An analysis folder (`fivefold analyze --out`) whose steady_state.csv is placed on the curve.
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// Output folder (static_packings.csv / .png, report.md; the packings' run folders inside).
    #[arg(long, default_value = "out/static-packings")]
    pub out: PathBuf,
}

pub fn run(a: &PackingsArgs) -> Result<()> {
    let (file, text) = match &a.scene {
        Some(p) => (
            p.display().to_string(),
            std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?,
        ),
        None => (
            "configs/static-packing.toml".to_string(),
            TEMPLATE.to_string(),
        ),
    };
    let steady = a
        .compare
        .as_ref()
        .map(|d| anchors::read_steady(&d.join("steady_state.csv")))
        .transpose()?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create", a.out.display()))?;
    super::progress::install_interrupt_handler();
    let opts = AnalysisOptions::default();
    let mut packings: Vec<StaticPacking> = Vec::new();
    // Bad values fail before any packing is compacted.
    for (k, &mu) in a.friction.iter().enumerate() {
        anyhow::ensure!(
            mu.is_finite() && mu >= 0.0,
            "--friction: {mu} is not a friction coefficient ≥ 0"
        );
        anyhow::ensure!(
            !a.friction[..k].contains(&mu),
            "--friction: {mu} is given twice (one packing each)"
        );
    }
    for &mu in &a.friction {
        let mut keys = vec![("material.friction", toml::Value::Float(mu))];
        if let Some(n) = a.grains {
            keys.push(("grains.generate.count", toml::Value::Integer(n as i64)));
        }
        let (scene, scene_text) = Scene::with_keys(&text, &file, &keys)?;
        anyhow::ensure!(
            scene.shear.is_some(),
            "{file}: a packing needs the [shear] table (its pressure compacts the grains)"
        );
        let dir = a.out.join(packing_dir(mu));
        // A packing already made from the same scene text is measured again, not remade.
        let done = run::resume(&run::checkpoint_path(&dir))
            .ok()
            .filter(|s| s.compaction_steps.is_some() && s.scene_text == scene_text);
        let (state, steps) = match done {
            Some(state) => {
                let steps = state.compaction_steps.unwrap_or(state.world.step);
                println!("packing μ = {mu}: reusing {}", dir.display());
                (state, steps)
            }
            None => {
                let (mut state, _) = run::start(&scene, &file, &scene_text)?;
                let plan = OutputPlan {
                    checkpoint_wall: None,
                    ..OutputPlan::from_scene(&scene, dir.clone())
                };
                println!(
                    "packing μ = {mu}: {} grains, compacting …",
                    state.world.n_free
                );
                let mut progress = super::progress::Progress::new(true);
                let steps = run::compact_only(&mut state, &plan, &mut progress)?;
                // Never sheared: the packing ends here, and a later call reuses it.
                state.halt();
                run::write_checkpoint(&state, &plan)?;
                (state, steps)
            }
        };
        let p = anchors::measure(&state.snapshot(), mu, steps, &opts)?;
        println!(
            "  {} steps: bulk φ_local = {:.4}, LFFS = {:.4} (unfiltered {:.4}), Z = {:.2}",
            steps, p.phi_local_mean, p.lffs_mean, p.lffs_unfiltered_mean, p.coordination
        );
        packings.push(p);
    }
    let mut files = Vec::new();
    let md = anchors::write(&packings, steady.as_ref(), &mut |n: &str| {
        let p = a.out.join(n);
        files.push(p.clone());
        p
    })?;
    crate::io::atomic_write(&a.out.join("report.md"), md.as_bytes())?;
    println!(
        "{}",
        md.lines()
            .rev()
            .take(3)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect::<Vec<_>>()
            .join("\n")
    );
    println!(
        "written: {} and {}",
        a.out.join("report.md").display(),
        files
            .iter()
            .map(|f| f.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// The folder of the packing at friction `mu`: `mu-0.05` as the value is written, and in
/// exponent form (`mu-1e300`) when that name would pass a file name's 255 bytes (so every
/// folder that could be made before keeps its name, and is reused).
fn packing_dir(mu: f64) -> String {
    let plain = format!("mu-{mu}");
    if plain.len() <= 255 {
        plain
    } else {
        format!("mu-{mu:e}")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn packing_folders_keep_short_names() {
        use super::packing_dir;
        assert_eq!(packing_dir(0.0), "mu-0");
        assert_eq!(packing_dir(0.05), "mu-0.05");
        assert_eq!(packing_dir(2.0), "mu-2");
        assert_eq!(packing_dir(1e300), "mu-1e300");
        assert_eq!(packing_dir(1e-20), "mu-0.00000000000000000001");
        assert_eq!(packing_dir(0.1 + 0.2), "mu-0.30000000000000004");
        assert_eq!(packing_dir(1e-300), "mu-1e-300");
    }
}
