//! `eyecatch`: see `eyecatch --help`; with no subcommand it runs `eyecatch throw` (seed 1,
//! throw 0), which is what `cargo run --release` does.

use clap::Parser;

fn main() -> std::process::ExitCode {
    host_sim::cli::main(host_sim::cli::Cli::parse())
}
