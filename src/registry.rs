//! The closure registry: one `inventory` entry per implementation, for validation, listing,
//! did-you-mean and the round-trip test. Deserialisation itself goes through `typetag`;
//! `#[proppant::closure(tag = ...)]` writes both registrations from the one tag, so the two cannot
//! drift (a test round-trips every entry).

use serde::Serialize;

/// The kinds of pluggable objects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Aperture field w(x, y, t) ([`crate::closures::width::WidthField`]).
    Width,
    /// Bridging criterion ([`crate::closures::bridging::BridgingCriterion`]).
    Bridging,
    /// Settling law ([`crate::closures::settling::SettlingLaw`]).
    Settling,
    /// Suspension rheology ([`crate::closures::rheology::Rheology`]).
    Rheology,
    /// Mobility of packed and near-packed cells ([`crate::closures::packing::PackedBed`]).
    Packing,
    /// Leak-off law ([`crate::closures::leakoff::LeakOff`]).
    Leakoff,
    /// Deposition of settling particles into an immobile bed
    /// ([`crate::closures::deposition::Deposition`]).
    Deposition,
    /// Erosion of the settled bank ([`crate::closures::erosion::Erosion`]).
    Erosion,
    /// Krylov or direct solver of the pressure equation ([`crate::linsolve::LinearSolverSpec`]).
    LinearSolver,
    /// Preconditioner for Krylov solvers ([`crate::linsolve::PreconditionerSpec`]).
    Preconditioner,
}

impl Kind {
    /// Every kind, in listing order.
    pub const ALL: [Kind; 10] = [
        Kind::Width,
        Kind::Bridging,
        Kind::Settling,
        Kind::Rheology,
        Kind::Packing,
        Kind::Leakoff,
        Kind::Deposition,
        Kind::Erosion,
        Kind::LinearSolver,
        Kind::Preconditioner,
    ];

    /// The kind's name on the command line (`proppant list bridging`).
    pub fn name(self) -> &'static str {
        match self {
            Kind::Width => "width",
            Kind::Bridging => "bridging",
            Kind::Settling => "settling",
            Kind::Rheology => "rheology",
            Kind::Packing => "packing",
            Kind::Leakoff => "leakoff",
            Kind::Deposition => "deposition",
            Kind::Erosion => "erosion",
            Kind::LinearSolver => "linear_solver",
            Kind::Preconditioner => "preconditioner",
        }
    }

    /// Where the kind lives in a scene file.
    pub fn scene_key(self) -> &'static str {
        match self {
            Kind::Width => "channel.width",
            Kind::Preconditioner => "linear_solver.preconditioner",
            k => k.name(),
        }
    }

    /// Parses a kind name.
    pub fn from_name(name: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Deserialises `table` as this kind (through typetag) and serialises it back.
    pub fn roundtrip(self, table: toml::Table) -> Result<toml::Table, String> {
        use crate::closures::{
            bridging, deposition, erosion, leakoff, packing, rheology, settling, width,
        };
        use crate::linsolve;
        fn rt<T: ?Sized>(table: toml::Table) -> Result<toml::Table, String>
        where
            Box<T>: serde::de::DeserializeOwned + Serialize,
        {
            let b: Box<T> = table
                .try_into()
                .map_err(|e: toml::de::Error| e.message().to_string())?;
            to_table(&b)
        }
        match self {
            Kind::Width => rt::<dyn width::WidthField>(table),
            Kind::Bridging => rt::<dyn bridging::BridgingCriterion>(table),
            Kind::Settling => rt::<dyn settling::SettlingLaw>(table),
            Kind::Rheology => rt::<dyn rheology::Rheology>(table),
            Kind::Packing => rt::<dyn packing::PackedBed>(table),
            Kind::Leakoff => rt::<dyn leakoff::LeakOff>(table),
            Kind::Deposition => rt::<dyn deposition::Deposition>(table),
            Kind::Erosion => rt::<dyn erosion::Erosion>(table),
            Kind::LinearSolver => rt::<dyn linsolve::LinearSolverSpec>(table),
            Kind::Preconditioner => rt::<dyn linsolve::PreconditionerSpec>(table),
        }
    }
}

/// The registry kind of a closure trait object (`dyn BridgingCriterion` -> [`Kind::Bridging`]),
/// so that `#[closure]` finds an implementation's kind from the trait it implements.
/// ```
/// use proppant::closures::rheology::Rheology;
/// use proppant::registry::{ClosureKind, Kind};
///
/// assert_eq!(<dyn Rheology as ClosureKind>::KIND, Kind::Rheology);
/// assert_eq!(Kind::Rheology.scene_key(), "rheology");
/// ```
pub trait ClosureKind {
    /// The kind.
    const KIND: Kind;
}

/// One registered implementation (written by `#[proppant::closure]`).
#[derive(Debug)]
pub struct Entry {
    /// Its kind.
    pub kind: Kind,
    /// Its tag: the `type = "..."` value in a scene; public API, never renamed without an alias.
    pub name: &'static str,
    /// Former tags, still accepted with a deprecation warning.
    pub aliases: &'static [&'static str],
    /// One line with the equation it implements.
    pub summary: &'static str,
    /// Its declared parameters.
    pub params: &'static [crate::params::ParamInfo],
    /// Its table with every declared default (and the `type` key); required parameters are
    /// absent.
    pub default: fn() -> toml::Table,
    /// The crate that registered it.
    pub crate_name: &'static str,
}

inventory::collect!(Entry);

/// Serialises a boxed closure to a TOML table (the `type` key included).
pub fn to_table<T: Serialize + ?Sized>(value: &T) -> Result<toml::Table, String> {
    toml::Table::try_from(value).map_err(|e| e.to_string())
}

/// The table `type = tag` with the declared default of every parameter that has one.
pub fn default_table(tag: &str, params: &[crate::params::ParamInfo]) -> toml::Table {
    let mut t = toml::Table::new();
    t.insert("type".into(), toml::Value::String(tag.into()));
    for p in params {
        if let Some(v) = p.default.and_then(|d| d()) {
            t.insert(p.name.into(), v);
        }
    }
    t
}

/// Every registered entry, sorted by kind then name.
pub fn entries() -> Vec<&'static Entry> {
    let mut v: Vec<&'static Entry> = inventory::iter::<Entry>.into_iter().collect();
    v.sort_by(|a, b| (a.kind, a.name).cmp(&(b.kind, b.name)));
    v
}

/// Entries of one kind.
pub fn of_kind(kind: Kind) -> Vec<&'static Entry> {
    entries().into_iter().filter(|e| e.kind == kind).collect()
}

/// Looks up a tag within a kind.
pub fn find(kind: Kind, name: &str) -> Option<&'static Entry> {
    of_kind(kind).into_iter().find(|e| e.name == name)
}

/// Looks up a tag or a deprecated alias within a kind.
pub fn resolve(kind: Kind, name: &str) -> Option<&'static Entry> {
    find(kind, name).or_else(|| {
        of_kind(kind)
            .into_iter()
            .find(|e| e.aliases.contains(&name))
    })
}

/// The tags of a kind, sorted.
pub fn names(kind: Kind) -> Vec<&'static str> {
    of_kind(kind).iter().map(|e| e.name).collect()
}

/// Levenshtein distance, for did-you-mean.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, &cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The closest of `candidates` to `word`, if it is close enough to be a typo.
pub fn did_you_mean<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| (edit_distance(word, c), c))
        .filter(|(d, c)| *d <= 2.max(c.len() / 3))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// The error message for an unknown name of `kind` at the scene key `path`.
pub fn unknown_name_message(path: &str, kind: Kind, name: &str) -> String {
    let names = names(kind);
    let hint = did_you_mean(name, names.iter().copied())
        .map(|s| format!(" did you mean `{s}`?"))
        .unwrap_or_default();
    format!(
        "{path}.type: unknown {} `{name}`;{hint} valid names: {}{}",
        kind.name(),
        names.join(", "),
        if hint.is_empty() {
            " (a closure of a plugin crate is known once the crate is linked: a crate under \
             plugins/ that depends on proppant, built with the `proppant` binary of plugins/app; \
             a program of your own names it with `use my_crate as _;`, docs/extending.md \
             \"Walkthrough: a rheology in a new crate\")"
        } else {
            ""
        }
    )
}
