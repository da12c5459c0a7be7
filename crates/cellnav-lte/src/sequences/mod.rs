//! Sequences and numerology: the pseudo-random, synchronisation and reference sequences, the
//! bandwidths and cyclic prefixes, OFDM and the frame structures.
//!
//! - [`gold`]: the pseudo-random sequence `c(n)` (TS 36.211 §7.2).
//! - [`pss`]: Zadoff-Chu PSS, roots 25/29/34 (§6.11.1).
//! - [`sss`]: SSS for 168 x 3 identities and subframes 0/5 (§6.11.2).
//! - [`crs`]: cell-specific reference signals for ports 0-3 (§6.10.1).
//! - [`numerology`]: chapter Table 4 bandwidths and CP lengths (§6.12).
//! - [`ofdm`]: OFDM (de)modulation of the resource grid (§6.12).
//! - [`frame`]: FDD/TDD frame timing, PSS/SSS/PBCH positions, TDD uplink-downlink
//!   configurations (§4, §6.6.4, §6.11).

pub mod crs;
pub mod frame;
pub mod gold;
pub mod numerology;
pub mod ofdm;
pub mod pss;
pub mod sss;
