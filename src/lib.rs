//! # proppant
//!
//! Proppant transport and bridging in hydraulic fractures, after Garagash, Osiptsov and Boronin,
//! "Dynamic bridging of proppant particles in a hydraulic fracture" (docs/model.md has the
//! equations as this code implements them).
//!
//! The crate is the framework: scene files ([`scene`]), declared parameters ([`params`](mod@params)),
//! the closure registry ([`registry`]), the closures of the paper ([`closures`]), the IMPES
//! integrator ([`impes`]), the linear solvers of the pressure equation ([`linsolve`]), running a
//! scene with its outputs ([`run`], [`output`]) and the contact mechanics of a bridge
//! ([`mechanics`]). Plugin crates under `plugins/` add closures by implementing the traits in
//! [`closures`] with `#[proppant::params]` and `#[proppant::closure]`; the application crate
//! `plugins/app` (the command line and its subcommands) links them all.

// `!(x > 0.0)` means "not positive, or NaN" throughout (a NaN must fail the check), which the
// lint's partial_cmp form would obscure; and the numerical loops index several slices in
// lockstep, which reads better than zipped iterators where an index also names a face or row.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

extern crate self as proppant;

pub mod checkpoint;
pub mod closures;
pub mod error;
pub mod estimate;
pub mod grid;
pub mod impes;
pub mod interrupt;
pub mod kernels;
pub mod linsolve;
pub mod mechanics;
pub mod output;
pub mod params;
pub mod registry;
pub mod run;
pub mod scene;

pub use error::{Error, ParamError};
/// Re-exported so that plugin crates can register closures without naming `inventory` versions.
pub use inventory;
/// `#[proppant::params]` declares a struct's parameters once; `#[proppant::closure(tag = ...)]`
/// registers an implementation under its tag (see [`params`](mod@params)).
pub use proppant_macros::{closure, params};

/// What the declaration macros' expansions name; not part of the API.
#[doc(hidden)]
pub mod __private {
    pub use serde;
    pub use typetag;
}
