//! `eyecatch`: see `eyecatch --help`; with no subcommand it runs `eyecatch throw` (seed 1,
//! throw 0), which is what `cargo run --release` does.

use clap::Parser;

fn main() -> std::process::ExitCode {
    eyecatch_cli::cli::main(eyecatch_cli::cli::Cli::parse())
}
