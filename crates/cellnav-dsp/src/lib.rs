//! Signal-processing building blocks shared by the cellnav receivers (cdma2000 and LTE) and by
//! the analytical ranging models of the estimators (Kassas, "Navigation with Cellular Signals
//! of Opportunity", Sections 5 and 6). Pure: sample buffers in, sample buffers out.
//!
//! # Layout
//! - [`pulse_shape`]: the cdma2000 baseband FIR of chapter Table 3, its band-limited continuous
//!   pulse and the autocorrelation
//!   `R_c(tau)` of the pulse-shaped short code, with its derivative.
//! - [`crc`]: MSB-first CRCs over bit slices: CRC-30 of IS-95 sync/paging messages, CRC-8/16/
//!   24A/24B of TS 36.212 §5.1.1.
//! - [`conv`]: rate-1/n convolutional codes (IS-95 K = 9, LTE tail-biting K = 7) and soft
//!   Viterbi decoding.
//! - [`iq`]: IQ sample formats (cf32_le, ci16_le, ci8, cu8), SigMF metadata, raw-file
//!   descriptions and a streaming block decoder.
//! - [`resample`]: a streaming polyphase windowed-sinc resampler for arbitrary rate ratios.
//! - [`nco`]: numerically controlled oscillator and carrier wipe-off.
//! - [`loop_filter`]: PLL filters of order 1-3, the FLL-assisted PLL of chapter eqs. (22)-(23)
//!   and the DLL filter of chapter eqs. (11) and (15).
//! - [`DspError`] (module [`error`]): the crate's error type.
//!
//! # Example
//! ```
//! use cellnav_dsp::pulse_shape::CdmaAutocorrelation;
//! let r = CdmaAutocorrelation::new();
//! assert!((r.value(0.0) - 1.0).abs() < 1e-12);
//! assert!(r.value(1.0) < 0.5);
//! ```
#![warn(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod conv;
pub mod crc;
pub mod error;
pub mod iq;
pub mod loop_filter;
pub mod nco;
pub mod pulse_shape;
pub mod resample;

pub use error::DspError;
