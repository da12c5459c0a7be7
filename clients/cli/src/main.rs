//! `cellnav`: the command-line client of the cellnav project (navigation with cellular
//! signals of opportunity).
//!
//! `main` only parses the command line and reports errors; each sub-command lives in its own
//! module.

mod cli;
mod demo;
mod demo_net;
mod dop_cmd;
mod ins_cmd;
mod output;
mod plot;
mod progress;
mod recording;
mod rx_cdma;
mod rx_lte;
mod rx_publish;
mod rx_report;
mod scenarios_cmd;
mod sim_cmd;
#[cfg(test)]
mod testdata;
mod tracks;

use std::process::ExitCode;

use clap::Parser;

use cli::{Cli, Command, RxCommand, SimCommand};

/// `cellnav almanac`: the surveyed BTS of a scenario, for the mapper's `--almanac`.
fn almanac(args: &cli::AlmanacArgs) -> anyhow::Result<()> {
    use anyhow::Context;
    let text = std::fs::read_to_string(&args.scenario)
        .with_context(|| format!("cannot read scenario file {}", args.scenario.display()))?;
    let label = args.scenario.display().to_string();
    let almanac = if cellnav_sim::ins_scenario::InsScenario::is_ins_toml(&text) {
        cellnav_agent::ins_almanac(&cellnav_sim::ins_scenario::InsScenario::from_toml_str(
            &text, &label,
        )?)?
    } else {
        cellnav_agent::almanac(&cellnav_sim::Scenario::from_toml_str(&text, &label)?)?
    };
    let json = serde_json::to_string_pretty(&almanac)?;
    match &args.out {
        Some(path) => {
            std::fs::write(path, json + "\n").with_context(|| format!("writing {}", path.display()))
        }
        None => output::print_stdout(&(json + "\n")),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Sim {
            command: SimCommand::Run(args),
        } => sim_cmd::run_file(args),
        Command::Demo(args) => demo::run(args),
        Command::Scenarios(args) => scenarios_cmd::run(args),
        Command::Almanac(args) => almanac(args),
        Command::Dop(args) => dop_cmd::run(args),
        Command::Rx {
            command: RxCommand::Cdma(args),
        } => rx_cdma::run(args),
        Command::Rx {
            command: RxCommand::Lte(args),
        } => rx_lte::run(args),
        Command::Rx {
            command: RxCommand::LteReport(args),
        } => rx_report::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // `{:#}` prints the whole context chain on one line: "reading x.toml: No such file".
            eprintln!("cellnav: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
