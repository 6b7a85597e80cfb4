//! # proppant
//!
//! Proppant transport and bridging in hydraulic fractures, after Garagash, Osiptsov and Boronin,
//! "Dynamic bridging of proppant particles in a hydraulic fracture" (see `SPEC.md` in the shared
//! folder for the corrected equations).
//!
//! The crate is the framework: scene files ([`scene`]), the closure registry ([`registry`]), the
//! closures of the paper ([`closures`]), the IMPES integrator ([`impes`]), the linear solvers of
//! the pressure equation ([`linsolve`]), output ([`output`]) and the command line ([`cli`]).
//! Plugin crates under `plugins/` add closures by implementing the traits in [`closures`] and
//! registering them with [`register_closure!`]; the application crate `plugins/app` links them all.

// `!(x > 0.0)` means "not positive, or NaN" throughout (a NaN must fail the check), which the
// lint's partial_cmp form would obscure; and the numerical loops index several slices in
// lockstep, which reads better than zipped iterators where an index also names a face or row.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod bench;
pub mod bridging_map;
pub mod cli;
pub mod closures;
pub mod error;
pub mod grid;
pub mod impes;
pub mod linsolve;
pub mod mechanics;
pub mod output;
pub mod paper;
pub mod registry;
pub mod run;
pub mod scene;
pub mod solvers_study;
pub mod study;

pub use error::{Error, ParamError};
/// Re-exported so that plugin crates can register closures without naming `inventory` versions.
pub use inventory;
