//! The streaming multi-cell LTE receiver of chapter Figure 30: complex baseband blocks in, at
//! any rate of at least 1.92 Msps (resampled with `cellnav_dsp::resample::Resampler` to the
//! next rate of chapter Table 4 when it is not one of them); cell search and MIB decoding; one
//! tracking channel per cell (SSS loops of [`crate::tracking`] and the CRS timing of
//! [`crate::crs_timing`]), including weak neighbours whose identities are configured or listed
//! in the serving cell's SIB4 (`si_receiver`: SIB1, then the SI message with SIB4, chapter
//! Section 6.2.2); and events out: cell found, MIB, system information, lost, pseudorange.
//!
//! Times are seconds from the first sample pushed, on the processing-rate clock; sample
//! indices in the reported [`CellSearchResult`]s are processing-rate samples from the first
//! sample. A resampler delays every cell alike (a common receiver clock bias). Pseudoranges are
//! `c` times the code (frame) start time and so are ambiguous modulo `c * 10 ms` = 2998 km,
//! like GPS code phases; differences between cells are what navigation uses (chapter eq. (10)).
//!
//! A lost cell is searched for again by identity (every `research_interval_s`, or blindly
//! with the rest when no cell is tracked) and, found, takes its old channel's place: a new
//! [`ReceiverEvent::CellFound`], its lock time from zero.
//!
//! Limits: the search finds the strongest cell blindly and others only by identity
//! (configured, or from SIB4); only the first cell's SI is decoded; a cell's carrier offset is
//! known modulo 100 Hz from its sync signals, the multiple comes from the CRS alias test of
//! [`crate::cfo_alias`], for FDD cells only.
//!
//! # Example
//! ```
//! use cellnav_lte::frame::DuplexMode;
//! use cellnav_lte::mib::{Mib, PhichDuration, PhichResource};
//! use cellnav_lte::ofdm::{Bandwidth, CyclicPrefix};
//! use cellnav_lte::receiver::{LteReceiver, ReceiverConfig, ReceiverEvent};
//! use cellnav_lte::transmitter::{build_frame, modulate_frame, CellConfig};
//!
//! let mib = Mib::new(Bandwidth::Mhz1_4, PhichDuration::Normal, PhichResource::One, 0).unwrap();
//! let cfg = CellConfig { cell_id: 42, cp: CyclicPrefix::Normal, duplex: DuplexMode::Fdd, n_ports: 1, mib };
//! let mut x = vec![num_complex::Complex32::new(0.0, 0.0); 700];
//! for sfn in 0..5 {
//!     x.extend(modulate_frame(&build_frame(&cfg, sfn).unwrap(), 6, 128, cfg.cp).unwrap().remove(0));
//! }
//! let mut rx = LteReceiver::new(ReceiverConfig::new(1.92e6)).unwrap();
//! let mut events = Vec::new();
//! for block in x.chunks(5000) {
//!     events.extend(rx.push(block).unwrap());
//! }
//! events.extend(rx.finish().unwrap());
//! assert!(matches!(events[0], ReceiverEvent::CellFound(ref c) if c.cell_id == 42));
//! let first = events.iter().find_map(|e| match e {
//!     ReceiverEvent::Pseudorange(p) => Some(p.clone()),
//!     _ => None,
//! }).unwrap();
//! // The frames start 700 samples (364.6 us) after the first sample.
//! assert!((first.code_start_s * 1.92e6 - 700.0).abs() < 0.1);
//! ```
//!
//! # Layout
//! - `acquisition` (a leaf): the acquisition rate and the types the search stages share.
//! - [`cell_search`]: PSS FFT correlation over a CFO grid (chapter eqs. (20)-(21)), SSS, duplex
//!   and CP detection, then MIB decoding.
//! - `known_sss`: SSS detection of a known neighbour, summed over every 5 ms pair, and its
//!   frame start refined from its own SSS (a same-root PSS can lend it a wrong lag).
//! - [`scan`]: the search over a whole stretch, every half frame combined non-coherently.
//! - [`sync_cancel`]: the PSS and SSS of the cells already tracked, rebuilt from their loops'
//!   timing and Doppler, fitted jointly by least squares and subtracted.
//! - [`pss_search`]: the PSS correlation itself and the decimation to 1.92 Msps.
//! - [`cfo`], [`cfo_alias`]: mixing, the van de Beek CP estimator (chapter Section 6.2.1),
//!   split-correlation CFO; the n x 100 Hz alias of an offset from the CRS.
//! - [`channel_estimate`]: CRS channel estimates (chapter eq. (24)) and port coherence.
//! - [`pbch_rx`]: PBCH demodulation with blind port and 40 ms offset search, frames combined.
//! - [`crs_detect`]: port count, bandwidth and presence from the CRS alone.
//! - [`crs_timing`]: CFR -> CIR (chapter eqs. (24)-(25)) and first-peak TOA.
//! - [`tracking`]: SSS tracking with an FLL-assisted PLL and a DLL (chapter Section 6.2.3).
//! - [`pseudorange`]: C/N0, the closed-loop standard deviations of eqs. (30), (41) and (43),
//!   the CRS timing correction.
//! - `channel`: one cell's tracking channel.
//! - `events` (a leaf): the settings, cell states and events the stages above and the
//!   system-information stage exchange, re-exported here.
//! - `stream`: [`LteReceiver`] itself.

pub(crate) mod acquisition;
pub mod cell_search;
pub mod cfo;
pub mod cfo_alias;
pub(crate) mod channel;
pub mod channel_estimate;
pub mod crs_detect;
pub mod crs_timing;
pub(crate) mod events;
pub(crate) mod known_sss;
pub mod pbch_rx;
pub mod pseudorange;
pub mod pss_search;
pub mod scan;
mod stream;
pub mod sync_cancel;
pub mod tracking;

pub use events::{
    CellStatus, Confirmation, PseudorangeEpoch, ReceiverConfig, ReceiverEvent, SystemInfo,
};
pub use stream::LteReceiver;
