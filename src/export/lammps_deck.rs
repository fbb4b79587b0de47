//! The LAMMPS input deck of an export: SPEC §2 as `pair_style granular`, the plates as
//! `fix move` groups with the servo as equal-style variables, fivefold's stages from where the
//! state stands (compaction with its window test, shear to its strain, free runs), the time
//! series of `timeseries.csv` through `fix print`, dumps and restarts at the scene's intervals.

use super::lammps::{LawMapping, z_bounds};
use crate::dem::walls::ServoForm;
use crate::observe::series_header;
use crate::run::RunState;
use crate::scene::{Scene, Stage};
use std::fmt::Write as _;

/// Where the deck cannot say exactly what fivefold does (also printed into the deck).
pub fn departures(state: &RunState) -> Vec<String> {
    let mut d = vec![
        "Coulomb cap: when sliding, LAMMPS resets the tangential spring so that spring + damping \
         give μF_n; fivefold (SPEC §2, LIGGGHTS's choice) resets it so the spring alone does \
         (no damping while sliding). Measured in docs/lammps.md."
            .to_string(),
        "Relative tangential velocity: LAMMPS takes the spin at the full radius (R ω × n), fivefold \
         at the contact point (R − δ/2); a relative difference δ/2R, about 1e-3 at the seed's overlaps. \
         Torque arms are R − δ/2 in both."
            .to_string(),
        "Integration: both are velocity Verlet with the servo read from the last force; LAMMPS's \
         floating-point order differs, so trajectories agree statistically, not bitwise."
            .to_string(),
    ];
    if let Err(e) = Scene::parse(&state.scene_text, &state.scene_file) {
        d.push(format!(
            "The scene text stored with the state no longer parses ({e}): the deck's output \
             intervals are the scene schema's defaults."
        ));
    }
    if state.world.springs.iter().any(|s| s.length_squared() > 0.0) {
        d.push(
            "Tangential springs of the contacts touching at the export are not carried: a data file \
             holds no pair history, so they restart from zero (a short transient)."
                .into(),
        );
    }
    if matches!(
        state.stages.get(state.stage),
        Some(Stage::Compaction { .. })
    ) && state.stage_step > 0
    {
        d.push(
            "Exported inside compaction: the window test starts afresh, on windows aligned to \
             multiples of the window length."
                .into(),
        );
    }
    d
}

/// Top plate index (servoed), bottom plate index.
fn plate_indices(state: &RunState) -> Option<(usize, usize)> {
    let w = &state.world;
    if w.plates.len() != 2 {
        return None;
    }
    let top = if w.plates[0].facing < 0.0 { 0 } else { 1 };
    Some((top, 1 - top))
}

/// The input deck.
pub fn deck(state: &RunState, law: &LawMapping, departures: &[String]) -> String {
    let w = &state.world;
    let mut t = String::with_capacity(8192);
    // The scene's own output settings; a text that no longer parses gets the schema's defaults.
    let out = Scene::parse(&state.scene_text, &state.scene_file)
        .map(|s| s.output)
        .unwrap_or_default();
    let name = &state.scene_file;
    let _ = writeln!(
        t,
        "# fivefold export: scene {name}, state at step {} (t = {:e} s)\n\
         # Run: mpirun -np N lmp -in in.fivefold   (see README.md)\n\
         # Contact law SPEC §2 on pair_style granular; departures:",
        w.step, w.time
    );
    for d in departures {
        let _ = writeln!(t, "#  - {d}");
    }
    let bnd = |k: usize| if w.domain.periodic[k] { "p" } else { "m" };
    let _ = writeln!(
        t,
        "\nunits si\natom_style sphere\natom_modify map array\nboundary {} {} {}\n\
         newton off\ncomm_modify vel yes",
        bnd(0),
        bnd(1),
        bnd(2),
    );
    if let Some(grid) = processor_grid(w.domain.periodic) {
        let _ = writeln!(
            t,
            "# MPI ranks split the periodic axes only: a bounded axis spans the room the plates may\n\
             # move into, and a split there can leave a rank without a grain.\n\
             processors {grid}"
        );
    }
    let _ = writeln!(
        t,
        "read_data data.fivefold\nreset_timestep {} time {:?}\ntimestep {:?}\n",
        w.step, w.time, w.dt
    );
    let _ = writeln!(
        t,
        "# Neighbours: the engine's skin; glued spheres of the plates never interact.\n\
         neighbor {:?} bin\nneigh_modify delay 0 every 1 check yes exclude type 2 2 exclude type 3 3 exclude type 2 3\n",
        w.nlist.skin
    );
    let _ = writeln!(
        t,
        "# k_n = 4/3 √R_eff E_eff (hertz/material), η_n = α(ε_n) √(m_eff k_n) δ^1/4 (coeff_restitution:\n\
         # −√5 ln e / √(ln² e + π²) = SPEC's α), k_t = 8 G_eff = {:e} Pa (mindlin, × a = √(R_eff δ)),\n\
         # η_t = x_γt · η_n with x_γt = α(ε_t)/α(ε_n) · √(6 G_eff/E_eff), cap μ|F_n| with F_n clamped at 0 (limit_damping).\n\
         pair_style granular\n\
         pair_coeff * * hertz/material {:?} {:?} {:?} tangential mindlin {:?} {:?} {:?} damping coeff_restitution limit_damping\n",
        law.kt, law.youngs, law.restitution, law.poisson, law.kt, law.x_gammat, law.mu
    );
    let _ = writeln!(
        t,
        "group grains type 1\ngroup bottom type 2\ngroup top type 3\n\
         fix integrate grains nve/sphere"
    );
    if w.gravity.length_squared() > 0.0 {
        let g = w.gravity;
        let _ = writeln!(
            t,
            "fix gravity grains gravity {:?} vector {:?} {:?} {:?}",
            g.length(),
            g.x,
            g.y,
            g.z
        );
    }
    let plates = plate_indices(state);
    let area = w.domain.area_normal_to(2);
    let solid = w.solid_volume();
    let _ = writeln!(t, "\n# Observables (the columns of timeseries.csv)");
    let _ = writeln!(
        t,
        "variable A equal {area:?}\nvariable stage equal {}\nvariable step_ equal step\nvariable time_ equal time",
        state.stage_kind().code()
    );
    let _ = writeln!(
        t,
        "compute ket grains ke\ncompute ker grains erotate/sphere\nvariable ke equal c_ket+c_ker\n\
         compute cn grains contact/atom\ncompute cnm grains reduce ave c_cn\nvariable cn equal c_cnm"
    );
    if let Some((top, bottom)) = plates {
        let pt = &w.plates[top];
        let pb = &w.plates[bottom];
        let mean_z = |p: &crate::dem::walls::Plate| {
            (p.first..p.first + p.count)
                .map(|i| w.pos[i].z)
                .sum::<f64>()
                / p.count as f64
        };
        // Height as fivefold measures it (origin to origin) from the spheres' mean z.
        let offset = (pt.origin.z - pb.origin.z) - (mean_z(pt) - mean_z(pb));
        let _ = writeln!(
            t,
            "compute ftop top reduce sum fz fy\ncompute zt top reduce ave z\ncompute zb bottom reduce ave z\n\
             variable pw equal c_ftop[1]/v_A\nvariable tau equal -c_ftop[2]/v_A\n\
             variable mu equal (v_pw>0)*v_tau/(v_pw+(v_pw<=0))\n\
             variable h equal c_zt-c_zb+{offset:?}\nvariable phi equal {solid:?}/(v_A*v_h)"
        );
        match pt.servo {
            Some(servo) => servo_deck(&mut t, &servo, pt, pb),
            None => {
                let _ = writeln!(
                    t,
                    "\n# Plates without a servo move at their velocities.\n\
                     variable tvz equal {:?}\n\
                     fix movetop top move linear {:?} {:?} {:?}\n\
                     fix movebottom bottom move linear {:?} {:?} {:?}",
                    pt.velocity.z,
                    pt.velocity.x,
                    pt.velocity.y,
                    pt.velocity.z,
                    pb.velocity.x,
                    pb.velocity.y,
                    pb.velocity.z
                );
            }
        }
    } else {
        let l = w.domain.length();
        let _ = writeln!(
            t,
            "variable pw equal 0\nvariable tau equal 0\nvariable mu equal 0\nvariable h equal {:?}\n\
             variable phi equal {:?}\nvariable tvz equal 0",
            l.z,
            solid / (l.x * l.y * l.z)
        );
    }
    let _ = writeln!(t, "variable strain equal {:?}", state.strain());
    let cols = series_header();
    let vals = [
        "step_", "time_", "stage", "strain", "pw", "h", "tau", "mu", "ke", "cn", "phi", "tvz",
    ];
    debug_assert_eq!(cols.len(), vals.len());
    let fmt: Vec<String> = vals.iter().map(|v| format!("${{{v}}}")).collect();
    let _ = writeln!(t, "\n# Outputs at the scene's intervals");
    if out.timeseries_every > 0 {
        let _ = writeln!(
            t,
            "fix series all print {} \"{}\" file timeseries.csv screen no title \"{}\"",
            out.timeseries_every,
            fmt.join(","),
            cols.join(",")
        );
    }
    // LAMMPS has no snapshots: dumps stand in for them when the scene asks for no dumps.
    let dump_every = if out.dump_every > 0 {
        out.dump_every
    } else {
        out.snapshot_every
    };
    if dump_every > 0 {
        let _ = writeln!(
            t,
            "dump snaps all custom {} dump.*.txt id type x y z radius vx vy vz omegax omegay omegaz fx fy fz\n\
             dump_modify snaps pad 10 sort id format float %.10g",
            dump_every
        );
    }
    if out.checkpoint_every > 0 {
        let _ = writeln!(t, "restart {} restart.*.lmp", out.checkpoint_every);
    }
    // The thermo line also keeps the computes current between runs (the stage logic reads them).
    let _ = writeln!(
        t,
        "thermo_style custom step time v_pw v_h v_tau v_ke v_tvz\nthermo_modify norm no flush yes\nthermo {}\n",
        out.timeseries_every.max(1) * 20
    );
    stages(state, plates.is_some(), &mut t);
    let _ = writeln!(
        t,
        "\nwrite_restart final.restart\nwrite_data final.data\nprint \"fivefold export: done\""
    );
    t
}

/// The servo of the top plate `pt` as variables and `fix move`; the bottom `pb` moves linearly.
fn servo_deck(
    t: &mut String,
    servo: &crate::dem::walls::Servo,
    pt: &crate::dem::walls::Plate,
    pb: &crate::dem::walls::Plate,
) {
    let clamp = match servo.form {
        ServoForm::Clamped => {
            "ternary(v_open>v_vmax,v_vmax,ternary(v_open<-v_vmax,-v_vmax,v_open))"
        }
        ServoForm::Seed => "ternary(v_open>v_vmax,v_vmax,v_open)",
    };
    let _ = writeln!(
        t,
        "\n# Servo of the top plate: closing speed clamp((P − P_w)·η, ±v_max), with the floor speed\n\
             # while P_w < 5 % of P (compaction only); P_w from the grains' force on the plate at the\n\
             # last force evaluation (fix move reads it at the start of the next step, as fivefold does).\n\
             variable P equal {:?}\nvariable gain equal {:?}\nvariable vmax equal {:?}\nvariable floor equal {:?}\n\
             variable err equal (v_P-v_pw)*v_gain\n\
             variable open equal ternary(v_pw<0.05*v_P,ternary(v_err>v_floor,v_err,v_floor),v_err)\n\
             variable close equal {clamp}\n\
             variable tvx equal {:?}\nvariable tvy equal {:?}\nvariable tvz equal -v_close\n\
             fix movetop top move variable NULL NULL NULL v_tvx v_tvy v_tvz\n\
             fix movebottom bottom move linear {:?} {:?} {:?}",
        servo.pressure,
        servo.gain,
        servo.max_speed,
        servo.floor_speed,
        pt.velocity.x,
        pt.velocity.y,
        pb.velocity.x,
        pb.velocity.y,
        pb.velocity.z
    );
}

/// The stages from where the state stands.
fn stages(state: &RunState, plates: bool, t: &mut String) {
    let w = &state.world;
    let start = if state.finished {
        state.stages.len()
    } else {
        state.stage
    };
    for (k, stage) in state.stages.iter().enumerate().skip(start) {
        let first = k == state.stage;
        let done = if first { state.stage_step } else { 0 };
        match *stage {
            Stage::Compaction {
                tolerance,
                window_steps,
                max_steps,
                max_speed,
            } => {
                let servo = state
                    .servo_plate
                    .and_then(|p| w.plates[p].servo)
                    .filter(|_| plates);
                let Some(servo) = servo else { continue };
                let approach = servo.approach && first;
                let nwin = max_steps.saturating_sub(done).div_ceil(window_steps) + 2;
                let _ = writeln!(
                    t,
                    "# ---- stage {k}: compaction (P_w window mean within {:.3} % of P on two windows of {window_steps} steps in a row)\n\
                     variable stage equal 0\nvariable vmax equal {max_speed:?}\nvariable strain equal 0\n\
                     fix window all ave/time 1 {window_steps} {window_steps} v_pw",
                    100.0 * tolerance
                );
                if approach {
                    let _ = writeln!(
                        t,
                        "# Approach: close at v_max until the grains push back with half of P.\n\
                         variable tvz equal -v_vmax\n\
                         fix approach all halt 1 v_pw >= {:?} error continue\nrun {} post no\nunfix approach\n\
                         variable tvz equal -v_close\n\
                         if \"$(v_pw) < {:?}\" then \"print 'fivefold export: compaction stalled in the approach'\" \"quit 1\"",
                        0.5 * servo.pressure,
                        max_steps.saturating_sub(done),
                        0.5 * servo.pressure
                    );
                }
                let _ = writeln!(
                    t,
                    "variable good equal 0\nvariable cw{k} loop {nwin}\nlabel compact{k}\n\
                     variable next equal (floor(step/{window_steps})+1)*{window_steps}\nrun ${{next}} upto post no\n\
                     if \"$(abs(f_window-v_P)) <= {:?}\" then \"variable good equal $(v_good+1)\" else \"variable good equal 0\"\n\
                     if \"${{good}} >= 2\" then \"jump SELF compacted{k}\"\nnext cw{k}\njump SELF compact{k}\n\
                     print \"fivefold export: compaction did not reach P within the step cap\"\nquit 1\nlabel compacted{k}\n\
                     print \"fivefold export: compacted at step $(step), P_w window mean $(f_window) Pa\"\nunfix window",
                    tolerance * servo.pressure
                );
            }
            Stage::Shear {
                strain,
                velocity,
                max_speed,
            } => {
                let _ = writeln!(
                    t,
                    "# ---- stage {k}: shear at v = {velocity:?} m/s to γ = {strain:?} (plain servo law)\n\
                     variable stage equal 1\nvariable vmax equal {max_speed:?}\nvariable floor equal 0\nvariable tvy equal {velocity:?}"
                );
                if first && done > 0 {
                    let _ = writeln!(
                        t,
                        "variable h0 equal {:?}\nvariable t0 equal {:?}\nvariable nsh equal {}",
                        state.shear_height,
                        state.shear_start_time,
                        state.stage_total.saturating_sub(done)
                    );
                } else if first {
                    let h0 = crate::observe::observe(w, state.servo_plate).2;
                    let _ = writeln!(
                        t,
                        "variable h0 equal {h0:?}\nvariable t0 equal {:?}\nvariable nsh equal ceil({strain:?}*v_h0/({velocity:?}*{:?}))",
                        w.time, w.dt
                    );
                } else {
                    let _ = writeln!(
                        t,
                        "variable h0 equal $(v_h)\nvariable t0 equal $(time)\nvariable nsh equal ceil({strain:?}*v_h0/({velocity:?}*{:?}))",
                        w.dt
                    );
                }
                let _ = writeln!(
                    t,
                    "variable strain equal {velocity:?}*(time-v_t0)/v_h0\nrun ${{nsh}}"
                );
            }
            Stage::Free { steps } => {
                let _ = writeln!(
                    t,
                    "# ---- stage {k}: free run\nvariable stage equal 2\nvariable strain equal 0\nrun {}",
                    steps.saturating_sub(done)
                );
            }
            Stage::ShearCompaction { .. } => {}
        }
    }
}

/// The README of the export folder.
pub fn readme(state: &RunState, departures: &[String]) -> String {
    let mut t = String::new();
    let (lo, hi) = z_bounds(&state.world);
    let _ = writeln!(
        t,
        "# LAMMPS run of `{}` exported by fivefold\n\n\
         State at step {} (t = {:e} s): {} grains, {} plate spheres, box z {lo:.4} … {hi:.4} m (shrink-wrapped).\n\n\
         ## Run\n\n```sh\nmpirun -np N lmp -in in.fivefold      # N ranks; LAMMPS with GRANULAR (tested: 22 Jul 2025)\n```\n\n\
         Ranks: the cost per step goes as grains / ranks; keep at least about 10,000 grains per rank.\n\
         The run stops with status 1 when compaction stalls (the log says so).\n\n\
         Files: `data.fivefold` (atoms: id type diameter density x y z; velocities with spins),\n\
         `in.fivefold` (the deck), `scene.toml` (the scene; analysis takes its material from it).\n\
         Types: 1 grains, 2 bottom plate, 3 top plate (glued spheres, moved by `fix move`).\n\n\
         ## Bring the results back\n\n\
         The run writes into this folder: `timeseries.csv` (the columns of fivefold's time series,\n\
         with stage and strain), `dump.<step>.txt` dumps, `restart.*.lmp`, `final.restart`, `final.data`.\n\n\
         ```sh\nfivefold analyze .   --out analysis\nfivefold tessellate dump.<step>.txt --out tess\nfivefold render .    --out frames\n```\n\n\
         ## Where LAMMPS differs from fivefold\n",
        state.scene_file,
        state.world.step,
        state.world.time,
        state.world.n_free,
        state.world.pos.len() - state.world.n_free
    );
    for d in departures {
        let _ = writeln!(t, "- {d}");
    }
    t
}

/// LAMMPS's `processors` grid for a box with these periodic axes: `*` on the periodic ones and
/// 1 on the bounded ones, or `None` (LAMMPS's own choice) when no axis is periodic.
pub fn processor_grid(periodic: [bool; 3]) -> Option<String> {
    periodic.iter().any(|&p| p).then(|| {
        periodic
            .iter()
            .map(|&p| if p { "*" } else { "1" })
            .collect::<Vec<_>>()
            .join(" ")
    })
}

#[cfg(test)]
mod tests {
    use crate::export::export_lammps;
    use crate::scene::Scene;

    const SMOKE: &str = include_str!("../../configs/smoke.toml");

    fn export(text: &str) -> Result<super::super::LammpsExport, String> {
        let scene = Scene::parse(text, "s.toml").map_err(|e| e.to_string())?;
        let state = crate::run::start(&scene, "s.toml", text).unwrap().0;
        export_lammps(&state).map_err(|e| e.to_string())
    }

    fn file<'a>(e: &'a super::super::LammpsExport, name: &str) -> &'a str {
        &e.files.iter().find(|f| f.0 == name).unwrap().1
    }

    #[test]
    fn smoke_deck_has_the_law_the_servo_the_stages_and_the_series_columns() {
        let e = export(SMOKE).unwrap();
        let deck = file(&e, "in.fivefold");
        let title = format!("title \"{}\"", crate::observe::series_header().join(","));
        assert!(deck.contains(&title), "fix print columns");
        assert!(
            deck.contains("pair_coeff * * hertz/material 10000000.0 0.9 0.15 tangential mindlin")
        );
        assert!(deck.contains("damping coeff_restitution limit_damping"));
        assert!(deck.contains("fix movetop top move variable NULL NULL NULL v_tvx v_tvy v_tvz"));
        assert!(deck.contains("variable P equal 5000.0"));
        assert!(deck.contains("fix approach all halt 1 v_pw >= 2500.0"));
        // Compaction first, then shear at the scene's speed to its strain.
        let c = deck.find("stage 0: compaction").unwrap();
        let s = deck
            .find("stage 1: shear at v = 0.5 m/s to γ = 5.0")
            .unwrap();
        assert!(c < s);
        let data = file(&e, "data.fivefold");
        assert!(data.contains("1408 atoms\n3 atom types"));
        assert_eq!(
            data.lines()
                .filter(|l| l.split_whitespace().nth(1) == Some("3"))
                .count(),
            154
        );
        assert_eq!(file(&e, "scene.toml"), SMOKE);
        assert!(file(&e, "README.md").contains("mpirun -np N lmp -in in.fivefold"));
        assert!(e.departures.iter().any(|d| d.starts_with("Coulomb cap")));
    }

    #[test]
    fn a_stored_scene_that_no_longer_parses_is_named_among_the_departures() {
        let scene = Scene::parse(SMOKE, "s.toml").unwrap();
        let mut state = crate::run::start(&scene, "s.toml", SMOKE).unwrap().0;
        assert!(
            !super::departures(&state)
                .iter()
                .any(|d| d.contains("no longer parses"))
        );
        state.scene_text = "[output]\ntimeseries_every = \"often\"\n".into();
        let e = export_lammps(&state).unwrap();
        let said = e.departures.iter().find(|d| d.contains("no longer parses"));
        assert!(
            said.is_some_and(|d| d.contains("timeseries_every")),
            "{said:?}"
        );
        // The schema's default interval (200 steps), said rather than guessed.
        assert!(file(&e, "in.fivefold").contains("fix series all print 200 "));
    }

    #[test]
    fn ranks_split_only_the_periodic_axes() {
        assert_eq!(
            super::processor_grid([true, true, false]).as_deref(),
            Some("* * 1")
        );
        assert_eq!(
            super::processor_grid([false, true, false]).as_deref(),
            Some("1 * 1")
        );
        assert_eq!(super::processor_grid([false; 3]), None);
        assert_eq!(super::processor_grid([true; 3]).as_deref(), Some("* * *"));
    }

    #[test]
    fn what_the_deck_cannot_carry_is_refused_by_name() {
        let (head, tail) = SMOKE.split_once("[shear]").unwrap();
        let output = &tail[tail.find("[output]").unwrap()..];
        let flat = format!("{head}[time]\nduration = 0.01\n{output}")
            .replace("kind = \"rough\"", "kind = \"flat\"");
        let err = export(&flat).unwrap_err();
        assert!(err.contains("flat plane walls"), "{err}");
        let with = SMOKE.replace("strain = 5.0", "strain = 5.0\nstart = \"with_compaction\"");
        let err = export(&with).unwrap_err();
        assert!(err.contains("with_compaction"), "{err}");
    }
}
