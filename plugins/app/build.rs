//! Links every plugin crate: finds the crates under plugins/ that depend on `proppant` (all but
//! this one), fails the build when one of them is not a dependency in this crate's Cargo.toml,
//! and writes `$OUT_DIR/plugins.rs` with one `use crate_name as _;` per plugin, which
//! `src/lib.rs` includes. Naming a crate is what links its closure registrations (a crate that
//! nothing names is left out of the binary, and its closures would silently vanish). The
//! rerun-if-changed paths are relative to this crate, so the check reruns in a copied or moved
//! checkout too; a missing link is a `cargo::error`, which stops the build.

use std::path::{Path, PathBuf};

/// The value of `key = "..."` on a line of `[package]` (the first such line).
fn package_field(manifest: &str, key: &str) -> Option<String> {
    let mut in_package = false;
    for line in manifest.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            in_package = line == "[package]";
            continue;
        }
        if in_package && let Some(rest) = line.strip_prefix(key) {
            let rest = rest.trim_start();
            if let Some(v) = rest.strip_prefix('=') {
                return Some(v.trim().trim_matches('"').to_string());
            }
        }
    }
    None
}

/// Whether a manifest lists `name` among its dependencies (a line `name = ...`).
fn depends_on(manifest: &str, name: &str) -> bool {
    let mut in_deps = false;
    for line in manifest.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            in_deps = line == "[dependencies]";
            continue;
        }
        if in_deps
            && line
                .strip_prefix(name)
                .is_some_and(|r| r.trim_start().starts_with('='))
        {
            return true;
        }
    }
    false
}

fn main() {
    let here = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let plugins = here.parent().expect("plugins/app lives in plugins/");
    let own = std::fs::read_to_string(here.join("Cargo.toml")).expect("plugins/app/Cargo.toml");
    println!("cargo::rerun-if-changed=Cargo.toml");
    // The folder itself: a new plugin crate added under it reruns the check.
    println!("cargo::rerun-if-changed=..");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(plugins)
        .expect("plugins/ is readable")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("Cargo.toml").is_file() && p.as_path() != here.as_path())
        .collect();
    dirs.sort();
    let mut uses = String::new();
    let mut missing = Vec::new();
    for dir in &dirs {
        let manifest_path = dir.join("Cargo.toml");
        let folder = dir.file_name().map(Path::new).unwrap_or(dir);
        println!("cargo::rerun-if-changed=../{}/Cargo.toml", folder.display());
        let manifest = std::fs::read_to_string(&manifest_path).unwrap_or_default();
        if !depends_on(&manifest, "proppant") {
            continue; // not a plugin (the declaration macros)
        }
        let Some(name) = package_field(&manifest, "name") else {
            println!(
                "cargo::error={}: no [package] name",
                manifest_path.display()
            );
            return;
        };
        if !depends_on(&own, &name) {
            missing.push(format!("{name} = {{ path = \"../{}\" }}", folder.display()));
        }
        uses.push_str(&format!("use {} as _;\n", name.replace('-', "_")));
    }
    if !missing.is_empty() {
        println!(
            "cargo::error=plugin crates under plugins/ are not linked into the application; add to \
             the [dependencies] of plugins/app/Cargo.toml: {}",
            missing.join(", ")
        );
        return;
    }
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it")).join("plugins.rs");
    std::fs::write(&out, uses).expect("OUT_DIR is writable");
}
