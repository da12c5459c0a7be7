//! The broadcast channel (chapter Figure 33) and the transmitter that sends it in simulation.
//!
//! - [`mib`]: the 24-bit MIB (TS 36.331).
//! - [`rate_match`]: sub-block interleaver and circular buffer (TS 36.212 §5.1.4.2).
//! - [`pbch`]: CRC with port mask, tail-biting convolutional code, scrambling, QPSK
//!   (TS 36.212 §5.3.1, TS 36.211 §6.6); decoding of one frame or of the frames of a 40 ms
//!   period combined.
//! - [`transmit_diversity`]: layer mapping / SFBC precoding for 1, 2, 4 ports and combining
//!   (§6.3.3.3, §6.3.4.3).
//! - [`pbch_mapping`]: PBCH resource elements (§6.6.4).
//! - [`transmitter`]: whole frames per antenna port, for simulation.

pub mod mib;
pub mod pbch;
pub mod pbch_mapping;
pub mod rate_match;
pub mod transmit_diversity;
pub mod transmitter;
