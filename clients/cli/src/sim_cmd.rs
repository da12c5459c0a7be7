//! `cellnav sim run`: read a scenario, run it offline, print the summary and write the tracks.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use cellnav_sim::offline;
use cellnav_sim::report::RunReport;
use cellnav_sim::scenario::Scenario;

use crate::cli::{OutputArgs, RunArgs};
use crate::output::{self, WrittenFiles};
use crate::progress::EpochProgress;
use crate::{plot, tracks};

/// `cellnav sim run SCENARIO`.
pub fn run_file(args: &RunArgs) -> Result<()> {
    let path = &args.scenario;
    let source = path.display().to_string();
    let text =
        fs::read_to_string(path).with_context(|| format!("cannot read scenario file {source}"))?;
    if cellnav_sim::ins_scenario::InsScenario::is_ins_toml(&text) {
        return crate::ins_cmd::run(path, &text, &args.output, args.runs);
    }
    if args.runs.is_some() {
        anyhow::bail!("--runs applies to INS scenarios (kind = \"ins\") only");
    }
    // The scenario errors start with `source`, so they name the file themselves.
    let scenario = Scenario::from_toml_str(&text, &source)?;
    execute(&scenario, &args.output)
}

/// Runs a parsed scenario and produces every output `opts` asks for.
pub fn execute(scenario: &Scenario, opts: &OutputArgs) -> Result<()> {
    let progress = EpochProgress::new(!opts.quiet && !opts.json, &scenario.name);
    // With unsurveyed BTS the scenario runs twice: as given, and with every BTS surveyed as
    // the reference of the navigators' accuracy.
    let result = offline::run_compared(scenario, &mut |done, total| progress.update(done, total));
    progress.finish();
    let report =
        result.with_context(|| format!("running scenario {}", scenario_label(scenario)))?;

    let dir = opts
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(&report.scenario));
    let files = write_outputs(&report, &dir, !opts.no_plot)?;

    let text = if opts.json {
        output::json_summary(&report, &files)? + "\n"
    } else {
        output::text_summary(&report, &files)
    };
    output::print_stdout(&text)
}

/// Writes tracks.csv, tracks.geojson and (when `plot`) tracks.png into `dir`, creating it.
pub fn write_outputs(report: &RunReport, dir: &Path, plot: bool) -> Result<WrittenFiles> {
    fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output directory {}", dir.display()))?;
    let csv = dir.join("tracks.csv");
    write_file(&csv, tracks::csv_string(report).as_bytes())?;
    let geojson = dir.join("tracks.geojson");
    let doc = tracks::geojson(report)?;
    let text = serde_json::to_string_pretty(&doc).context("serialising the GeoJSON")?;
    write_file(&geojson, text.as_bytes())?;
    let png = if plot {
        let png = dir.join("tracks.png");
        plot::write_png(report, &png)?;
        Some(png)
    } else {
        None
    };
    Ok(WrittenFiles { csv, geojson, png })
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    fs::write(path, bytes).with_context(|| format!("cannot write {}", path.display()))
}

fn scenario_label(scenario: &Scenario) -> String {
    if scenario.source_name.is_empty() {
        format!("\"{}\"", scenario.name)
    } else {
        scenario.source_name.clone()
    }
}

/// `out/<name>`, with the name reduced to characters that are safe in a path component.
pub fn default_out_dir(scenario_name: &str) -> PathBuf {
    let safe: String = scenario_name
        .trim()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let safe = safe.trim_matches('.');
    let component = if safe.is_empty() { "scenario" } else { safe };
    Path::new("out").join(component)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_out_dir_is_a_single_safe_component() {
        assert_eq!(default_out_dir("cdma_ground"), Path::new("out/cdma_ground"));
        assert_eq!(
            default_out_dir("two towers/../x"),
            Path::new("out/two_towers_.._x")
        );
        assert_eq!(default_out_dir(".."), Path::new("out/scenario"));
        assert_eq!(default_out_dir("  "), Path::new("out/scenario"));
    }
}
