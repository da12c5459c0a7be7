//! `cellnav demo`: the built-in demonstration scenario, run through the networked services
//! (the default) and offline (the reference the services are compared with).

use anyhow::{Result, bail};
use cellnav_sim::scenario::Scenario;

use crate::cli::DemoArgs;
use crate::{output, sim_cmd};

/// The demo scenario, embedded at build time.
pub const DEMO_TOML: &str = include_str!("../../../scenarios/demo.toml");

/// The label the embedded scenario's errors and report carry.
const DEMO_SOURCE: &str = "scenarios/demo.toml (embedded)";

/// `cellnav demo`.
pub fn run(args: &DemoArgs) -> Result<()> {
    if args.offline && args.serve {
        bail!("--serve needs the networked demo: drop --offline");
    }
    if !(args.speed > 0.0 && args.speed.is_finite()) {
        bail!("--speed {}: must be a positive number", args.speed);
    }
    let scenario = Scenario::from_toml_str(DEMO_TOML, DEMO_SOURCE)?;
    if !args.offline {
        return run_networked(args, &scenario);
    }
    let banner = format!(
        "cellnav demo: simulating the built-in scenario \"{}\" ({} s) offline and running the \
         mapper/navigator estimators on it.\n",
        scenario.name, scenario.duration_s
    );
    // With --json stdout carries only the JSON document.
    if args.output.json {
        if !args.output.quiet {
            eprint!("{banner}");
        }
    } else {
        output::print_stdout(&format!("{banner}\n"))?;
    }
    sim_cmd::execute(&scenario, &args.output)
}

fn run_networked(args: &DemoArgs, scenario: &Scenario) -> Result<()> {
    let out_dir = args
        .output
        .out
        .clone()
        .unwrap_or_else(|| std::path::PathBuf::from("out/demo"));
    let opts = crate::demo_net::NetOptions {
        speed: args.speed,
        mapper_http: args.mapper_http.clone(),
        navigator_http: args.navigator_http.clone(),
        database: out_dir.join("cellnav-demo.sqlite"),
        serve: args.serve,
        progress: !args.output.quiet && !args.output.json,
    };
    let banner = format!(
        "cellnav demo: a Zenoh router, the mapper (SQLite {}), the navigator and {} receiver \
         agents of the scenario \"{}\" ({} s at {}x) on loopback.\n",
        opts.database.display(),
        scenario.vehicles.len(),
        scenario.name,
        scenario.duration_s,
        args.speed
    );
    if args.output.json {
        if !args.output.quiet {
            eprint!("{banner}");
        }
    } else {
        output::print_stdout(&banner)?;
    }
    let report = crate::demo_net::run(scenario, &opts)?;
    if args.output.json {
        output::print_stdout(&format!("{}\n", serde_json::to_string_pretty(&report)?))?;
        return Ok(());
    }
    let mut text = String::from("\nNavigator accuracy (solutions read back over REST)\n");
    text.push_str("vehicle  method  solutions  2-D RMSE (m)  max 2-D (m)\n");
    for a in &report.accuracy {
        text.push_str(&format!(
            "{:<8} {:<7} {:>9} {:>13.2} {:>12.2}\n",
            a.vehicle, a.method, a.solutions, a.rmse_2d_m, a.max_2d_m
        ));
    }
    let by_source: Vec<String> = report
        .bts_by_source
        .iter()
        .map(|(source, n)| format!("{n} {}", source.replace('_', " ")))
        .collect();
    text.push_str(&format!(
        "\nBTS in the map: {} ({})\nMapper:    {}/v1/bts  ({}/openapi.json)\nNavigator: {}/v1/vehicles  ({}/openapi.json)\n",
        report.bts,
        by_source.join(", "),
        report.mapper_url,
        report.mapper_url,
        report.navigator_url,
        report.navigator_url
    ));
    if !args.serve {
        text.push_str("(the services stopped with the run; add --serve to keep them up)\n");
    }
    output::print_stdout(&text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_scenario_is_valid() {
        let s = Scenario::from_toml_str(DEMO_TOML, DEMO_SOURCE);
        assert!(s.is_ok(), "{s:?}");
    }
}
