//! Helpers for the workspace's end-to-end tests: where the assets are, flying a scene, and
//! comparing pictures with their goldens ([`snapshot`]), and OctoMap's side of the map tests
//! ([`octomap`]).

pub mod octomap;
pub mod snapshot;

use std::path::{Path, PathBuf};

use app::{run_scene, Run, RunOptions};
use link::Scene;

/// `assets/scenes/NAME.toml` in this workspace.
pub fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes").join(format!("{name}.toml"))
}

/// Loads and flies a scene headless with `options`.
pub fn fly_with(name: &str, options: RunOptions) -> Run {
    let path = scene_path(name);
    let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    run_scene(&scene, &path, &options).unwrap_or_else(|e| panic!("{e:#}"))
}

/// Loads and flies a scene headless as written.
pub fn fly(name: &str) -> Run {
    fly_with(name, RunOptions::default())
}
