use fivefold::run::RunState;
use fivefold::scene::{DEFAULT_SCENE, Scene};
use fivefold::snapshot::Snapshot;
use std::sync::OnceLock;

/// The default scene `steps` steps in.
pub fn default_state(steps: u64) -> RunState {
    let scene = Scene::parse(DEFAULT_SCENE, "default.toml").unwrap();
    let (mut s, _) = fivefold::run::start(&scene, "default.toml", DEFAULT_SCENE).unwrap();
    for _ in 0..steps {
        s.advance().unwrap();
    }
    s
}

/// The default scene 300 steps in (computed once per test binary).
pub fn snapshot_300() -> &'static Snapshot {
    static S: OnceLock<Snapshot> = OnceLock::new();
    S.get_or_init(|| default_state(300).snapshot())
}

/// One headless renderer per test (wgpu devices are cheap on lavapipe).
pub fn renderer() -> fivefold::render::Renderer {
    fivefold::render::Renderer::new_headless().expect("a wgpu adapter (lavapipe is enough)")
}
