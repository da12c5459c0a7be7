//! The command-line grammar (clap derive).

use std::path::PathBuf;

use cellnav_proto::ids::Role;
use clap::{Args, Parser, Subcommand};

/// Navigation with cellular signals of opportunity: simulate scenarios and inspect the
/// estimators' accuracy.
#[derive(Debug, Parser)]
#[command(name = "cellnav", version, about, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The top-level sub-commands.
// Parsed once per run: the size of the `rx` flags does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Scenario simulation.
    Sim {
        /// What to do with a scenario.
        #[command(subcommand)]
        command: SimCommand,
    },
    /// Run the built-in demonstration scenario.
    Demo(DemoArgs),
    /// List the scenario files in a directory.
    Scenarios(ScenariosArgs),
    /// Print a scenario's BTS as a mapper almanac (JSON array of surveyed BTS, ECEF).
    Almanac(AlmanacArgs),
    /// DOP of GPS alone and of GPS + cellular towers over a day of broadcast ephemeris
    /// (chapter Section 8.1, Figure 61).
    Dop(DopArgs),
    /// Receivers: acquire, track and decode cellular signals in IQ recordings.
    Rx {
        /// Which cellular system.
        #[command(subcommand)]
        command: RxCommand,
    },
}

/// `cellnav rx ...`: one receiver per cellular system.
#[derive(Debug, Subcommand)]
pub enum RxCommand {
    /// IS-95/cdma2000 (chapter Section 5): every BTS in the recording, its Sync and Paging
    /// Channel messages, and pseudoranges.
    Cdma(RxCdmaArgs),
    /// LTE (chapter Section 6): every cell in the recording (and configured neighbours), its
    /// MIB, C/N0, Doppler, and pseudoranges.
    Lte(RxLteArgs),
    /// The LTE receiver over every capture of a folder with a `known-cells.csv`: per capture
    /// and in total, the known cells found and missed, cells confirmed that the list lacks,
    /// carrier-offset errors, C/N0, and the static-receiver sigma check.
    LteReport(RxLteReportArgs),
}

/// The LTE receiver's settings shared by `rx lte` and `rx lte-report`.
#[derive(Debug, Args)]
pub struct LteReceiverArgs {
    /// Carrier offsets searched: +-HZ (an rtl-sdr without a TCXO is tens of ppm off).
    #[arg(long, default_value_t = 200e3, value_name = "HZ")]
    pub max_cfo: f64,
    /// Stretch of the recording whose 5 ms half frames are combined in each search (s).
    #[arg(long, default_value_t = 0.2, value_name = "S")]
    pub search_time: f64,
    /// False-alarm probability of each search (sets the PSS, SSS and CRS thresholds).
    #[arg(long, default_value_t = 1e-3, value_name = "P")]
    pub false_alarm: f64,
    /// Pseudorange rate (Hz, at most one per 10 ms frame: 100).
    #[arg(long, default_value_t = 10.0)]
    pub rate: f64,
    /// DLL noise bandwidth (Hz; the chapter's static-receiver 0.001).
    #[arg(long, default_value_t = 0.001)]
    pub dll_bandwidth: f64,
}

/// `cellnav rx lte-report DIR`.
#[derive(Debug, Args)]
pub struct RxLteReportArgs {
    /// Folder with SigMF captures and `known-cells.csv` (columns
    /// `file,pci,duplex,ports,n_rb,carrier_offset_hz`).
    #[arg(value_name = "DIR", default_value = "../shared/data/lte/rtlsdr")]
    pub dir: PathBuf,
    /// The receiver's search and loops.
    #[command(flatten)]
    pub receiver: LteReceiverArgs,
    /// No per-capture timing lines on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// One JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `cellnav rx lte INPUT`.
#[derive(Debug, Args)]
pub struct RxLteArgs {
    /// The recording: SigMF (`NAME.sigmf-meta` next to `NAME.sigmf-data`; either file or
    /// `NAME` itself), or a headerless IQ file described by `--format` and `--sample-rate`.
    #[arg(value_name = "INPUT")]
    pub input: PathBuf,
    /// Sample format of a raw file: cf32 (= cf32_le), ci16 (= ci16_le), ci8 or cu8.
    #[arg(long, value_name = "FORMAT")]
    pub format: Option<String>,
    /// Complex sample rate of a raw file (Hz, at least 1.92e6; rates outside chapter Table 4
    /// are resampled).
    #[arg(long, value_name = "HZ")]
    pub sample_rate: Option<f64>,
    /// RF centre frequency (Hz); overrides the SigMF capture's. Enables carrier aiding of
    /// the DLL.
    #[arg(long, value_name = "HZ")]
    pub center_frequency: Option<f64>,
    /// Neighbour cell identities to search for (comma-separated PCIs, e.g. from a SIB); each
    /// is searched for and reported only when found and confirmed.
    #[arg(long, value_delimiter = ',', value_name = "PCI,...")]
    pub neighbours: Vec<u16>,
    /// The receiver's search and loops.
    #[command(flatten)]
    pub receiver: LteReceiverArgs,
    /// Write the pseudoranges to this file.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Format of `--out`.
    #[arg(long, value_enum, default_value_t = RxOutputFormat::Csv)]
    pub output_format: RxOutputFormat,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Print the cells as one JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Publishing over Zenoh.
    #[command(flatten)]
    pub publish: PublishArgs,
}

/// `cellnav rx cdma INPUT`.
#[derive(Debug, Args)]
pub struct RxCdmaArgs {
    /// The recording: SigMF (`NAME.sigmf-meta` next to `NAME.sigmf-data`; either file or
    /// `NAME` itself), or a headerless IQ file described by `--format` and `--sample-rate`.
    #[arg(value_name = "INPUT")]
    pub input: PathBuf,
    /// Sample format of a raw file: cf32 (= cf32_le), ci16 (= ci16_le), ci8 or cu8.
    #[arg(long, value_name = "FORMAT")]
    pub format: Option<String>,
    /// Complex sample rate of a raw file (Hz). 2 to 8 times 1.2288 MHz is used as is; other
    /// rates above 1.2288 MHz are resampled to the largest such rate below them.
    #[arg(long, value_name = "HZ")]
    pub sample_rate: Option<f64>,
    /// RF centre frequency (Hz), for carrier-aided code tracking; overrides the SigMF
    /// capture's [default: the metadata's, else 882.75 MHz].
    #[arg(long, value_name = "HZ")]
    pub center_frequency: Option<f64>,
    /// Write the pseudoranges to this file.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Format of `--out`.
    #[arg(long, value_enum, default_value_t = RxOutputFormat::Csv)]
    pub output_format: RxOutputFormat,
    /// Pseudorange rate (Hz, at most one per 26.67 ms code period: 37.5).
    #[arg(long, default_value_t = 5.0)]
    pub rate: f64,
    /// DLL noise bandwidth (Hz; the chapter's 0.5). Pseudoranges start after five loop time
    /// constants, 5 / (4 B).
    #[arg(long, default_value_t = 0.5)]
    pub dll_bandwidth: f64,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Print the BTS as one JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Publishing over Zenoh.
    #[command(flatten)]
    pub publish: PublishArgs,
}

/// `--publish` and its settings, shared by `rx cdma` and `rx lte`: the pseudoranges go out
/// over Zenoh as a receiver agent's (every other flag here needs `--publish`).
#[derive(Debug, Clone, Default, Args)]
#[command(next_help_heading = "Publishing (Zenoh)")]
pub struct PublishArgs {
    /// Publish the pseudoranges over Zenoh as a receiver agent does (liveliness token,
    /// announcement, one PseudorangeEpoch per epoch), for a running mapper or navigator.
    #[arg(long)]
    pub publish: bool,
    /// Zenoh endpoints to connect to (comma-separated), e.g. tcp/127.0.0.1:7447.
    #[arg(long, value_name = "ENDPOINTS", requires = "publish")]
    pub connect: Option<String>,
    /// Zenoh endpoints to listen on (comma-separated).
    #[arg(long, value_name = "ENDPOINTS", requires = "publish")]
    pub listen: Option<String>,
    /// Zenoh mode (peer | client) [default: Zenoh's, peer].
    #[arg(long, value_name = "MODE", requires = "publish")]
    pub mode: Option<String>,
    /// Zenoh configuration file (JSON5): authentication, TLS, access control.
    #[arg(long, value_name = "FILE", requires = "publish")]
    pub zenoh_config: Option<PathBuf>,
    /// Fleet [default: default].
    #[arg(long, value_name = "F", requires = "publish")]
    pub fleet: Option<String>,
    /// Vehicle identifier [default: the recording's file name without extension, characters
    /// outside A-Z a-z 0-9 _ - replaced by -].
    #[arg(long, value_name = "ID", requires = "publish")]
    pub vehicle: Option<String>,
    /// Role announced (mapper | navigator) [default: navigator].
    #[arg(long, value_name = "ROLE", value_parser = parse_role, requires = "publish")]
    pub role: Option<Role>,
    /// Known, constant WGS-84 height of the receiver to announce (m), for a 2-D solution.
    #[arg(
        long,
        value_name = "M",
        requires = "publish",
        allow_negative_numbers = true
    )]
    pub known_height_m: Option<f64>,
    /// UTC time of the recording's first sample, ISO 8601 (2024-05-01T12:00:00.5Z); overrides
    /// the SigMF core:datetime [default: the metadata's, else the time of the run].
    #[arg(long, value_name = "UTC", requires = "publish")]
    pub start_time: Option<String>,
    /// Replay speed: 1 = the recording's real time, 0 = as fast as the receiver runs
    /// [default: 0].
    #[arg(
        long,
        value_name = "X",
        requires = "publish",
        allow_negative_numbers = true
    )]
    pub speed: Option<f64>,
    /// Wait up to this long (s) for a subscriber before the first epoch [default: 2].
    #[arg(long, value_name = "S", requires = "publish")]
    pub wait_for_subscribers: Option<f64>,
}

fn parse_role(s: &str) -> Result<Role, String> {
    match s {
        "mapper" => Ok(Role::Mapper),
        "navigator" => Ok(Role::Navigator),
        _ => Err(format!("{s:?}: expected mapper or navigator")),
    }
}

/// Pseudorange file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RxOutputFormat {
    /// Comma-separated values with a header row.
    Csv,
    /// One JSON object per line.
    Jsonl,
}

/// `cellnav dop EPHEMERIS`. The defaults are the chapter's Figure 61 setting.
#[derive(Debug, Args)]
pub struct DopArgs {
    /// A RINEX 2 or 3 GPS navigation file (e.g. an IGS daily brdcDDD0.YYn).
    #[arg(value_name = "EPHEMERIS")]
    pub ephemeris: PathBuf,
    /// Receiver position, ECEF metres `x,y,z` [default: the chapter's, near Riverside].
    #[arg(
        long,
        value_name = "X,Y,Z",
        default_value = "-2431171,-4696750,3553778"
    )]
    pub receiver_ecef: String,
    /// A tower as `azimuth_deg,elevation_deg`; repeat for more (tower n is added in the n-th
    /// fused case) [default: the chapter's three].
    #[arg(long, value_name = "AZ,EL", default_values_t = ["42.4,3.53".to_string(), "113.4,1.98".to_string(), "230.3,0.95".to_string()])]
    pub tower: Vec<String>,
    /// Satellite elevation mask (deg).
    #[arg(long, default_value_t = 20.0)]
    pub mask_deg: f64,
    /// Epoch spacing (s).
    #[arg(long, default_value_t = 30.0)]
    pub step_s: f64,
    /// Length of the analysis from the start of the file's first GPS day (h).
    #[arg(long, default_value_t = 24.0)]
    pub hours: f64,
    /// Directory for dop.csv and vdop.png.
    #[arg(long, value_name = "DIR", default_value = "out/dop")]
    pub out: PathBuf,
}

/// `cellnav sim ...`.
#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// Run a scenario offline through the mapper and navigator estimators and report their
    /// accuracy.
    Run(RunArgs),
}

/// `cellnav sim run SCENARIO`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario file (TOML).
    #[arg(value_name = "SCENARIO")]
    pub scenario: PathBuf,
    /// Monte Carlo runs of an INS scenario (overrides its `monte_carlo_runs`).
    #[arg(long, value_name = "N")]
    pub runs: Option<usize>,
    /// Output options.
    #[command(flatten)]
    pub output: OutputArgs,
}

/// Output options shared by `sim run` and `demo`.
#[derive(Debug, Clone, Default, Args)]
pub struct OutputArgs {
    /// Print one JSON document (the run summary and the files written) instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Directory for tracks.csv, tracks.geojson and tracks.png [default: out/<scenario name>].
    #[arg(long, value_name = "DIR", env = "CELLNAV_OUT")]
    pub out: Option<PathBuf>,
    /// Do not draw tracks.png.
    #[arg(long)]
    pub no_plot: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `cellnav demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// After the run, keep the mapper, navigator and Zenoh router serving until Ctrl-C.
    #[arg(long)]
    pub serve: bool,
    /// Run the estimators offline in this process instead of as networked services.
    #[arg(long)]
    pub offline: bool,
    /// Time acceleration of the receiver agents (1 = real time).
    #[arg(long, default_value_t = 10.0, env = "CELLNAV_DEMO_SPEED")]
    pub speed: f64,
    /// Mapper HTTP address (a free port is used if it is taken).
    #[arg(long, default_value = "127.0.0.1:8081", env = "CELLNAV_MAPPER_HTTP")]
    pub mapper_http: String,
    /// Navigator HTTP address (a free port is used if it is taken).
    #[arg(long, default_value = "127.0.0.1:8082", env = "CELLNAV_NAVIGATOR_HTTP")]
    pub navigator_http: String,
    /// Output options.
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `cellnav almanac SCENARIO`.
#[derive(Debug, Args)]
pub struct AlmanacArgs {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
    /// Write to this file instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// `cellnav scenarios`.
#[derive(Debug, Args)]
pub struct ScenariosArgs {
    /// Directory to search for `*.toml` scenario files.
    #[arg(long, value_name = "DIR", default_value = "scenarios")]
    pub dir: PathBuf,
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn grammar_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn sim_run_parses_its_flags() {
        let cli = Cli::try_parse_from([
            "cellnav",
            "sim",
            "run",
            "x.toml",
            "--json",
            "--out",
            "d",
            "--no-plot",
            "--quiet",
        ])
        .expect("valid command line");
        let Command::Sim {
            command: SimCommand::Run(args),
        } = cli.command
        else {
            panic!("expected sim run, got {:?}", cli.command);
        };
        assert_eq!(args.scenario, PathBuf::from("x.toml"));
        assert!(args.output.json && args.output.no_plot && args.output.quiet);
        assert_eq!(args.output.out, Some(PathBuf::from("d")));
    }
}
