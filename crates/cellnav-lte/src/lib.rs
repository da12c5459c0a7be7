//! LTE downlink for navigation with cellular signals of opportunity (Kassas, "Navigation with
//! Cellular Signals of Opportunity", Section 6): the synchronisation and reference sequences,
//! OFDM framing for every bandwidth, the PBCH/MIB chain in both directions, a transmitter for
//! simulation, and the receiver front stages (cell search with carrier-offset search, SSS
//! detection, MIB decoding with blind port and 40 ms detection).
//!
//! Pure signal processing: no I/O. Samples are `Complex32` at `N_c * 15 kHz` (1.92 Msps for the
//! 128-point FFT, ..., 30.72 Msps for 2048). Standards cited: TS 36.211 (physical channels),
//! TS 36.212 (coding), TS 36.331 (MIB).
//!
//! # Layout
//! The modules sit in four groups, each a folder with its own index; every module is also
//! re-exported at the crate root (`cellnav_lte::pbch`, `cellnav_lte::scan`, ...):
//! - [`sequences`]: sequences and numerology ([`gold`], [`pss`], [`sss`], [`crs`],
//!   [`numerology`], [`ofdm`], [`frame`]).
//! - [`broadcast`]: the broadcast channel and the simulation transmitter ([`mib`],
//!   [`rate_match`], [`pbch`], [`transmit_diversity`], [`pbch_mapping`], [`transmitter`]).
//! - [`receiver`] (chapter Figure 30): acquisition, tracking and pseudoranges, and the
//!   streaming [`LteReceiver`] ([`cell_search`], [`scan`], [`sync_cancel`], [`pss_search`],
//!   [`cfo`], [`cfo_alias`], [`channel_estimate`], [`pbch_rx`], [`crs_detect`],
//!   [`crs_timing`], [`tracking`], [`pseudorange`]).
//! - [`system_information`] (chapter Section 6.2.2): [`control`], [`dlsch`],
//!   [`si_broadcast`], [`si_receiver`].
//!
//! [`error`] is shared by all of them.
//!
//! # Example
//! ```
//! use cellnav_lte::cell_search::{decode_mib, search_cell, CellSearchConfig};
//! use cellnav_lte::frame::DuplexMode;
//! use cellnav_lte::mib::{Mib, PhichDuration, PhichResource};
//! use cellnav_lte::ofdm::{Bandwidth, CyclicPrefix};
//! use cellnav_lte::transmitter::{build_frame, modulate_frame, CellConfig};
//!
//! let mib = Mib::new(Bandwidth::Mhz1_4, PhichDuration::Normal, PhichResource::One, 28).unwrap();
//! let cfg = CellConfig { cell_id: 150, cp: CyclicPrefix::Normal, duplex: DuplexMode::Fdd, n_ports: 2, mib };
//! let grid = build_frame(&cfg, 28).unwrap();
//! let ports = modulate_frame(&grid, 6, 128, CyclicPrefix::Normal).unwrap();
//! // Two antennas through different flat channels, received 500 samples late.
//! let mut rx = vec![num_complex::Complex32::new(0.0, 0.0); 500];
//! rx.extend(ports[0].iter().zip(&ports[1]).map(|(a, b)| a * 0.8 + b * num_complex::Complex32::new(0.0, 0.6)));
//! let rx = cellnav_lte::cfo::mix(&rx, 42_000.0, 1.92e6); // a 42 kHz carrier offset
//!
//! let cell = search_cell(&rx, 128, &CellSearchConfig::default()).unwrap();
//! assert_eq!((cell.cell_id, cell.frame_start), (150, 500));
//! assert!((cell.cfo_hz - 42_000.0).abs() < 10.0);
//! let decoded = decode_mib(&rx, 128, &cell).unwrap();
//! assert_eq!((decoded.mib, decoded.n_ports, decoded.sfn), (mib, 2, 28));
//! ```
#![warn(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod broadcast;
pub mod error;
pub mod receiver;
pub mod sequences;
pub mod system_information;

pub use broadcast::{mib, pbch, pbch_mapping, rate_match, transmit_diversity, transmitter};
pub(crate) use receiver::{acquisition, channel, events, known_sss};
pub use receiver::{
    cell_search, cfo, cfo_alias, channel_estimate, crs_detect, crs_timing, pbch_rx, pseudorange,
    pss_search, scan, sync_cancel, tracking,
};
pub use sequences::{crs, frame, gold, numerology, ofdm, pss, sss};
pub use system_information::{control, dlsch, si_broadcast, si_receiver};

pub use cell_search::{
    CellSearchConfig, CellSearchResult, decode_mib, search_cell, search_known_cell,
};
pub use error::LteError;
pub use mib::Mib;
pub use ofdm::{Bandwidth, CyclicPrefix};
pub use pbch_rx::MibDecode;
pub use receiver::{LteReceiver, PseudorangeEpoch, ReceiverConfig, ReceiverEvent};
