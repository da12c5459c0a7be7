//! Measurement-level simulation of navigation with cellular signals of opportunity, after
//! Kassas, "Navigation with Cellular Signals of Opportunity" (Sections 3, 4, 5.3.2, 6.3.2,
//! 7.2).
//!
//! A TOML [`Scenario`] describes base stations (cdma2000 sectors and LTE eNodeBs, with
//! oscillators), vehicles (mappers that know their state from GNSS, navigators that do not)
//! with trajectories, and the receiver, propagation, sector-bias and multipath models. The
//! [`Simulator`] turns it into a stream of [`Epoch`]s holding, for every vehicle, its truth,
//! its GNSS fix (mappers) and its pseudoranges `rho = range + c dt_r - c dt_s + v + m`
//! (chapter eq. 3), with the DLL noise variance of eq. (17) (CDMA) or eq. (41) (LTE) at the
//! link's C/N0, and every term kept as truth.
//!
//! Pure library: no file or network I/O (the caller reads the scenario text). Deterministic:
//! the same scenario and seed give bit-identical epochs on every platform
//! ([`rng`]). No function panics on any input; bad scenarios are a [`SimError`] naming the
//! file, the field and the value.
//!
//! # Layout
//! - [`error`]: the error type, [`SimError`].
//! - [`rng`]: keyed ChaCha8 streams; uniform, normal (Box-Muller) and Laplace draws.
//! - [`scenario`]: the TOML structures with their defaults; [`scenario::validate`] holds
//!   the rules.
//! - [`trajectory`]: exact position and velocity of static, waypoint and orbit paths.
//! - [`clocks`]: two-state clock truth (eq. 1-2) and the sector discrepancy (eq. 45-47).
//! - [`link`]: link budget, sector pattern, DLL ranging sigma and Doppler.
//! - [`impairments`]: per-link shadowing, multipath and NLOS outliers.
//! - [`measurement`]: the output types ([`Epoch`], [`Pseudorange`], ...).
//! - [`simulator`]: [`Simulator`], the epoch iterator.
//! - [`offline`]: a scenario through the mapper and navigator estimators, scored against truth.
//! - [`report`]: the run summary ([`report::RunReport`]).
//!
//! # Example
//! ```
//! use cellnav_sim::{Scenario, Simulator};
//!
//! let text = r#"
//!     name = "doc"
//!     duration_s = 2
//!     seed = 42
//!     origin = { lat_deg = 33.97, lon_deg = -117.33, height_m = 300 }
//!
//!     [[bts]]
//!     id = "north"
//!     system = "cdma"
//!     position_m = [0, 1500, 30]
//!     carrier_hz = 882.75e6
//!     pn_offset = 20
//!
//!     [[bts]]
//!     id = "east"
//!     system = "lte"
//!     position_m = [1200, -300, 25]
//!     carrier_hz = 1955e6
//!     pci = 216
//!
//!     [[vehicles]]
//!     id = "car"
//!     role = "navigator"
//!     trajectory = { type = "orbit", center_m = [0, 0, 2], radius_m = 200, speed_mps = 10 }
//! "#;
//! let scenario = Scenario::from_toml_str(text, "doc.toml")?;
//! let epochs: Vec<_> = Simulator::new(&scenario)?.collect();
//! assert_eq!(epochs.len(), 20); // 10 Hz, t = 0 .. 1.9 s
//! let car = &epochs[5].vehicles[0];
//! assert_eq!(car.pseudoranges.len(), 2);
//! for pr in &car.pseudoranges {
//!     let t = &pr.truth;
//!     let eq3 = t.range_m + t.rx_clock_bias_m - t.tx_clock_bias_m + t.noise_m + t.multipath_m;
//!     assert_eq!(pr.pseudorange_m, eq3);
//!     assert!(pr.cn0_db_hz > 30.0 && pr.sigma_m > 0.0);
//! }
//! // Same scenario, same seed: the same numbers.
//! let again: Vec<_> = Simulator::new(&scenario)?.collect();
//! assert_eq!(epochs, again);
//! # Ok::<(), cellnav_sim::SimError>(())
//! ```
#![warn(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod clocks;
pub mod error;
pub mod impairments;
pub mod ins_scenario;
pub mod link;
pub mod measurement;
pub mod offline;
pub mod report;
pub mod rng;
pub mod scenario;
#[cfg(feature = "signal")]
pub mod signal;
pub mod simulator;
pub mod trajectory;

pub use error::SimError;
pub use measurement::{
    Epoch, GnssFix, Pseudorange, PseudorangeTruth, SitePrior, TransmitterInfo, TransmitterTruth,
    TxId, VehicleEpoch, VehicleTruth,
};
pub use scenario::{Role, Scenario, System};
pub use simulator::Simulator;
pub use trajectory::Trajectory;
