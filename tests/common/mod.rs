//! Shared helpers of the integration tests. Naming the plugin crates links their registrations
//! into every test binary that includes this module (NOTES.md: an unnamed crate is not linked).

#![allow(dead_code)]

use proppant_geos as _;
use proppant_template as _;

use std::path::{Path, PathBuf};

/// Repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A path under tests/.
pub fn tests_dir() -> PathBuf {
    root().join("tests")
}

/// A scene from text with overrides, validated.
pub fn scene(text: &str, sets: &[&str]) -> proppant::scene::Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    proppant::scene::Scene::from_str_with(text, &sets, Path::new(".")).expect("valid scene")
}

/// The minimal valid scene text.
pub fn base_scene() -> String {
    std::fs::read_to_string(tests_dir().join("scenes/base.toml")).expect("tests/scenes/base.toml")
}

/// An embedded paper scene on the tests' 60 x 20 mesh, with overrides.
pub fn paper_scene(name: &str, extra: &[&str]) -> proppant::scene::Scene {
    let mut sets: Vec<String> = vec!["grid.nx=60".into(), "grid.ny=20".into()];
    sets.extend(extra.iter().map(|s| s.to_string()));
    proppant::paper::scene(name, &sets).unwrap()
}
