//! Declared parameters: each parameter of a closure or a scene section is declared once, on its
//! struct field, with `#[proppant::params]`:
//!
//! ```
//! /// Standard kinematic criterion: B = 1 if w* > b d (paper eq. Bridg_Std).
//! #[proppant::params]
//! #[derive(Debug, Clone)]
//! pub struct MyCriterion {
//!     /// b: critical aperture over particle diameter.
//!     #[param(default = 2.5, unit = "-", above = 0.0)]
//!     pub factor: f64,
//! }
//!
//! use proppant::params::Params;
//! assert_eq!(MyCriterion::default().factor, 2.5);
//! assert_eq!(MyCriterion::PARAMS[0].name, "factor");
//! assert_eq!(MyCriterion::PARAMS[0].expected(), "a number > 0");
//! ```
//!
//! From that declaration follow the serde derive (unknown keys denied, defaults applied),
//! `Default` (when no parameter is `required`), and the table [`Params::PARAMS`] from which the
//! scene is validated before anything is deserialised ([`check_table`]: every key path named in
//! its error, types and ranges in a user's words), `proppant list` prints each closure, and the
//! key reference in docs/ is generated. A field marked `#[state]` holds data the closure computes
//! (tables, caches) and is not read from the scene.

use std::fmt::Write as _;

use serde::Serialize;

use crate::registry::{self, Kind};

/// A bound of a numeric parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// The bound.
    pub value: f64,
    /// Whether the bound itself is allowed (`min` / `max`) or not (`above` / `below`).
    pub inclusive: bool,
}

/// What kind of value a parameter takes, in a scene file's terms.
#[derive(Debug, Clone, Copy)]
pub enum ParamType {
    /// A finite number (integers are accepted).
    Number,
    /// A whole number >= 0 (a float is accepted when it is whole, e.g. `1e3`).
    WholeNumber,
    /// `true` or `false`.
    Bool,
    /// A string.
    Text,
    /// A file path, relative to the scene file.
    Path,
    /// One of these names.
    Choice(&'static [&'static str]),
    /// An array of values of one type.
    Array(fn() -> ParamType),
    /// A table with these keys.
    Table(&'static [ParamInfo]),
    /// A closure of this kind: a table with a `type` key naming a registered implementation.
    Closure(Kind),
}

/// One declared parameter.
#[derive(Debug, Clone, Copy)]
pub struct ParamInfo {
    /// Its key in the TOML table.
    pub name: &'static str,
    /// What it is (the field's doc comment).
    pub doc: &'static str,
    /// Its unit (`m`, `Pa s`, `-` for dimensionless; empty where none applies).
    pub unit: &'static str,
    /// The kind of value it takes.
    pub ty: fn() -> ParamType,
    /// Lower bound, if any.
    pub lo: Option<Bound>,
    /// Upper bound, if any.
    pub hi: Option<Bound>,
    /// Whether the scene must give it (no default).
    pub required: bool,
    /// Its default as a TOML value (None when required, or when it has no TOML form).
    pub default: Option<fn() -> Option<toml::Value>>,
}

/// A struct whose fields are declared parameters (implemented by `#[proppant::params]`).
/// ```
/// use proppant::params::Params;
/// use proppant::scene::Fluid;
///
/// let mu = &Fluid::PARAMS[0];
/// assert_eq!((mu.name, mu.unit, mu.expected()), ("viscosity", "Pa s", "a number > 0".to_string()));
/// assert_eq!(Fluid::default().density, 1000.0);
/// ```
pub trait Params {
    /// The parameters, in declaration order.
    const PARAMS: &'static [ParamInfo];
    /// The first paragraph of the struct's doc comment (the registry's summary of a closure
    /// unless its `#[closure]` gives one).
    const DOC: &'static str;
}

/// The [`ParamType`] of a field type. Implemented for the number, text and path types, arrays,
/// options (the inner type; the key may be absent), `#[params]` structs (a table), closures
/// (`Box<dyn Trait>`) and the enums declared with [`choice!`](crate::choice).
/// ```
/// use proppant::params::{ParamType, ParamValue, describe};
///
/// assert_eq!(describe(f64::param_type()), "a number");
/// assert!(matches!(<Vec<usize>>::param_type(), ParamType::Array(_)));
/// ```
pub trait ParamValue {
    /// The kind of value.
    fn param_type() -> ParamType;
}

macro_rules! param_value {
    ($t:expr => $($ty:ty),*) => {
        $(impl ParamValue for $ty {
            fn param_type() -> ParamType {
                $t
            }
        })*
    };
}
param_value!(ParamType::Number => f64, f32);
param_value!(ParamType::WholeNumber => usize, u32, u64);
param_value!(ParamType::Bool => bool);
param_value!(ParamType::Text => String);
param_value!(ParamType::Path => std::path::PathBuf);

impl<T: ParamValue> ParamValue for Option<T> {
    fn param_type() -> ParamType {
        T::param_type()
    }
}

impl<T: ParamValue> ParamValue for Vec<T> {
    fn param_type() -> ParamType {
        ParamType::Array(T::param_type)
    }
}

impl<T: ?Sized + registry::ClosureKind> ParamValue for Box<T> {
    fn param_type() -> ParamType {
        ParamType::Closure(T::KIND)
    }
}

/// Declares an enum whose variants are chosen by name in scene files: the names are written once,
/// beside the variants, and give serde's names, [`ParamValue`] (a choice), `ALL` and `name()`.
///
/// ```
/// proppant::choice! {
///     /// How to round.
///     #[derive(Default)]
///     pub enum Rounding {
///         /// Towards zero.
///         #[default]
///         Truncate = "truncate",
///         /// To the nearest.
///         Nearest = "nearest",
///     }
/// }
/// assert_eq!(Rounding::ALL.map(Rounding::name), ["truncate", "nearest"]);
/// assert_eq!(Rounding::default(), Rounding::Truncate);
/// ```
#[macro_export]
macro_rules! choice {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $( $(#[$vmeta:meta])* $var:ident = $tag:literal ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, $crate::__private::serde::Serialize, $crate::__private::serde::Deserialize)]
        #[serde(crate = "::proppant::__private::serde")]
        $vis enum $name {
            $( $(#[$vmeta])* #[serde(rename = $tag)] $var, )*
        }

        impl $name {
            /// Every variant, in declaration order.
            pub const ALL: [$name; [$($tag),*].len()] = [$($name::$var),*];

            /// Its name in scene files.
            pub fn name(self) -> &'static str {
                match self {
                    $($name::$var => $tag,)*
                }
            }
        }

        impl $crate::params::ParamValue for $name {
            fn param_type() -> $crate::params::ParamType {
                $crate::params::ParamType::Choice(&[$($tag),*])
            }
        }
    };
}

/// A TOML value of `v`, if it has one (used for the declared defaults).
pub fn to_value<T: Serialize + ?Sized>(v: &T) -> Option<toml::Value> {
    toml::Value::try_from(v).ok()
}

/// The declared parameter at a dotted path (`linear_solver.preconditioner.lag`,
/// `injection.inlets[0].rate`) of a resolved scene table, closures through their `type`.
/// ```
/// use proppant::params::{Params, info_at};
/// use proppant::scene::Scene;
///
/// let t: toml::Table = "[bridging]\ntype = \"kinematic\"\nfactor = 3.0".parse().unwrap();
/// let p = info_at("bridging.factor", Scene::PARAMS, &t).unwrap();
/// assert_eq!((p.name, p.unit), ("factor", "-"));
/// assert_eq!(info_at("fluid.viscosity", Scene::PARAMS, &t).unwrap().unit, "Pa s");
/// ```
pub fn info_at(path: &str, params: &[ParamInfo], table: &toml::Table) -> Option<ParamInfo> {
    let segs: Vec<&str> = path.split('.').collect();
    info_at_segments(&segs, params, Some(table))
}

fn info_at_segments(
    path: &[&str],
    params: &[ParamInfo],
    table: Option<&toml::Table>,
) -> Option<ParamInfo> {
    let (head, rest) = path.split_first()?;
    let name = head.split('[').next()?;
    let p = params.iter().find(|p| p.name == name)?;
    if rest.is_empty() {
        return Some(*p);
    }
    let sub = table.and_then(|t| t.get(name)).and_then(|v| match v {
        toml::Value::Array(a) => a.first().and_then(|x| x.as_table()),
        v => v.as_table(),
    });
    match (p.ty)() {
        ParamType::Table(fields) => info_at_segments(rest, fields, sub),
        ParamType::Array(inner) => match inner() {
            ParamType::Table(fields) => info_at_segments(rest, fields, sub),
            _ => None,
        },
        ParamType::Closure(kind) => {
            let tag = sub?.get("type")?.as_str()?;
            let entry = registry::resolve(kind, tag)?;
            info_at_segments(rest, entry.params, sub)
        }
        _ => None,
    }
}

/// A number as people write it: plain where that is short, else with an exponent.
pub fn number(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A computed number in a message: four significant digits (`0.09`, `1.235e-7`), as
/// [`number`] writes it where that is shorter.
pub fn short(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let plain = number(x);
    let rounded: f64 = format!("{x:.3e}").parse().unwrap_or(x);
    let r = number(rounded);
    if plain.len() <= r.len() { plain } else { r }
}

impl ParamInfo {
    /// The allowed range, e.g. `> 0`, `[0, 1]`, `>= 2` (empty when unbounded).
    pub fn range(&self) -> String {
        let n = number;
        match (self.lo, self.hi) {
            (None, None) => String::new(),
            (Some(l), None) => format!("{} {}", if l.inclusive { ">=" } else { ">" }, n(l.value)),
            (None, Some(h)) => format!("{} {}", if h.inclusive { "<=" } else { "<" }, n(h.value)),
            (Some(l), Some(h)) => format!(
                "{}{}, {}{}",
                if l.inclusive { "[" } else { "(" },
                n(l.value),
                n(h.value),
                if h.inclusive { "]" } else { ")" }
            ),
        }
    }

    /// What the parameter expects, in a user's words: `a number > 0`, `a whole number >= 2`,
    /// `one of minmod, mc`.
    pub fn expected(&self) -> String {
        self.expected_as((self.ty)())
    }

    /// [`expected`](Self::expected) for a value of type `ty` (an array's element).
    fn expected_as(&self, ty: ParamType) -> String {
        let what = describe(ty);
        if !matches!(ty, ParamType::Number | ParamType::WholeNumber) {
            return what;
        }
        let r = self.range();
        let r = match (self.lo, self.hi) {
            (Some(_), Some(_)) => format!(" in {r}"),
            (None, None) => r,
            _ => format!(" {r}"),
        };
        format!("{what}{r}")
    }

    /// The default as TOML text (`-` when there is none).
    pub fn default_text(&self) -> String {
        match self.default.and_then(|d| d()) {
            Some(toml::Value::String(s)) if s.is_empty() => "\"\"".into(),
            Some(toml::Value::Table(t)) => match t.get("type") {
                Some(toml::Value::String(ty)) => format!("type = \"{ty}\""),
                _ => "(table)".into(),
            },
            Some(v) => v.to_string(),
            None if self.required => "required".into(),
            None => "-".into(),
        }
    }

    fn in_range(&self, x: f64) -> bool {
        let lo = self.lo.is_none_or(|b| {
            if b.inclusive {
                x >= b.value
            } else {
                x > b.value
            }
        });
        let hi = self.hi.is_none_or(|b| {
            if b.inclusive {
                x <= b.value
            } else {
                x < b.value
            }
        });
        lo && hi
    }
}

/// A kind of value in a user's words.
pub fn describe(t: ParamType) -> String {
    match t {
        ParamType::Number => "a number".into(),
        ParamType::WholeNumber => "a whole number".into(),
        ParamType::Bool => "true or false".into(),
        ParamType::Text => "a string".into(),
        ParamType::Path => "a file path (a string)".into(),
        ParamType::Choice(names) => format!("one of {}", quoted(names)),
        ParamType::Array(inner) => format!("an array of {}", plural(&describe(inner()))),
        ParamType::Table(_) => "a table".into(),
        ParamType::Closure(k) => format!(
            "a table with `type` = one of {}",
            quoted(&registry::names(k))
        ),
    }
}

fn plural(s: &str) -> String {
    s.strip_prefix("a ")
        .map(|r| format!("{r}s"))
        .unwrap_or_else(|| s.to_string())
}

fn quoted(names: &[&str]) -> String {
    names
        .iter()
        .map(|n| format!("\"{n}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// A value as the user wrote it (strings quoted, tables shortened).
fn shown(v: &toml::Value) -> String {
    match v {
        toml::Value::Table(_) => "a table".into(),
        toml::Value::Array(a) if a.len() > 6 => format!("an array of {} values", a.len()),
        toml::Value::Float(x) => number(*x),
        v => v.to_string(),
    }
}

/// Checks `table` against the declared `params` before serde sees it, naming every key by its
/// full path under `path`: unknown keys (with a did-you-mean and the valid keys), missing
/// required keys, the type of every value, numeric ranges, and closure tables (their `type`
/// resolved through the registry, a deprecated alias rewritten to its tag with a line in
/// `warnings`, then their own parameters). Whole floats given for whole numbers (`1e3`) are
/// rewritten as integers.
pub fn check_table(
    path: &str,
    table: &mut toml::Table,
    params: &[ParamInfo],
    warnings: &mut Vec<String>,
) -> Result<(), String> {
    check_fields(path, table, params, &[], warnings)
}

/// The keys of `table` against `params` (and the `extra` keys allowed beside them), then each
/// value, then the required keys.
fn check_fields(
    path: &str,
    table: &mut toml::Table,
    params: &[ParamInfo],
    extra: &[&str],
    warnings: &mut Vec<String>,
) -> Result<(), String> {
    check_keys(path, table, params, extra)?;
    for p in params {
        match table.get_mut(p.name) {
            Some(v) => check_value(&join(path, p.name), v, p, (p.ty)(), warnings)?,
            None if p.required => {
                let what = match (p.ty)() {
                    ParamType::Table(keys) => format!(
                        "a table [{}] with the keys {}",
                        join(path, p.name),
                        keys.iter().map(|k| k.name).collect::<Vec<_>>().join(", ")
                    ),
                    _ => format!("{}{}", p.expected(), unit_note(p)),
                };
                return Err(format!("{}: missing; expected {what}", join(path, p.name)));
            }
            None => {}
        }
    }
    Ok(())
}

fn unit_note(p: &ParamInfo) -> String {
    if p.unit.is_empty() || p.unit == "-" {
        String::new()
    } else {
        format!(" [{}]", p.unit)
    }
}

fn check_keys(
    path: &str,
    table: &toml::Table,
    params: &[ParamInfo],
    extra: &[&str],
) -> Result<(), String> {
    for key in table.keys() {
        if extra.contains(&key.as_str()) || params.iter().any(|p| p.name == key) {
            continue;
        }
        let names: Vec<&str> = extra
            .iter()
            .copied()
            .chain(params.iter().map(|p| p.name))
            .collect();
        let hint = registry::did_you_mean(key, names.iter().copied())
            .map(|s| format!(" did you mean `{s}`?"))
            .unwrap_or_default();
        // At the top level the keys are the scene's sections.
        let noun = if path.is_empty() { "section" } else { "key" };
        let valid = if names.is_empty() {
            "it takes no keys".to_string()
        } else {
            format!("valid {noun}s: {}", names.join(", "))
        };
        return Err(format!(
            "`{}`: unknown {noun};{hint} {valid}",
            join(path, key)
        ));
    }
    Ok(())
}

fn check_value(
    path: &str,
    v: &mut toml::Value,
    p: &ParamInfo,
    ty: ParamType,
    warnings: &mut Vec<String>,
) -> Result<(), String> {
    let bad = |v: &toml::Value| {
        format!(
            "{path}: expected {}{}, got {}",
            p.expected_as(ty),
            unit_note(p),
            shown(v)
        )
    };
    match ty {
        ParamType::Number => {
            let x = match v {
                toml::Value::Float(x) => *x,
                toml::Value::Integer(i) => *i as f64,
                _ => return Err(bad(v)),
            };
            if !x.is_finite() || !p.in_range(x) {
                return Err(bad(v));
            }
        }
        ParamType::WholeNumber => {
            let i = match v {
                toml::Value::Integer(i) => *i,
                toml::Value::Float(x) if x.fract() == 0.0 && x.abs() < 9e15 => *x as i64,
                _ => return Err(bad(v)),
            };
            if i < 0 || !p.in_range(i as f64) {
                return Err(bad(v));
            }
            *v = toml::Value::Integer(i);
        }
        ParamType::Bool => {
            if !v.is_bool() {
                return Err(bad(v));
            }
        }
        ParamType::Text | ParamType::Path => {
            if !v.is_str() {
                return Err(bad(v));
            }
        }
        ParamType::Choice(names) => {
            let Some(s) = v.as_str() else {
                return Err(bad(v));
            };
            if !names.contains(&s) {
                let hint = registry::did_you_mean(s, names.iter().copied())
                    .map(|s| format!(" did you mean `{s}`?"))
                    .unwrap_or_default();
                return Err(format!(
                    "{path}: unknown name `{s}`;{hint} expected one of {}",
                    quoted(names)
                ));
            }
        }
        ParamType::Array(inner) => {
            let toml::Value::Array(a) = v else {
                return Err(bad(v));
            };
            let ty = inner();
            for (i, e) in a.iter_mut().enumerate() {
                check_value(&format!("{path}[{i}]"), e, p, ty, warnings)?;
            }
        }
        ParamType::Table(params) => {
            let toml::Value::Table(t) = v else {
                return Err(bad(v));
            };
            check_table(path, t, params, warnings)?;
        }
        ParamType::Closure(kind) => check_closure(path, v, kind, warnings)?,
    }
    Ok(())
}

/// Checks a closure table at `path`: its `type` names a registered implementation of `kind`
/// (a deprecated alias is rewritten to the tag, with a warning), then its parameters.
pub fn check_closure(
    path: &str,
    v: &mut toml::Value,
    kind: Kind,
    warnings: &mut Vec<String>,
) -> Result<(), String> {
    let names = registry::names(kind);
    let toml::Value::Table(t) = v else {
        return Err(format!(
            "{path}: expected a table with `type` = one of {}, got {}",
            quoted(&names),
            shown(v)
        ));
    };
    let name = match t.get("type") {
        None => {
            return Err(format!(
                "{path}.type: missing; expected one of {}",
                quoted(&names)
            ));
        }
        Some(toml::Value::String(s)) => s.clone(),
        Some(other) => {
            return Err(format!(
                "{path}.type: expected a string, one of {}, got {}",
                quoted(&names),
                shown(other)
            ));
        }
    };
    let Some(entry) = registry::resolve(kind, &name) else {
        return Err(registry::unknown_name_message(path, kind, &name));
    };
    if entry.name != name {
        warnings.push(format!(
            "{path}.type: `{name}` is a deprecated name of `{}`; write type = \"{}\"",
            entry.name, entry.name
        ));
        t.insert("type".into(), toml::Value::String(entry.name.into()));
    }
    check_fields(path, t, entry.params, &["type"], warnings)
}

/// A Markdown table of `params` (key, unit, default, range, meaning), as docs/ shows them.
pub fn markdown_table(prefix: &str, params: &[ParamInfo]) -> String {
    let mut s =
        String::from("| key | unit | default | allowed | meaning |\n|---|---|---|---|---|\n");
    for p in params {
        let allowed = match (p.ty)() {
            ParamType::Table(_) => "table (below)".to_string(),
            ParamType::Closure(k) => format!("`type` = {}", quoted(&registry::names(k))),
            ParamType::Array(_) => describe((p.ty)()),
            _ => p.expected(),
        };
        let _ = writeln!(
            s,
            "| `{}` | {} | `{}` | {} | {} |",
            join(prefix, p.name),
            if p.unit.is_empty() { "" } else { p.unit },
            p.default_text().replace('|', "\\|"),
            allowed.replace('|', "\\|"),
            p.doc.replace('|', "\\|").replace('\n', " ")
        );
    }
    s
}
