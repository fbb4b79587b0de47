//! `fivefold bench`: benchmarks that print figures (speed targets are checked here, never by
//! timed tests).

use crate::dem::material::sphere_volume;
use crate::dem::packing::{bidisperse_radii, random_sequential, sample_normal};
use crate::dem::{Domain, Material, World};
use anyhow::{Context, Result, bail};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Which benchmark: `engine` (periodic box), `scaling` (a `--grains` box against a 2e4 one,
    /// interleaved, 2 threads, `--steps` a round), `shear` (paper-size sheared cell), `tess`
    /// (tessellation), `voro` (`fivefold tessellate` against `voro++` on one CPU, whole processes,
    /// `--rounds` in turn), `render` (the explorer's pictures; `--steps` into the default scene).
    #[arg(default_value = "engine")]
    pub which: String,
    /// Steps to time per thread count.
    #[arg(long, default_value_t = 400)]
    pub steps: u64,
    /// Number of grains.
    #[arg(long, default_value_t = 18_000)]
    pub grains: usize,
    /// Checkpoint of a sheared run (the `shear` benchmark); default out/paper/checkpoint.bin.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// A one-frame LAMMPS/LIGGGHTS dump (the `voro` benchmark); default the paper run's
    /// checkpoint, written as a dump.
    #[arg(long)]
    pub dump: Option<PathBuf>,
    /// Rounds of each program (the `voro` benchmark).
    #[arg(long, default_value_t = 20)]
    pub rounds: usize,
}

/// `fivefold bench WHICH`.
pub fn run(a: &BenchArgs) -> Result<()> {
    match a.which.as_str() {
        "engine" => engine(a.steps, a.grains),
        "shear" => shear(
            a.steps,
            a.checkpoint
                .as_deref()
                .unwrap_or(Path::new("out/paper/checkpoint.bin")),
        ),
        "scaling" => super::bench_scaling::scaling(a.steps, a.grains),
        "tess" => tess_bench(a.grains),
        "voro" => super::bench_voro::voro(a.dump.as_deref(), a.rounds),
        #[cfg(feature = "render")]
        "render" => render_bench(a.steps),
        other => {
            bail!("unknown benchmark `{other}` (known: engine, scaling, shear, tess, voro, render)")
        }
    }
}

/// Times `steps` steps of clones of `world` on 1 and 2 threads; prints particle-steps/s.
fn time_threads(label: &str, world: World, steps: u64, shake: Option<f64>) -> Result<()> {
    println!(
        "{label}: lane pair loop on {}",
        crate::dem::world::lane_instructions()
    );
    // The 1-thread run steps a copy, the 2-thread run the original: one state fewer in memory,
    // and only the final positions are kept for the comparison.
    let mut finals = vec![];
    let mut original = Some(world);
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let w = match (threads, original.take()) {
            (1, Some(o)) => {
                let c = o.clone();
                original = Some(o);
                c
            }
            (_, Some(o)) => o,
            _ => bail!("no state left to time"),
        };
        let (rate, pos) = pool.install(|| -> Result<(f64, Vec<DVec3>)> {
            let mut w = w;
            let t_ready = Instant::now();
            w.after_load();
            w.step()?;
            eprintln!(
                "{label}: {threads} thread(s): workspace and first step {:.2} s",
                t_ready.elapsed().as_secs_f64()
            );
            // Warm-up (first neighbour build, page faults).
            for _ in 1..20 {
                w.step()?;
            }
            w.reset_stage_times();
            let builds0 = w.nlist.builds;
            // Three consecutive thirds, each timed: the machine is shared, so the spread of
            // the thirds (min–max) is printed beside the whole run's figure.
            let third = (steps / 3).max(1);
            let starts: Vec<u64> = (0..3).map(|t| t * third).filter(|&k| k < steps).collect();
            let mut thirds = Vec::with_capacity(3);
            let t0 = Instant::now();
            for (n, &k) in starts.iter().enumerate() {
                thirds.push((Instant::now(), k));
                let end = starts.get(n + 1).copied().unwrap_or(steps);
                advance_shaken(&mut w, k..end, shake)?;
            }
            let wall = t0.elapsed().as_secs_f64();
            let rate = w.len() as f64 * steps as f64 / wall;
            let mut part_rates: Vec<f64> = thirds
                .iter()
                .enumerate()
                .map(|(n, &(t, k))| {
                    let (t_end, k_end) = thirds.get(n + 1).copied().unwrap_or((Instant::now(), steps));
                    w.len() as f64 * (k_end - k) as f64 / (t_end - t).as_secs_f64()
                })
                .collect();
            part_rates.sort_by(f64::total_cmp);
            println!(
                "{label}: {threads} thread(s): {steps} steps of {} spheres in {wall:.2} s → {:.2} M particle-steps/s (thirds {:.2}–{:.2} M; {} neighbour rebuilds, {:.1} contacts and {:.1} listed pairs per grain)",
                w.len(),
                rate / 1e6,
                part_rates[0] / 1e6,
                part_rates[part_rates.len() - 1] / 1e6,
                w.nlist.builds - builds0,
                2.0 * w.last_contacts as f64 / w.n_free as f64,
                2.0 * w.nlist.pairs.len() as f64 / w.n_free as f64
            );
            let st = w.stage_times;
            let share = |d: std::time::Duration| 100.0 * d.as_secs_f64() / st.total().as_secs_f64();
            println!(
                "{label}: {threads} thread(s): time in pairs {:.0} %, merge {:.0} %, neighbour rebuilds {:.0} %, integration {:.0} %",
                share(st.pairs),
                share(st.merge),
                share(st.neighbors),
                share(st.integrate)
            );
            Ok((rate, w.pos))
        })?;
        finals.push((rate, pos));
    }
    let same = finals[0].1 == finals[1].1;
    println!(
        "{label}: speed-up 1 → 2 threads ×{:.2}; final states bitwise identical: {same}",
        finals[1].0 / finals[0].0
    );
    if let Some(m) = crate::cputime::peak_memory_mib() {
        println!("{label}: peak resident memory {m:.0} MiB");
    }
    Ok(())
}

/// The r.m.s. speed the benchmark box is shaken at, m/s.
pub(super) const SHAKE_SPEED: f64 = 0.1;

/// The timed steps `ks` (counted from 0); with `shake`, after every 50th the grains' r.m.s.
/// speed is set back to it. The steps between are run at once, as a run between outputs is.
pub(super) fn advance_shaken(
    w: &mut World,
    ks: std::ops::Range<u64>,
    shake: Option<f64>,
) -> Result<()> {
    let mut k = ks.start;
    while k < ks.end {
        let last = match shake {
            Some(_) => k.next_multiple_of(50).min(ks.end - 1),
            None => ks.end - 1,
        };
        w.advance(last - k + 1)?;
        if let Some(v) = shake
            && last.is_multiple_of(50)
        {
            thermostat(w, v);
        }
        k = last + 1;
    }
    Ok(())
}

/// Rescales grain velocities to r.m.s. `v` (keeps a shaken box shaken).
fn thermostat(w: &mut World, v: f64) {
    let n = w.n_free;
    let rms = rms_speed(w);
    if rms > 0.0 {
        let f = v / rms;
        for i in 0..n {
            w.vel[i] *= f;
        }
    }
}

/// R.m.s. speed of the grains.
fn rms_speed(w: &World) -> f64 {
    let n = w.n_free;
    ((0..n).map(|i| w.vel[i].length_squared()).sum::<f64>() / n as f64).sqrt()
}

/// Largest box built by compression; bigger boxes are copies of one of at most this size.
const MAX_BUILT_BOX: usize = 25_000;

/// A dense (φ ≈ 0.6), shaken, periodic box of about `grains` bi-disperse seed grains. Up to
/// [`MAX_BUILT_BOX`] grains it is built by compression ([`compressed_box`]); beyond, one such box
/// of `grains / k³` grains is built and copied k × k × k times, which keeps the set-up linear in
/// N and short (the copies are exact, the box being periodic on every axis). Either way the
/// grains then get fresh Gaussian velocities ([`tiled`]). Returns the box and how it was made.
pub fn dense_box(grains: usize) -> Result<(World, String)> {
    let k = copies_per_axis(grains);
    let base_grains = (grains as f64 / (k * k * k) as f64).round().max(1.0) as usize;
    let t = Instant::now();
    let base = compressed_box(base_grains)?;
    let t_base = t.elapsed().as_secs_f64();
    let t = Instant::now();
    // Even one copy takes fresh velocities, so that boxes of every size start alike.
    let w = tiled(&base, k);
    let how = if k == 1 {
        format!(
            "built by compression in {t_base:.1} s; fresh velocities and the first neighbour build {:.1} s",
            t.elapsed().as_secs_f64()
        )
    } else {
        format!(
            "{k}×{k}×{k} copies of a {base_grains}-grain box built by compression in {t_base:.1} s; copying and the first neighbour build {:.1} s",
            t.elapsed().as_secs_f64()
        )
    };
    Ok((w, how))
}

/// The fewest copies per axis k such that a box of `grains / k³` grains can be compressed.
fn copies_per_axis(grains: usize) -> usize {
    (1..)
        .find(|&k: &usize| grains.div_ceil(k * k * k) <= MAX_BUILT_BOX)
        .unwrap_or(1)
}

/// `k³` copies of the periodic box `base`, side by side (tangential springs start empty). The
/// velocities are drawn afresh (Gaussian, the base's r.m.s.), so that the copies do not move
/// alike and the fastest grain, which sets how often the neighbour list is rebuilt, is the
/// fastest of N grains, not of the base's.
fn tiled(base: &World, k: usize) -> World {
    let l = base.domain.length();
    let domain = Domain {
        lo: base.domain.lo,
        hi: base.domain.lo + l * k as f64,
        periodic: [true; 3],
    };
    let mut w = World::new(domain, base.material, base.dt, base.nlist.skin);
    w.rayleigh_time = base.rayleigh_time;
    // Per component: the r.m.s. speed over √3.
    let rms = rms_speed(base) / 3f64.sqrt();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for c in 0..k * k * k {
        let shift = DVec3::new((c % k) as f64, ((c / k) % k) as f64, (c / (k * k)) as f64) * l;
        for i in 0..base.n_free {
            let v = DVec3::new(
                sample_normal(&mut rng),
                sample_normal(&mut rng),
                sample_normal(&mut rng),
            ) * rms;
            w.add_grain(base.pos[i] + shift, v, base.omega[i], base.radius[i]);
        }
    }
    w.prepare();
    w
}

/// A dense (φ ≈ 0.6), shaken, periodic box of bi-disperse seed grains, built by random insertion
/// at φ = 0.3 and slow affine compression with dissipation (about 2,300 steps).
fn compressed_box(grains: usize) -> Result<World> {
    let m = Material::SEED;
    let rs = 0.0035;
    let radii = bidisperse_radii(grains, rs, 1.3, 0.5, 1);
    let solid: f64 = radii.iter().map(|&r| sphere_volume(r)).sum();
    let side = (solid / 0.3).cbrt();
    let domain = Domain {
        lo: DVec3::ZERO,
        hi: DVec3::splat(side),
        periodic: [true; 3],
    };
    let pos = random_sequential(&domain, domain.lo, domain.hi, &radii, 1, 100_000)?;
    let ts = crate::dem::stability::choose_time_step(None, 0.2, rs, 1.3 * rs, &m, 1.0)?;
    let mut w = World::new(domain, m, ts.dt, 0.2 * rs);
    w.rayleigh_time = ts.rayleigh_time;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    for (p, &r) in pos.iter().zip(&radii) {
        w.add_grain(
            *p,
            DVec3::new(
                rng.gen_range(-0.1..0.1),
                rng.gen_range(-0.1..0.1),
                rng.gen_range(-0.1..0.1),
            ),
            DVec3::ZERO,
            r,
        );
    }
    w.prepare();
    let target = (solid / 0.6).cbrt();
    let factor: f64 = 0.999;
    while w.domain.hi.x > target {
        let f = factor.max(target / w.domain.hi.x);
        w.domain.hi *= f;
        for p in &mut w.pos {
            *p *= f;
        }
        w.rebuild_neighbors();
        w.advance(10)?;
        thermostat(&mut w, 0.05);
    }
    Ok(w)
}

fn engine(steps: u64, grains: usize) -> Result<()> {
    let t = Instant::now();
    let (w, how) = dense_box(grains)?;
    eprintln!(
        "engine: box ready to step in {:.1} s ({how})",
        t.elapsed().as_secs_f64()
    );
    let solid: f64 = w.radius.iter().map(|&r| sphere_volume(r)).sum();
    let l = w.domain.length();
    println!(
        "engine: periodic box, {} grains, φ = {:.3}, dt = {:.2e} s, shaken at {SHAKE_SPEED} m/s r.m.s.",
        w.n_free,
        solid / (l.x * l.y * l.z),
        w.dt
    );
    time_threads("engine", w, steps, Some(SHAKE_SPEED))
}

/// Time step of the shear benchmark: the one its target was set for.
const BENCH_SHEAR_DT: f64 = 5e-6;

fn shear(steps: u64, checkpoint: &Path) -> Result<()> {
    let s = crate::run::resume(checkpoint).with_context(|| {
        format!("the shear benchmark needs a sheared state: run `fivefold run configs/paper.toml` first (looked for {})", checkpoint.display())
    })?;
    let (p, tau, h, phi) = crate::run::observe(&s.world, s.servo_plate);
    println!(
        "shear: {} grains + {} plate spheres, dt = {:.2e} s, H = {h:.4} m, φ = {phi:.3}, P_w = {p:.0} Pa, μ_eff = {:.3}",
        s.world.n_free,
        s.world.len() - s.world.n_free,
        s.world.dt,
        tau / p.max(1e-30)
    );
    let mut w = s.world;
    // The benchmark's stated condition (issue #3): dt = 5 µs, whatever dt the run used.
    let dt = std::env::var("FIVEFOLD_BENCH_DT")
        .ok()
        .map(|v| match v.parse::<f64>() {
            Ok(dt) if dt.is_finite() && dt > 0.0 => Ok(dt),
            _ => Err(anyhow::anyhow!(
                "FIVEFOLD_BENCH_DT = `{v}`: expected a time step in seconds, finite and > 0"
            )),
        })
        .transpose()?
        .unwrap_or(BENCH_SHEAR_DT);
    if dt != w.dt {
        println!(
            "shear: timed at dt = {dt:.2e} s (the run used {:.2e} s; FIVEFOLD_BENCH_DT overrides)",
            w.dt
        );
        w.dt = dt;
    }
    if let Some(share) = std::env::var("FIVEFOLD_BENCH_SKIN")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
    {
        let d_min = 2.0 * w.radius.iter().cloned().fold(f64::INFINITY, f64::min);
        w.nlist.skin = share * d_min;
        w.rebuild_neighbors();
        println!("shear: skin set to {share} d_min");
    }
    let copy = w.clone();
    time_threads("shear", w, steps, None)?;
    compare_kernels("shear", copy.clone(), steps)?;
    compare_batched("shear", copy, steps)
}

/// Steps run one at a time against the same steps run at once (`World::advance`, which gives
/// each step's gather the next step's drift), on 1 and 2 threads, interleaved (5 rounds of
/// `steps / 2` steps from the same state): median rates, the median ratio and its range.
fn compare_batched(label: &str, world: World, steps: u64) -> Result<()> {
    for threads in [1, 2] {
        compare_batched_on(label, &world, steps, threads)?;
    }
    Ok(())
}

fn compare_batched_on(label: &str, world: &World, steps: u64, threads: usize) -> Result<()> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let steps = (steps / 2).max(2);
    let mut rates = [Vec::new(), Vec::new()];
    let mut finals: [Option<(Vec<DVec3>, Vec<DVec3>)>; 2] = [None, None];
    pool.install(|| -> Result<()> {
        for _ in 0..5 {
            for (k, at_once) in [false, true].into_iter().enumerate() {
                let mut w = world.clone();
                w.after_load();
                w.step()?;
                let t0 = Instant::now();
                if at_once {
                    w.advance(steps)?;
                } else {
                    for _ in 0..steps {
                        w.step()?;
                    }
                }
                rates[k].push(w.len() as f64 * steps as f64 / t0.elapsed().as_secs_f64());
                finals[k] = Some((w.pos, w.vel));
            }
        }
        Ok(())
    })?;
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut ratios: Vec<f64> = rates[1].iter().zip(&rates[0]).map(|(a, b)| a / b).collect();
    ratios.sort_by(f64::total_cmp);
    println!(
        "{label}: {threads} thread(s), 5 interleaved rounds: one step at a time {:.2} M, {steps} steps at once {:.2} M particle-steps/s (median); ratio ×{:.3} (range {:.3}–{:.3}); final states bitwise identical: {}",
        median(&rates[0]) / 1e6,
        median(&rates[1]) / 1e6,
        median(&ratios),
        ratios[0],
        ratios[ratios.len() - 1],
        finals[0] == finals[1]
    );
    Ok(())
}

/// The lane-wise and the scalar pair loop on 1 thread, interleaved (5 rounds of `steps / 2`
/// steps each, from the same state): the best rate of each and their ratio.
fn compare_kernels(label: &str, world: World, steps: u64) -> Result<()> {
    use crate::dem::world::PairKernel;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let steps = (steps / 2).max(1);
    let mut best = [0.0f64; 2];
    let mut finals: [Option<Vec<DVec3>>; 2] = [None, None];
    pool.install(|| -> Result<()> {
        for _ in 0..5 {
            for (k, kernel) in [PairKernel::Lanes, PairKernel::Scalar]
                .into_iter()
                .enumerate()
            {
                let mut w = world.clone();
                w.kernel = kernel;
                w.after_load();
                w.step()?;
                let t0 = Instant::now();
                w.advance(steps)?;
                let rate = w.len() as f64 * steps as f64 / t0.elapsed().as_secs_f64();
                best[k] = best[k].max(rate);
                finals[k] = Some(w.pos);
            }
        }
        Ok(())
    })?;
    println!(
        "{label}: pair loop, 1 thread, best of 5 interleaved: lanes {:.2} M, scalar {:.2} M particle-steps/s (×{:.2}); final states bitwise identical: {}",
        best[0] / 1e6,
        best[1] / 1e6,
        best[0] / best[1],
        finals[0] == finals[1]
    );
    Ok(())
}

/// Best of five wall times (s) of `f` on a pool of `threads` threads.
fn best_of_5(threads: usize, f: impl Fn() -> Result<()> + Sync) -> Result<f64> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| {
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t0 = Instant::now();
            f()?;
            best = best.min(t0.elapsed().as_secs_f64());
        }
        Ok(best)
    })
}

fn tess_bench(grains: usize) -> Result<()> {
    let filters = crate::tess::Filters::default();
    // The seed's own case when a paper run exists: x, y periodic, z bounded, plates included.
    if let Ok(s) = crate::run::resume(Path::new("out/paper/checkpoint.bin")) {
        let snap = s.snapshot();
        for threads in [1usize, 2] {
            let best = best_of_5(threads, || {
                std::hint::black_box(crate::analysis::grain::tessellation(&snap, &filters)?);
                Ok(())
            })?;
            println!(
                "tess: paper cell ({} spheres, x/y periodic, z bounded, plates included), {threads} thread(s): best of 5 {:.1} ms",
                snap.len(),
                best * 1e3
            );
        }
    }
    let (w, _) = dense_box(grains)?;
    let pos: Vec<[f64; 3]> = w.pos.iter().map(|p| p.to_array()).collect();
    let input = crate::tess::TessInput {
        positions: &pos,
        radii: &w.radius,
        lo: w.domain.lo.to_array(),
        hi: w.domain.hi.to_array(),
        periodic: w.domain.periodic,
    };
    for threads in [1usize, 2] {
        let best = best_of_5(threads, || {
            std::hint::black_box(crate::tess::tessellate(&input, &filters)?);
            Ok(())
        })?;
        println!(
            "tess: {} cells, {threads} thread(s): best of 5 {:.1} ms",
            pos.len(),
            best * 1e3
        );
    }
    Ok(())
}

/// The explorer's pictures of the default scene (LFFS colours, strong network, after `steps`
/// steps) at its view sizes, drawn and read back on the first adapter (lavapipe without a GPU):
/// median of 20 after 3 warm-ups, and the view's preparation (colour values, network).
#[cfg(feature = "render")]
fn render_bench(steps: u64) -> Result<()> {
    use crate::render::view::{ColorBy, ViewOptions, build_view, quantile};
    let scene = crate::scene::Scene::parse(crate::scene::DEFAULT_SCENE, "default.toml")?;
    let (mut state, _) = crate::run::start(&scene, "default.toml", crate::scene::DEFAULT_SCENE)?;
    for _ in 0..steps.min(20_000) {
        if !state.advance()? {
            break;
        }
    }
    let snap = state.snapshot();
    let opts = ViewOptions {
        color_by: ColorBy::Lffs,
        show_strong: true,
        ..ViewOptions::default()
    };
    let median = |v: Vec<f64>| quantile(&v, 0.5);
    let t = (0..5)
        .map(|_| {
            let t0 = Instant::now();
            std::hint::black_box(build_view(&snap, &opts));
            t0.elapsed().as_secs_f64()
        })
        .collect();
    println!(
        "render: view of step {} ({} spheres): colour values and network in {:.1} ms",
        snap.step,
        snap.len(),
        median(t) * 1e3
    );
    let view = build_view(&snap, &opts);
    let mut frame = view.frame(&opts, view.default_camera());
    frame.colorbar = None;
    let mut r = crate::render::Renderer::new_headless()?;
    for (w, h, samples, what) in [
        (980, 717, 1, "live picture, one sample"),
        (490, 358, 1, "camera moving, half resolution"),
        (
            980,
            717,
            crate::render::MSAA_SAMPLES,
            "still picture, 4× MSAA",
        ),
    ] {
        let mut t = Vec::new();
        let mut cpu0 = None;
        for k in 0..23 {
            if k == 3 {
                cpu0 = crate::cputime::process_cpu_ns();
            }
            let t0 = Instant::now();
            std::hint::black_box(r.render_rgba_samples(&frame, w, h, samples)?);
            if k >= 3 {
                t.push(t0.elapsed().as_secs_f64());
            }
        }
        // CPU of all threads (the rasterizer's included): what a picture takes from the
        // simulation on a machine without a GPU.
        let cpu = match (cpu0, crate::cputime::process_cpu_ns()) {
            (Some(a), Some(b)) => {
                format!(
                    ", {:.1} ms of CPU",
                    b.saturating_sub(a) as f64 * 1e-6 / t.len() as f64
                )
            }
            _ => String::new(),
        };
        let st = r.last_stats();
        println!(
            "render: {w}×{h}, {what}: {:.1} ms a picture{cpu} ({} spheres and {} links after culling, {:.1} ms of it preparing instances; {})",
            median(t) * 1e3,
            st.spheres,
            st.links,
            st.prep_micros as f64 * 1e-3,
            r.adapter_info()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The copies are exact: k³ times the grains, the box k times longer on each axis, and
    /// every contact of the base found again in each copy (across the copies' faces too); the
    /// velocities are fresh, at the base's r.m.s.
    #[test]
    fn a_box_of_copies_has_the_base_contacts_in_every_copy() {
        let base = compressed_box(600).unwrap();
        let k = 2;
        let w = tiled(&base, k);
        assert_eq!(w.n_free, 8 * base.n_free);
        assert_eq!(w.domain.length(), base.domain.length() * 2.0);
        assert!(base.last_contacts > base.n_free, "a dense base");
        assert_eq!(w.last_contacts, 8 * base.last_contacts);
        let (a, b) = (rms_speed(&base), rms_speed(&w));
        assert!((b / a - 1.0).abs() < 0.1, "r.m.s. {a} against {b}");
        assert_ne!(w.vel[0], base.vel[0], "fresh velocities");
        // The size rule: 1e6 grains are 4³ copies of 15,625.
        let k = copies_per_axis(1_000_000);
        assert_eq!((k, 1_000_000 / (k * k * k)), (4, 15_625));
    }
}
