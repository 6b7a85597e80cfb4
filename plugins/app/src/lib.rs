//! The proppant application: the command line ([`cli`]) and its subcommands over the framework
//! crate `proppant`, linked with every plugin crate under plugins/ (the build script names each
//! one, so its closures are registered; see docs/extending.md).

#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod bridging_map;
pub mod cli;
pub mod compare;
pub mod docs;
pub mod paper;
pub mod solvers;
pub mod study;
pub mod sweep;

// One `use plugin_crate as _;` per crate under plugins/, written by build.rs.
include!(concat!(env!("OUT_DIR"), "/plugins.rs"));
