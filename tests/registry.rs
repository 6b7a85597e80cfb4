//! The registry: every kind is populated, every entry round-trips through TOML under its tag,
//! documented parameters match the serialised defaults, and every plugin crate is linked.

mod common;

use proppant::registry::{self, Kind};

#[test]
fn every_kind_is_non_empty() {
    for k in Kind::ALL {
        assert!(
            !registry::of_kind(k).is_empty(),
            "kind {} has no entries",
            k.name()
        );
    }
}

#[test]
fn every_entry_round_trips_through_toml_under_its_tag() {
    let entries = registry::entries();
    assert!(entries.len() >= 20, "only {} entries", entries.len());
    for e in entries {
        let table = (e.default)();
        assert_eq!(
            table.get("type").and_then(|v| v.as_str()),
            Some(e.name),
            "{}: tag mismatch",
            e.name
        );
        let back = e
            .kind
            .roundtrip(table.clone())
            .unwrap_or_else(|m| panic!("{} {}: {m}", e.kind.name(), e.name));
        assert_eq!(
            back,
            table,
            "{} {} does not round-trip",
            e.kind.name(),
            e.name
        );
        // Documented parameters are exactly the serialised fields.
        let mut fields: Vec<&str> = table
            .keys()
            .map(String::as_str)
            .filter(|k| *k != "type")
            .collect();
        let mut params: Vec<&str> = e.params.iter().map(|p| p.name).collect();
        fields.sort();
        params.sort();
        assert_eq!(
            fields,
            params,
            "{} {}: documented parameters differ from fields",
            e.kind.name(),
            e.name
        );
    }
}

#[test]
fn names_are_unique_snake_case() {
    let entries = registry::entries();
    for (i, a) in entries.iter().enumerate() {
        assert!(
            a.name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_'),
            "{}",
            a.name
        );
        for b in &entries[i + 1..] {
            assert!(
                !(a.kind == b.kind && a.name == b.name),
                "duplicate {} {}",
                a.kind.name(),
                a.name
            );
        }
    }
}

#[test]
fn the_paper_closures_are_registered() {
    let want: [(Kind, &[&str]); 6] = [
        (Kind::Width, &["uniform", "linear", "elliptic", "table"]),
        (
            Kind::Bridging,
            &["none", "kinematic", "concentration", "velocity_window"],
        ),
        (Kind::Settling, &["none", "stokes"]),
        (Kind::Rheology, &["newtonian", "krieger", "maron_pierce"]),
        (Kind::Packing, &["kozeny_carman", "viscosity_cap"]),
        (Kind::Leakoff, &["none", "carter"]),
    ];
    for (k, names) in want {
        for n in names {
            assert!(registry::find(k, n).is_some(), "{} {n} missing", k.name());
        }
    }
}

/// Every crate under plugins/ except the application is linked into the application and into
/// the tests, and its registrations show up in the registry.
#[test]
fn every_plugin_crate_is_linked() {
    let root = common::root();
    let app_toml = std::fs::read_to_string(root.join("plugins/app/Cargo.toml")).unwrap();
    let app_main = std::fs::read_to_string(root.join("plugins/app/src/main.rs")).unwrap();
    let root_toml = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let common_rs = std::fs::read_to_string(root.join("tests/common/mod.rs")).unwrap();
    let crates: Vec<String> = registry::entries()
        .iter()
        .map(|e| e.crate_name.to_string())
        .collect();
    let mut n = 0;
    for dir in std::fs::read_dir(root.join("plugins")).unwrap() {
        let dir = dir.unwrap().path();
        let manifest = dir.join("Cargo.toml");
        if !manifest.exists() || dir.ends_with("app") {
            continue;
        }
        let text = std::fs::read_to_string(&manifest).unwrap();
        let name = text
            .lines()
            .find_map(|l| {
                l.strip_prefix("name = \"")
                    .and_then(|r| r.strip_suffix('"'))
            })
            .unwrap_or_else(|| panic!("{}: no package name", manifest.display()))
            .to_string();
        let ident = name.replace('-', "_");
        assert!(
            app_toml.contains(&format!("{name} = ")),
            "plugins/app/Cargo.toml does not depend on {name}"
        );
        assert!(
            app_main.contains(&format!("use {ident} as _;")),
            "plugins/app/src/main.rs does not name {ident}"
        );
        assert!(
            root_toml.contains(&format!("{name} = ")),
            "Cargo.toml [dev-dependencies] lacks {name}"
        );
        assert!(
            common_rs.contains(&format!("use {ident} as _;")),
            "tests/common/mod.rs does not name {ident}"
        );
        assert!(
            crates.contains(&name),
            "no registration from {name}: it is not linked"
        );
        n += 1;
    }
    assert!(n >= 2, "expected the geos and template plugins");
}

#[test]
fn closure_traits_are_send_and_sync() {
    fn check<T: Send + Sync + ?Sized>() {}
    check::<dyn proppant::closures::bridging::BridgingCriterion>();
    check::<dyn proppant::closures::width::WidthField>();
    check::<dyn proppant::closures::settling::SettlingLaw>();
    check::<dyn proppant::closures::rheology::Rheology>();
    check::<dyn proppant::closures::packing::PackedBed>();
    check::<dyn proppant::closures::leakoff::LeakOff>();
    check::<dyn proppant::linsolve::LinearSolverSpec>();
    check::<proppant::scene::Scene>();
}
