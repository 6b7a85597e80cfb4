//! The `proppant` binary: the framework's command line with every plugin crate linked.
//! Naming each plugin crate is what links it (and so its registrations); see plugins/README.md.

use proppant_geos as _;
use proppant_template as _;

fn main() -> std::process::ExitCode {
    proppant::cli::main()
}
