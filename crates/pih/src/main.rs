//! `pih`: the command-line front end of the peg-in-hole toolkit, a thin layer over `pih_lab`. This
//! file only parses, dispatches and turns errors into one line on stderr and an exit code
//! (docs/CONVENTIONS.md).

mod cli;
mod commands;
mod error;
mod input;
mod interrupt;
mod progress;

use std::io::{self, Write};
use std::process::ExitCode;

use clap::Parser;
use clap::error::ErrorKind;

use crate::cli::{Cli, Command};
use crate::error::CliError;

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) => {
            // Help and version go to stdout as usual; if even that fails there is nothing to say.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            // `pih` alone: the help is the useful answer, on stderr and as a usage error.
            let _ = e.print();
            return ExitCode::from(2);
        }
        Err(e) => return fail(&CliError::Parse(clap_one_line(&e))),
    };
    let result = match &cli.command {
        Command::Simulate(args) => commands::simulate::run(args),
        Command::Bench(args) => commands::bench::run(args),
        Command::Config(args) => Ok(commands::config::run(args)),
        Command::Collect(args) => commands::collect::run(args),
        Command::Merge(args) => commands::collect::run_merge(args),
        Command::LearningCurve(args) => commands::curve::run(args),
        Command::AdaptationCurve(args) => commands::adapt::run(args),
        Command::Convergence(args) => commands::convergence::run(args),
        Command::Train(args) => commands::learn::run_train(args),
        Command::Importance(args) => commands::learn::run_importance(args),
        Command::Predict(args) => commands::predict::run(args),
        Command::Reproduce(args) => commands::reproduce::run(args),
        Command::Vision(args) => commands::vision::run(args),
        Command::Insert(args) => commands::insert::run(args),
        Command::Sweep(args) => commands::sweep::run(args),
        Command::Design(args) => commands::design::run(args),
        Command::Shift(args) => commands::shift::run(args),
        Command::Cell(args) => commands::cell::run(args),
    };
    match result.and_then(|text| print(&text)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail(&e),
    }
}

fn fail(e: &CliError) -> ExitCode {
    let _ = writeln!(io::stderr(), "error: {e}");
    ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(1))
}

/// Writes to stdout; a closed pipe (`pih config | head`) is the reader's choice, not an error.
fn print(text: &str) -> Result<(), CliError> {
    let mut out = io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != io::ErrorKind::BrokenPipe => Err(CliError::Stdout(e)),
        _ => Ok(()),
    }
}

/// clap's message in one line: its text up to the usage block, without the "error: " prefix
/// (added back by [`fail`]). It keeps the lines after the first, which hold what is allowed
/// ("[possible values: ...]") or which arguments are missing.
fn clap_one_line(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let lines: Vec<&str> = text
        .lines()
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    let line = lines.join(" ");
    line.strip_prefix("error: ").unwrap_or(&line).to_string()
}
