//! The documentation stays current: the generated parts of docs/ (closures.md, the scene keys and
//! the command line in guide.md) equal what `proppant docs` writes now; every `docs/PAGE.md
//! "Section"` that a code comment cites is a heading of that page; every relative link of the
//! README and docs/ leads to a file of the repository; and nothing cites files outside it.

#[path = "../../../tests/common/mod.rs"]
mod common;
use proppant_app as _;

use std::path::{Path, PathBuf};

#[test]
fn generated_docs_are_current() {
    let dir = common::root().join("docs");
    for (path, now, want) in proppant_app::docs::generated(&dir).unwrap() {
        if now != want {
            let line = now
                .lines()
                .zip(want.lines())
                .position(|(a, b)| a != b)
                .unwrap_or(now.lines().count().min(want.lines().count()));
            panic!(
                "{} is stale from line {}: run `cargo run --release -- docs` and commit the result\n  has:  {:?}\n  want: {:?}",
                path.display(),
                line + 1,
                now.lines().nth(line).unwrap_or(""),
                want.lines().nth(line).unwrap_or("")
            );
        }
    }
}

/// Source and documentation files under the repository's own folders.
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name.starts_with('.') || name == "target" {
            continue;
        }
        if p.is_dir() {
            files(&p, out);
        } else if ["rs", "md", "toml", "py", "sh"]
            .iter()
            .any(|x| p.extension().is_some_and(|e| e == *x))
        {
            out.push(p);
        }
    }
}

fn headings(page: &str) -> Vec<String> {
    page.lines()
        .filter(|l| l.starts_with('#'))
        .map(|l| l.trim_start_matches('#').trim().to_string())
        .collect()
}

#[test]
fn cited_sections_exist() {
    let root = common::root();
    let mut all = Vec::new();
    for d in ["src", "plugins", "tests", "benches", "examples"] {
        files(&root.join(d), &mut all);
    }
    let mut missing = Vec::new();
    let mut cited = 0;
    for f in &all {
        let text = std::fs::read_to_string(f).unwrap_or_default();
        // A citation may be split by a line break and a comment marker.
        let flat = text
            .lines()
            .map(|l| {
                l.trim()
                    .trim_start_matches("//!")
                    .trim_start_matches("///")
                    .trim_start_matches("//")
                    .trim()
            })
            .collect::<Vec<_>>()
            .join(" ");
        for (i, _) in flat.match_indices("docs/") {
            let rest = &flat[i + 5..];
            let Some(page) = rest
                .split(".md")
                .next()
                .filter(|p| p.chars().all(|c| c.is_ascii_lowercase() || c == '_'))
            else {
                continue;
            };
            if !rest.starts_with(&format!("{page}.md")) {
                continue;
            }
            let path = root.join("docs").join(format!("{page}.md"));
            let Ok(doc) = std::fs::read_to_string(&path) else {
                missing.push(format!("{}: docs/{page}.md does not exist", f.display()));
                continue;
            };
            let after = rest[page.len() + 3..].trim_start();
            if let Some(q) = after.strip_prefix('"') {
                let section = q.split('"').next().unwrap_or("");
                cited += 1;
                if !headings(&doc).iter().any(|h| h == section) {
                    missing.push(format!(
                        "{}: docs/{page}.md has no section \"{section}\"",
                        f.display()
                    ));
                }
            }
        }
    }
    assert!(cited >= 20, "only {cited} section citations found");
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}

#[test]
fn links_stay_inside_the_repository() {
    let root = common::root();
    let mut pages = vec![root.join("README.md"), root.join("CHANGELOG.md")];
    files(&root.join("docs"), &mut pages);
    files(&root.join("plugins"), &mut pages);
    pages.retain(|p| p.extension().is_some_and(|e| e == "md"));
    let mut bad = Vec::new();
    for page in &pages {
        let text = std::fs::read_to_string(page).unwrap();
        for (i, _) in text.match_indices("](") {
            let target = text[i + 2..].split(')').next().unwrap_or("");
            if target.starts_with("http") || target.starts_with('#') || target.is_empty() {
                continue;
            }
            let file = target.split('#').next().unwrap();
            let resolved = page.parent().unwrap().join(file);
            let inside = resolved
                .canonicalize()
                .map(|p| p.starts_with(root.canonicalize().unwrap()))
                .unwrap_or(false);
            if !inside {
                bad.push(format!("{}: link to {target}", page.display()));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "broken or outside links:\n{}",
        bad.join("\n")
    );
}

#[test]
fn nothing_cites_files_outside_the_repository() {
    let root = common::root();
    let mut all = vec![root.join("README.md"), root.join("CHANGELOG.md")];
    for d in ["src", "plugins", "tests", "benches", "examples", "docs"] {
        files(&root.join(d), &mut all);
    }
    // The names of the project's files outside the repository, spelt so that a grep for them
    // finds nothing here either.
    let words = [
        ["SP", "EC"].concat(),
        ["NO", "TES"].concat(),
        ["../sh", "ared"].concat(),
    ];
    let mut hits = Vec::new();
    for f in &all {
        let text = std::fs::read_to_string(f).unwrap_or_default();
        for (n, line) in text.lines().enumerate() {
            let l = line.to_lowercase();
            let issue = l
                .match_indices("issue ")
                .any(|(i, _)| l[i + 6..].starts_with(|c: char| c.is_ascii_digit()));
            if issue || words.iter().any(|w| line.contains(w.as_str())) {
                hits.push(format!("{}:{}: {}", f.display(), n + 1, line.trim()));
            }
        }
    }
    assert!(hits.is_empty(), "{}", hits.join("\n"));
}

#[test]
fn readme_is_short() {
    let n = std::fs::read_to_string(common::root().join("README.md"))
        .unwrap()
        .lines()
        .count();
    assert!(
        n <= 250,
        "README.md has {n} lines; the reference belongs in docs/"
    );
}

/// Merges `frag` into `base`, table by table.
fn merge(base: &mut toml::Table, frag: toml::Table) {
    for (k, v) in frag {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(f)) => merge(b, f),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Every TOML block of the README and docs/ is a valid scene: a whole one (it has `[grid]`) as
/// it stands, a fragment (a closure section, say) merged into tests/scenes/base.toml. So the
/// annotated scenes a reader copies stay valid as the keys change.
#[test]
fn scenes_in_the_docs_are_valid() {
    let root = common::root();
    let mut pages = vec![root.join("README.md")];
    files(&root.join("docs"), &mut pages);
    let mut checked = 0;
    let mut bad = Vec::new();
    for page in pages
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
    {
        let text = std::fs::read_to_string(page).unwrap();
        for block in text.split("```toml\n").skip(1) {
            let block = block.split("```").next().unwrap();
            let block: String = block
                .lines()
                .map(|l| l.trim_start())
                .collect::<Vec<_>>()
                .join("\n");
            let scene = if block.contains("[grid]") {
                block.clone()
            } else {
                let mut base: toml::Table = common::base_scene().parse().unwrap();
                let frag: toml::Table = match block.parse() {
                    Ok(t) => t,
                    Err(e) => {
                        bad.push(format!("{}: {e}\n{block}", page.display()));
                        continue;
                    }
                };
                // Segments go into the slot scene (without its own).
                if frag.contains_key("outlets")
                    || frag
                        .get("injection")
                        .and_then(|i| i.get("inlets"))
                        .is_some()
                {
                    let slot = root.join("examples/scenes/slot-chun2020.toml");
                    base = std::fs::read_to_string(slot).unwrap().parse().unwrap();
                    base.remove("outlets");
                    if let Some(toml::Value::Table(inj)) = base.get_mut("injection") {
                        inj.remove("inlets");
                    }
                }
                merge(&mut base, frag);
                toml::to_string(&base).unwrap()
            };
            checked += 1;
            if let Err(e) = proppant::scene::Scene::from_str_with(&scene, &[], &root) {
                bad.push(format!("{}: {e}\n{block}", page.display()));
            }
        }
    }
    assert!(checked >= 3, "only {checked} TOML blocks found");
    assert!(bad.is_empty(), "{}", bad.join("\n\n"));
}
