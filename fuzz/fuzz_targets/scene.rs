#![no_main]
//! The scene parser (and, for small scenes, the world builder) must turn every
//! input into a scene or an error value.

use fivefold::scene::Scene;
use libfuzzer_sys::fuzz_target;

/// Builds only scenes that are cheap to build, so that executions stay fast:
/// at most 2,000 grains, at most the default 20,000 insertion attempts per grain, and a domain
/// (and insertion region) at most 100 smallest diameters along each edge.
fn cheap_to_build(s: &Scene) -> bool {
    let g = &s.grains;
    let count = g.generate.as_ref().map_or(0, |g| g.count) + g.list.len();
    if count > 2000 {
        return false;
    }
    // A lower bound on the smallest diameter.
    let mut d_min = g
        .list
        .iter()
        .map(|g| 2.0 * g.radius)
        .fold(f64::INFINITY, f64::min);
    if let Some(gen_) = &g.generate {
        if gen_.attempts > 20_000 {
            return false;
        }
        d_min = d_min.min(gen_.diameter / gen_.size_ratio);
    }
    if !(d_min.is_finite() && d_min > 0.0) {
        return false;
    }
    let small = |len: f64| len.abs() / d_min <= 100.0;
    if !s.domain.size.iter().all(|&l| small(l)) {
        return false;
    }
    if let Some(gen_) = &g.generate {
        let lo = gen_.region_lo.unwrap_or(s.domain.origin);
        let hi = gen_.region_hi.unwrap_or([
            s.domain.origin[0] + s.domain.size[0],
            s.domain.origin[1] + s.domain.size[1],
            s.domain.origin[2] + s.domain.size[2],
        ]);
        if !(0..3).all(|k| small(hi[k] - lo[k])) {
            return false;
        }
    }
    true
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(scene) = Scene::parse(text, "fuzz.toml") else {
        return;
    };
    if cheap_to_build(&scene) {
        let _ = scene.build("fuzz.toml");
    }
});
