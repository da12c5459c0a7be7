//! What acquisition's stages share: the acquisition rate, the cell-search settings, a detected
//! cell and an SSS hypothesis (a leaf module: [`crate::cell_search`], `known_sss`,
//! [`crate::pss_search`] and [`crate::scan`] all use these, and none of them is used here).

use crate::frame::DuplexMode;
use crate::ofdm::{CyclicPrefix, SUBCARRIER_SPACING_HZ};
use crate::sss::SssSubframe;

/// FFT size of the acquisition rate (1.92 Msps).
pub(crate) const ACQ_FFT: usize = 128;
/// Acquisition sample rate.
pub(crate) const ACQ_RATE_HZ: f64 = ACQ_FFT as f64 * SUBCARRIER_SPACING_HZ;
/// Cell-search settings.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSearchConfig {
    /// Carrier offsets `-max_cfo_hz ..= +max_cfo_hz` are searched (default 100 kHz).
    pub max_cfo_hz: f64,
    /// Coarse CFO bin spacing (default 5 kHz: at most 2.5 kHz error, a coherent loss of
    /// `sinc(2.5 kHz * 66.7 us)` = 0.4 dB over the PSS symbol).
    pub cfo_step_hz: f64,
    /// Minimum normalised PSS correlation `|c|^2 / (E_t E_r)`. Default 0.15: with noise alone
    /// the statistic is about Beta(1, 84) (85 independent samples in the band kept), so the
    /// chance to exceed 0.15 is `e^-13` per trial, below 1e-3 over a 10 ms, 41-bin search.
    pub pss_threshold: f64,
    /// Minimum normalised SSS correlation `|sum Y H* d| / sqrt(sum |Y|^2 sum |H|^2)`. Default
    /// 0.5: noise alone exceeds it with probability `e^(-62 * 0.25)` = 2e-7 per trial, about
    /// 1e-3 over 4 hypotheses x 336 sequences x the candidates.
    pub sss_threshold: f64,
    /// PSS peaks examined with the SSS (default 6: the true peak, its Zadoff-Chu
    /// delay-Doppler aliases one subcarrier away, and the other roots).
    pub candidates: usize,
    /// Longest stretch searched for the PSS, in seconds (default 20 ms, two frames; the
    /// receiver's [`crate::scan`] combines every half frame of it).
    pub max_search_s: f64,
    /// False-alarm probability per search of [`crate::scan`] (default 1e-3), from which its
    /// PSS and SSS thresholds follow.
    pub p_false_alarm: f64,
    /// Most cells one [`crate::scan`] reports (default 8).
    pub max_cells: usize,
    /// Once a cell is found, further cells are searched for within this distance of its
    /// carrier offset (Hz, default 5 kHz: eNodeBs hold their carrier within 0.05 ppm,
    /// TS 36.104 §6.5.1, 130 Hz at 2.6 GHz; a vehicle's Doppler adds a few hundred hertz).
    pub neighbour_cfo_hz: f64,
    /// Largest error of the receiver's oscillator (ppm, default 100: an rtl-sdr without a
    /// TCXO); with the tuned centre it bounds the raster offsets [`crate::scan`] considers for
    /// each carrier offset, each with its own sampling offset.
    pub max_clock_ppm: f64,
}

impl Default for CellSearchConfig {
    fn default() -> Self {
        Self {
            max_cfo_hz: 100e3,
            cfo_step_hz: 5e3,
            pss_threshold: 0.15,
            sss_threshold: 0.5,
            candidates: 6,
            max_search_s: 20e-3,
            p_false_alarm: 1e-3,
            max_cells: 8,
            neighbour_cfo_hz: 5e3,
            max_clock_ppm: 100.0,
        }
    }
}

/// A detected cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSearchResult {
    /// Physical cell identity `3 N_ID^(1) + N_ID^(2)`.
    pub cell_id: u16,
    /// `N_ID^(1)` from the SSS.
    pub n_id_1: u16,
    /// `N_ID^(2)` from the PSS.
    pub n_id_2: u8,
    /// Duplex mode found from the SSS-PSS distance.
    pub duplex: DuplexMode,
    /// CP length found from the SSS-PSS distance.
    pub cp: CyclicPrefix,
    /// Which SSS was seen (its subframe, 0 or 5).
    pub sss_subframe: SssSubframe,
    /// Input-rate sample index of the useful part of the PSS detected.
    pub pss_sample: usize,
    /// Input-rate sample index of the start of the frame holding that PSS (negative when the
    /// frame began before the buffer).
    pub frame_start: i64,
    /// Carrier frequency offset (Hz, sign as in `cfo`).
    pub cfo_hz: f64,
    /// Normalised PSS correlation of the peak (0..=1).
    pub pss_metric: f64,
    /// Normalised SSS correlation of the best sequence (0..=1; from [`crate::scan`], its
    /// mean over the half frames searched).
    pub sss_metric: f64,
    /// The threshold `sss_metric` had to exceed.
    pub sss_threshold: f64,
    /// 5 ms half frames whose PSS/SSS pairs were combined (1 for a single-window search).
    pub half_frames: usize,
    /// The part of `cfo_hz` that does not move the code (Hz): `cfo_hz + epsilon f_c`, what
    /// the user's tuning put between the centre and the cell's carrier (a multiple of the
    /// 100 kHz raster away) plus, on a dongle, its tuner's fractional-N step; the rest,
    /// `-epsilon f_c`, is the crystal's error (0 without a carrier frequency).
    pub raster_offset_hz: f64,
    /// Sampling-clock offset `epsilon` (ppm): measured from the PSS timing over the search
    /// stretch by the scan (`crate::scan`), else `-(cfo - raster) / f_c` when one crystal
    /// drives the receiver's oscillator and sampling clock (0 without a carrier frequency).
    pub sampling_offset_ppm: f64,
}

/// SSS hypothesis test around a PSS at `lag` of the CFO-corrected 1.92 Msps signal `y`.
pub(crate) struct SssHit {
    pub(crate) metric: f64,
    pub(crate) duplex: DuplexMode,
    pub(crate) cp: CyclicPrefix,
    pub(crate) n_id_1: u16,
    pub(crate) subframe: SssSubframe,
}
