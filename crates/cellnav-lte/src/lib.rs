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
//! Sequences and framing:
//! - [`gold`]: the pseudo-random sequence `c(n)` (TS 36.211 §7.2).
//! - [`pss`]: Zadoff-Chu PSS, roots 25/29/34 (§6.11.1).
//! - [`sss`]: SSS for 168 x 3 identities and subframes 0/5 (§6.11.2).
//! - [`crs`]: cell-specific reference signals for ports 0-3 (§6.10.1).
//! - [`numerology`]: chapter Table 4 bandwidths and CP lengths (§6.12).
//! - [`ofdm`]: OFDM (de)modulation of the resource grid (§6.12).
//! - [`frame`]: FDD/TDD frame timing, PSS/SSS/PBCH positions (§4, §6.6.4, §6.11).
//!
//! Broadcast channel (chapter Figure 33):
//! - [`mib`]: the 24-bit MIB (TS 36.331).
//! - [`rate_match`]: sub-block interleaver and circular buffer (TS 36.212 §5.1.4.2).
//! - [`pbch`]: CRC with port mask, tail-biting convolutional code, scrambling, QPSK
//!   (TS 36.212 §5.3.1, TS 36.211 §6.6).
//! - [`transmit_diversity`]: layer mapping / SFBC precoding for 1, 2, 4 ports and combining
//!   (§6.3.3.3, §6.3.4.3).
//! - [`pbch_mapping`]: PBCH resource elements (§6.6.4).
//! - [`transmitter`]: whole frames per antenna port, for simulation.
//!
//! Receiver (chapter Figure 30):
//! - [`cell_search`]: PSS FFT correlation over a CFO grid (chapter eqs. (20)-(21)), SSS, duplex
//!   and CP detection, then MIB decoding.
//! - `known_sss`: SSS detection of a known neighbour, summed over every 5 ms pair, and its
//!   frame start refined from its own SSS (a same-root PSS can lend it a wrong lag).
//! - [`sync_cancel`]: the PSS and SSS of the cells already tracked, rebuilt from their loops'
//!   timing and Doppler, fitted jointly by least squares and subtracted before another cell's
//!   SSS is correlated or searched for (synchronised eNodeBs send them in the same symbols).
//! - [`pss_search`]: the PSS correlation itself and the decimation to 1.92 Msps.
//! - [`cfo`]: mixing, van de Beek CP estimator (chapter Section 6.2.1), split-correlation CFO.
//! - [`channel_estimate`]: CRS channel estimates (chapter eq. (24)) and port coherence.
//! - [`pbch_rx`]: PBCH demodulation with blind port and 40 ms offset search.
//! - [`crs_detect`]: port count and bandwidth from the CRS alone.
//! - [`crs_timing`]: CFR -> CIR (chapter eqs. (24)-(25)) and first-peak TOA.
//! - [`tracking`]: SSS tracking with an FLL-assisted PLL and a DLL (chapter Section 6.2.3,
//!   eqs. (22)-(23)) with the coherent, dot-product or early-power-minus-late-power
//!   discriminator of Section 6.3, first or second order.
//! - [`pseudorange`]: C/N0 from an untransmitted SSS, the closed-loop standard deviations of
//!   eqs. (30), (41) and (43), the CRS timing correction.
//! - `channel`: one cell's tracking channel (loops, C/N0, loss, pseudoranges, the CRS timing
//!   smoothed by a carrier-carried Hatch filter and fed back to where the CRS are read).
//! - [`receiver`]: the streaming multi-cell receiver (search, MIB, one channel per cell,
//!   neighbours by identity, events out).
//!
//! System information (chapter Section 6.2.2):
//! - [`control`]: PCFICH, PHICH groups, PDCCH with DCI formats 0/1A/1C (CRC-16 RNTI masking),
//!   PDSCH resource mapping, modulation, scrambling and equalisation, and the SI decoder that
//!   searches a capture for SI-RNTI grants and decodes the PDSCH they schedule.
//! - [`dlsch`]: the DL-SCH transport channel: CRC-24A, code block segmentation with CRC-24B,
//!   the turbo code (QPP interleaver, scaled max-log-MAP decoder), rate matching, and the
//!   TS 36.213 transport block sizes.
//! - [`si_broadcast`]: the transmit side for simulation: SIB1 (subframe 5 of even SFNs) and the
//!   SystemInformation message with SIB4 in its SI window, each with PCFICH, SI-RNTI DCI 1A
//!   and PDSCH (TS 36.331 §5.2.1.2, §5.2.3).
//! - [`si_receiver`]: the receiver's SIB1 then SIB4 decoding of the serving cell; the SIB4
//!   neighbours are then searched by identity like configured ones.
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

mod acquisition;
pub mod cell_search;
pub mod cfo;
pub mod cfo_alias;
mod channel;
pub mod channel_estimate;
pub mod control;
pub mod crs;
pub mod crs_detect;
pub mod crs_timing;
pub mod dlsch;
pub mod error;
mod events;
pub mod frame;
pub mod gold;
mod known_sss;
pub mod mib;
pub mod numerology;
pub mod ofdm;
pub mod pbch;
pub mod pbch_mapping;
pub mod pbch_rx;
pub mod pseudorange;
pub mod pss;
pub mod pss_search;
pub mod rate_match;
pub mod receiver;
pub mod scan;
pub mod si_broadcast;
pub mod si_receiver;
pub mod sss;
pub mod sync_cancel;
pub mod tracking;
pub mod transmit_diversity;
pub mod transmitter;

pub use cell_search::{
    CellSearchConfig, CellSearchResult, decode_mib, search_cell, search_known_cell,
};
pub use error::LteError;
pub use mib::Mib;
pub use ofdm::{Bandwidth, CyclicPrefix};
pub use pbch_rx::MibDecode;
pub use receiver::{LteReceiver, PseudorangeEpoch, ReceiverConfig, ReceiverEvent};
