//! The cellnav receiver agent: publishes one vehicle's measurements over Zenoh (issue 3,
//! item 2; `ARCHITECTURE.md`, "receiver agent").
//!
//! A [`MeasurementSource`] yields the vehicle's epochs (today [`SimulatorSource`], the
//! measurement-level simulator; later the signal-level CDMA and LTE receivers). [`serve()`]
//! opens a Zenoh session, declares the liveliness token `cellnav/v1/{fleet}/alive/{role}/{vehicle}`,
//! announces the vehicle ([`cellnav_proto::messages::AgentAnnouncement`] on
//! `.../announce/{vehicle}`, at start, every 2 s and from a queryable), and publishes each
//! epoch's GNSS fix, IMU batch and pseudoranges on `.../obs/{vehicle}/{gnss,imu,pr}` with
//! reliable delivery and blocking congestion control, paced in real or accelerated time.
//! It stops at the end of the source, at a configured limit or on shutdown, undeclaring the
//! token, and returns an [`AgentReport`]; an optional `watch` channel carries
//! [`AgentProgress`] after every epoch.
//!
//! Unlike the HTTP services, the agent has no listener: `serve(config, source, shutdown,
//! progress)` replaces `serve(config, http, shutdown)`.
//!
//! # Layout
//! - [`source`]: [`MeasurementSource`], [`AgentEpoch`], [`GnssState`].
//! - [`ins_source`]: [`InsScenarioSource`], the vehicle of a cellular-aided INS scenario
//!   (IMU batches, GNSS fixes, tower pseudoranges) and its towers as an almanac.
//! - [`simulator_source`]: [`SimulatorSource`] (one scenario vehicle) and its [`TruthLog`].
//! - [`signal_source`]: [`SignalSource`], the same vehicle at the signal level: synthesised
//!   baseband through the cdma2000 or the LTE receiver.
//! - [`live_source`]: [`LiveSource`], the cdma2000 or LTE receiver on live IQ blocks from a
//!   `cellnav-frontend` on the same host (iceoryx2), with the front end's health.
//! - [`config`]: [`AgentConfig`] with its defaults; [`config::choose_source`].
//! - [`pacing`]: [`pacing::Pacer`], wall-clock deadlines for source times.
//! - [`announce`]: the periodic announcement and its queryable.
//! - `outputs`: the publishers and the messages of one epoch.
//! - [`serve`](mod@serve): [`serve()`], [`serve_on`], [`AgentProgress`], [`AgentReport`].
//!
//! # Example
//! ```no_run
//! use cellnav_agent::{AgentConfig, SimulatorSource, serve};
//! use cellnav_sim::Scenario;
//!
//! # async fn run() -> anyhow::Result<()> {
//! let text = std::fs::read_to_string("scenarios/cdma_ground_5_4_2.toml")?;
//! let scenario = Scenario::from_toml_str(&text, "cdma_ground_5_4_2.toml")?;
//! let source = SimulatorSource::new(&scenario, "mapper")?;
//! let truth = source.truth(); // for an accuracy summary afterwards
//! let mut config = AgentConfig::new("demo", "mapper");
//! config.speed = 10.0;
//! config.zenoh.connect = vec!["tcp/127.0.0.1:7447".into()];
//! let (_trigger, shutdown) = cellnav_service_common::shutdown::channel();
//! let report = serve(config, Box::new(source), shutdown, None).await?;
//! println!("{} epochs, truth of {}", report.progress.epochs_published, truth.len());
//! # Ok(())
//! # }
//! ```
#![warn(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod announce;
pub mod config;
pub mod ins_source;
pub mod live_source;
mod outputs;
pub mod pacing;
pub mod serve;
pub mod signal_source;
pub mod simulator_source;
pub mod source;

pub use config::AgentConfig;
pub use ins_source::{InsScenarioSource, ins_almanac};
pub use live_source::{LiveConfig, LiveSource, LiveSystem};
pub use serve::{
    AgentProgress, AgentReport, SourceHealth, StopReason, serve, serve_on, serve_on_with_health,
    serve_with_health,
};
pub use signal_source::SignalSource;
pub use simulator_source::{SimulatorSource, TruthLog, almanac};
pub use source::{AgentEpoch, GnssState, MeasurementSource};
