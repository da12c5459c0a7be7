//! `cellnav-agent`: one vehicle's measurements, published over Zenoh.
//!
//! The source is a scenario (`--scenario FILE`: the measurement-level simulator, an INS
//! scenario, or `--signal-level` synthesis through the receiver) or a live front end on this
//! host (`--frontend SERVICE --system cdma|lte`: the receiver on the IQ blocks of a
//! `cellnav-frontend`, [`cellnav_agent::LiveSource`]); exactly one of them
//! ([`cellnav_agent::config::choose_source`] names a bad combination).
//!
//! Configuration in layers: defaults, then `--config FILE` (TOML, [`AgentConfig`]), then
//! `CELLNAV_*` environment variables and flags.

use std::path::PathBuf;

use anyhow::Context;
use cellnav_agent::config::{SourceChoice, SourceFlags, choose_source};
use cellnav_agent::{
    AgentConfig, InsScenarioSource, LiveConfig, LiveSource, SignalSource, SimulatorSource, serve,
    serve_with_health,
};
use cellnav_proto::ids::Role;
use cellnav_service_common::{shutdown, zenoh_cfg};
use clap::Parser;

#[derive(Debug, Parser)]
#[command(
    name = "cellnav-agent",
    version,
    about = "Publishes one vehicle's measurements over Zenoh"
)]
struct Args {
    /// Agent configuration file (TOML); flags and environment variables override it.
    #[arg(long, value_name = "FILE", env = "CELLNAV_AGENT_CONFIG")]
    config: Option<PathBuf>,
    /// Scenario file (TOML) to simulate (a fleet scenario, or an INS scenario with
    /// `kind = "ins"`). Either this or --frontend.
    #[arg(long, value_name = "FILE", env = "CELLNAV_SCENARIO")]
    scenario: Option<PathBuf>,
    /// Live source: the front end's service name (`cellnav-frontend --service NAME`, the
    /// iceoryx2 service cellnav/iq/NAME on this host). Either this or --scenario.
    #[arg(long, value_name = "SERVICE", env = "CELLNAV_FRONTEND")]
    frontend: Option<String>,
    /// Live source: the receiver to run on the front end's IQ (cdma | lte).
    #[arg(long, value_name = "SYSTEM", env = "CELLNAV_SYSTEM")]
    system: Option<String>,
    /// Live source: the sample rate the front end must have (Hz) [default: the front end's].
    #[arg(long, value_name = "HZ", env = "CELLNAV_FRONTEND_SAMPLE_RATE")]
    frontend_sample_rate: Option<f64>,
    /// Live source: the centre frequency the front end must have (Hz) [default: the front end's].
    #[arg(long, value_name = "HZ", env = "CELLNAV_FRONTEND_CENTER_FREQUENCY")]
    frontend_center_frequency: Option<f64>,
    /// Live source: the source format the front end must have (cf32_le | ci16_le | ci8 | cu8)
    /// [default: any].
    #[arg(long, value_name = "FMT", env = "CELLNAV_FRONTEND_FORMAT")]
    frontend_format: Option<String>,
    /// Live source: epoch rate (Hz) [default: 10].
    #[arg(long, value_name = "HZ", env = "CELLNAV_EPOCH_RATE_HZ")]
    epoch_rate: Option<f64>,
    /// Live source: no block for this long degrades the agent's health (ms) [default: 1000].
    #[arg(long, value_name = "MS", env = "CELLNAV_FRONTEND_STALL_MS")]
    frontend_stall_ms: Option<u64>,
    /// Live source, LTE: DLL noise bandwidth (Hz); a cell's pseudoranges wait 7 / B s of lock
    /// [default: 5].
    #[arg(long, value_name = "HZ", env = "CELLNAV_LTE_DLL_BANDWIDTH_HZ")]
    lte_dll_bandwidth_hz: Option<f64>,
    /// Live source: the front end's --buffer-blocks (they must agree) [default: 8].
    #[arg(long, value_name = "N")]
    frontend_buffer_blocks: Option<usize>,
    /// Live source: the front end's --max-subscribers (they must agree) [default: 8].
    #[arg(long, value_name = "N")]
    frontend_max_subscribers: Option<usize>,
    /// Vehicle identifier (with --scenario: the scenario's vehicle to publish).
    #[arg(long, value_name = "ID", env = "CELLNAV_VEHICLE")]
    vehicle: String,
    /// Fleet [default: default].
    #[arg(long, value_name = "F", env = "CELLNAV_FLEET")]
    fleet: Option<String>,
    /// Role (mapper | navigator) [default: the scenario's].
    #[arg(long, value_name = "ROLE", env = "CELLNAV_ROLE", value_parser = parse_role)]
    role: Option<Role>,
    /// Zenoh endpoints to connect to (comma-separated), e.g. tcp/127.0.0.1:7447.
    #[arg(long, value_name = "ENDPOINTS", env = "CELLNAV_ZENOH_CONNECT")]
    connect: Option<String>,
    /// Zenoh endpoints to listen on (comma-separated).
    #[arg(long, value_name = "ENDPOINTS", env = "CELLNAV_ZENOH_LISTEN")]
    listen: Option<String>,
    /// Zenoh configuration file (JSON5): authentication, TLS, access control.
    #[arg(long, value_name = "FILE", env = "CELLNAV_ZENOH_CONFIG")]
    zenoh_config: Option<PathBuf>,
    /// Zenoh mode (peer | client).
    #[arg(long, value_name = "MODE", env = "CELLNAV_ZENOH_MODE")]
    mode: Option<String>,
    /// Time acceleration: 1 = real time, 10 = 10x, 0 = as fast as possible [default: 1; 0
    /// with --frontend, which paces itself].
    #[arg(long, value_name = "X", env = "CELLNAV_SPEED")]
    speed: Option<f64>,
    /// Known, constant WGS-84 height to announce (m) [default: the scenario trajectory's, if constant].
    #[arg(long, value_name = "M", env = "CELLNAV_KNOWN_HEIGHT_M")]
    known_height_m: Option<f64>,
    /// Declared epoch rate (Hz) [default: the scenario's, or --epoch-rate].
    #[arg(long, value_name = "HZ", env = "CELLNAV_DECLARED_RATE_HZ")]
    declared_rate_hz: Option<f64>,
    /// Stop after this many epochs.
    #[arg(long, value_name = "N", env = "CELLNAV_MAX_EPOCHS")]
    max_epochs: Option<u64>,
    /// Stop after this much scenario time (s).
    #[arg(long, value_name = "S", env = "CELLNAV_DURATION_S")]
    duration_s: Option<f64>,
    /// Run the vehicle at the signal level: synthesise its baseband and take the pseudoranges
    /// from the receiver (fleet scenarios only) instead of the measurement-level simulator.
    #[arg(long, env = "CELLNAV_SIGNAL_LEVEL")]
    signal_level: bool,
    /// Wait up to this long (s) for a subscriber before the first epoch [default: 2].
    #[arg(long, value_name = "S", env = "CELLNAV_WAIT_FOR_SUBSCRIBERS_S")]
    wait_for_subscribers_s: Option<f64>,
}

fn parse_role(s: &str) -> Result<Role, String> {
    match s {
        "mapper" => Ok(Role::Mapper),
        "navigator" => Ok(Role::Navigator),
        _ => Err(format!("{s:?}: expected mapper or navigator")),
    }
}

fn load_config(args: &Args) -> anyhow::Result<AgentConfig> {
    let mut c: AgentConfig = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?
        }
        None => AgentConfig::default(),
    };
    c.vehicle.clone_from(&args.vehicle);
    if let Some(f) = &args.fleet {
        c.fleet.clone_from(f);
    }
    c.role = args.role.or(c.role);
    if let Some(list) = &args.connect {
        c.zenoh.connect = zenoh_cfg::endpoints(list);
    }
    if let Some(list) = &args.listen {
        c.zenoh.listen = zenoh_cfg::endpoints(list);
    }
    if args.zenoh_config.is_some() {
        c.zenoh.config_file.clone_from(&args.zenoh_config);
    }
    if args.mode.is_some() {
        c.zenoh.mode.clone_from(&args.mode);
    }
    c.speed = args.speed.unwrap_or(c.speed);
    c.known_height_m = args.known_height_m.or(c.known_height_m);
    c.declared_rate_hz = args.declared_rate_hz.or(c.declared_rate_hz);
    c.max_epochs = args.max_epochs.or(c.max_epochs);
    c.duration_s = args.duration_s.or(c.duration_s);
    c.wait_for_subscribers_s = args
        .wait_for_subscribers_s
        .unwrap_or(c.wait_for_subscribers_s);
    c.validate()?;
    Ok(c)
}

#[tokio::main(flavor = "multi_thread")]
async fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn")),
        )
        .init();
    let args = Args::parse();
    let frontend_only: Vec<&'static str> = [
        (
            "--frontend-sample-rate",
            args.frontend_sample_rate.is_some(),
        ),
        (
            "--frontend-center-frequency",
            args.frontend_center_frequency.is_some(),
        ),
        ("--frontend-format", args.frontend_format.is_some()),
        ("--epoch-rate", args.epoch_rate.is_some()),
        (
            "--lte-dll-bandwidth-hz",
            args.lte_dll_bandwidth_hz.is_some(),
        ),
        ("--frontend-stall-ms", args.frontend_stall_ms.is_some()),
        (
            "--frontend-buffer-blocks",
            args.frontend_buffer_blocks.is_some(),
        ),
        (
            "--frontend-max-subscribers",
            args.frontend_max_subscribers.is_some(),
        ),
    ]
    .into_iter()
    .filter_map(|(name, given)| given.then_some(name))
    .collect();
    let choice = choose_source(&SourceFlags {
        scenario: args.scenario.as_deref(),
        signal_level: args.signal_level,
        frontend: args.frontend.as_deref(),
        system: args.system.as_deref(),
        frontend_only,
        role: args.role,
    })?;
    let mut config = load_config(&args)?;
    let path = match choice {
        SourceChoice::Scenario { path, .. } => path,
        SourceChoice::Frontend { service, system } => {
            let mut live = LiveConfig::new(&service, system);
            live.sample_rate_hz = args.frontend_sample_rate;
            live.center_frequency_hz = args.frontend_center_frequency;
            if let Some(f) = &args.frontend_format {
                live.source_format = Some(f.parse().context("--frontend-format")?);
            }
            if let Some(r) = args.epoch_rate {
                live.epoch_rate_hz = r;
            }
            if let Some(b) = args.lte_dll_bandwidth_hz {
                live.lte_dll_bandwidth_hz = b;
            }
            if let Some(ms) = args.frontend_stall_ms {
                live.stall_timeout = std::time::Duration::from_millis(ms);
            }
            if let Some(n) = args.frontend_buffer_blocks {
                live.service_config.subscriber_buffer_blocks = n;
            }
            if let Some(n) = args.frontend_max_subscribers {
                live.service_config.max_subscribers = n;
            }
            if args.speed.is_none() {
                config.speed = 0.0; // the front end paces the blocks
            }
            // iceoryx2's own console logger: errors only unless IOX2_LOG_LEVEL says otherwise.
            iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
            let mut source = LiveSource::new(live)?;
            let health = source.health();
            let stats = source.stats();
            let report = serve_with_health(
                config,
                Box::new(source),
                Some(health),
                shutdown::on_ctrl_c(),
                None,
            )
            .await?;
            println!("{}", serde_json::to_string(&report)?);
            // The live source's counters (blocks, gaps, missed blocks, restarts, losses).
            let stats = stats.lock().map(|s| s.clone()).unwrap_or_default();
            println!("{}", serde_json::to_string(&stats)?);
            return Ok(());
        }
    };
    let path = &path;
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let label = path.display().to_string();
    // A cellular-aided INS scenario (`kind = "ins"`) has one vehicle, whatever its id here.
    let source: Box<dyn cellnav_agent::MeasurementSource> =
        if cellnav_sim::ins_scenario::InsScenario::is_ins_toml(&text) {
            anyhow::ensure!(
                !args.signal_level,
                "--signal-level: {label} is an INS scenario, which has no signal-level model"
            );
            let scenario = cellnav_sim::ins_scenario::InsScenario::from_toml_str(&text, &label)?;
            Box::new(InsScenarioSource::new(&scenario)?)
        } else {
            let scenario = cellnav_sim::Scenario::from_toml_str(&text, &label)?;
            if args.signal_level {
                Box::new(SignalSource::new(&scenario, &config.vehicle)?)
            } else {
                Box::new(SimulatorSource::new(&scenario, &config.vehicle)?)
            }
        };
    let report = serve(config, source, shutdown::on_ctrl_c(), None).await?;
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}
