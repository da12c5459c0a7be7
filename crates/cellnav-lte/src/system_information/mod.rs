//! System information (chapter Section 6.2.2): the control and shared channels that carry it,
//! the DL-SCH transport channel, its simulated broadcast and the receiver's decoding stage.
//!
//! - [`control`]: PCFICH, PHICH groups, PDCCH with DCI formats 1A/1C (CRC-16 RNTI masking),
//!   PDSCH resource mapping, modulation, scrambling and equalisation, FDD and TDD, and the SI
//!   decoder that searches a capture for SI-RNTI grants and decodes the PDSCH they schedule.
//! - [`dlsch`]: the DL-SCH transport channel: CRC-24A, code block segmentation with CRC-24B,
//!   the turbo code (QPP interleaver, scaled max-log-MAP decoder), rate matching, and the
//!   TS 36.213 transport block sizes.
//! - [`si_broadcast`]: the transmit side for simulation: SIB1 (subframe 5 of even SFNs) and the
//!   SystemInformation message with SIB4 in its SI window, each with PCFICH, SI-RNTI DCI 1A
//!   and PDSCH (TS 36.331 §5.2.1.2, §5.2.3).
//! - [`si_receiver`]: the receiver's SIB1 then SIB4 decoding of the serving cell; the SIB4
//!   neighbours are then searched by identity like configured ones.

pub mod control;
pub mod dlsch;
pub mod si_broadcast;
pub mod si_receiver;
