//! `eyecatch`: see `eyecatch --help`; with no subcommand it runs the demo.

use clap::Parser;

fn main() -> std::process::ExitCode {
    host_sim::cli::main(host_sim::cli::Cli::parse())
}
