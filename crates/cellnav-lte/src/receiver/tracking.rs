//! SSS tracking (chapter Section 6.2.3, Figure 38): once per frame (`T_sub = 10 ms`) the
//! subframe-0 SSS is correlated with a local replica at the estimated code start time (prompt)
//! and half a spacing either side (early, late); an FLL-assisted PLL (chapter eqs. (22)-(23),
//! `cellnav_dsp::loop_filter::FllAssistedPll`) tracks the carrier with the `atan2` phase
//! discriminator and the `atan2` frequency discriminator, and a carrier-aided DLL with the
//! normalised dot-product discriminator tracks the code start time
//! `t_{k+1} = t_k - T_sub (v_DLL + f_D / f_c)`.
//!
//! The correlators work in the frequency domain on the 62 SSS subcarriers of one FFT window:
//! a replica delayed by `tau` is `d(k) e^{-j 2 pi f_k tau}`, so
//! `S(tau) = sum_k Y(k) d(k) e^{+j 2 pi f_k tau}` gives any fractional delay.
//!
//! Discriminator normalisation: the chapter's `Gamma = T_c / (2 (E|S_p|^2 - 2 sigma^2))` makes
//! the dot product equal the timing error for a triangular correlation. The SSS correlation is
//! the band-limited `R(tau) = (1/62) sum_k cos(2 pi f_k tau)`, whose early-minus-late slope is
//! `2 |R'(Delta)|`, so here `Gamma = 1 / (2 |R'(Delta)| (E|S_p|^2 - 2 sigma^2))`, giving
//! `e_DLL = -(tau_true - tau_prompt)` in seconds near lock. `sigma^2` is measured as the chapter
//! describes, by correlating with an SSS that is not transmitted (another `N_ID^(1)`, chosen
//! with a zero inner product so that a flat channel leaks nothing into it).
//!
//! Pull-in: the FLL discriminator is unambiguous within `+-1 / (2 T_sub) = +-50 Hz`, so the
//! acquisition CFO must be that good (it is, see `cell_search`).

use crate::acquisition::CellSearchResult;
use crate::crs_timing::subcarrier_freq_hz;
use crate::error::{LteError, invalid};
use crate::frame::{DuplexMode, FrameTiming, sss_symbols};
use crate::ofdm::{CyclicPrefix, Ofdm, SUBCARRIER_SPACING_HZ};
use crate::pss::pss_subcarrier;
use crate::sss::{SssSubframe, sss_sequence};
use crate::sync_cancel::{SyncCanceller, SyncInterferer};
use cellnav_dsp::loop_filter::{DllFilter, FllAssistedPll, code_start_time_update};
use num_complex::{Complex32, Complex64};

/// SSS bandwidth `W_SSS = 63 x 15 kHz` (chapter Section 6.2.3); `T_c = 1 / W_SSS`.
pub const SSS_BANDWIDTH_HZ: f64 = 945e3;
/// Frame period, the subaccumulation interval `T_sub` (chapter Section 6.2.3).
pub const T_SUB_S: f64 = 10e-3;

/// The DLL discriminator (chapter Section 6.3), each normalised to read the timing error in
/// seconds near lock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DllDiscriminator {
    /// Coherent baseband: the in-phase early minus late, `Re{S_e - S_l}`, with the carrier
    /// phase tracked by the PLL (Section 6.3.1, closed loop eq. (30)); divided by
    /// `2 |R'(Delta)| A`, `A^2 = E|S_p|^2 - sigma^2`.
    Coherent,
    /// Dot product `Re{(S_e - S_l) S_p*}` (eqs. (33)-(36), closed loop eq. (41)); divided by
    /// `2 |R'(Delta)| (E|S_p|^2 - 2 sigma^2)` (the chapter's `Gamma`).
    #[default]
    DotProduct,
    /// Early power minus late power `|S_e|^2 - |S_l|^2` (eqs. (37)-(39), closed loop eq. (43));
    /// divided by `4 |R'(Delta)| R(Delta) A^2`.
    EarlyMinusLatePower,
}

/// The DLL loop filter's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DllOrder {
    /// First order, `v = 4 B_n e` (the loop of the chapter's closed-loop analysis, eqs.
    /// (29)-(30), (40)): carrier aiding must carry the dynamics.
    First,
    /// Second order (chapter Section 6.2.3, "similar to (23)"): follows a code-rate offset
    /// without aiding.
    #[default]
    Second,
}

/// Loop settings.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingConfig {
    /// PLL noise bandwidth (chapter Figure 39: 4 Hz).
    pub pll_bandwidth_hz: f64,
    /// FLL noise bandwidth (chapter: 0.2 Hz).
    pub fll_bandwidth_hz: f64,
    /// DLL noise bandwidth (chapter: 0.001 Hz for a static receiver).
    pub dll_bandwidth_hz: f64,
    /// Early-late spacing in chips `T_c` (default 1: early and late at `+-T_c / 2`).
    pub early_late_chips: f64,
    /// Carrier frequency for carrier aiding `f_D / f_c`; `None` disables aiding (e.g. when the
    /// sample clock is not locked to the local oscillator).
    pub carrier_hz: Option<f64>,
    /// DLL discriminator (default the dot product of chapter Section 6.2.3).
    pub discriminator: DllDiscriminator,
    /// DLL loop order (default second).
    pub dll_order: DllOrder,
    /// Frequency pull-in after acquisition (s, default 0.3; 0: none): the FLL alone, at
    /// `pull_in_fll_bandwidth_hz`, before the FLL-assisted PLL of eqs. (22)-(23) takes over
    /// at the acquisition's frequency thus refined. The chapter's 0.2 Hz FLL and 4 Hz PLL
    /// cannot pull in the tens of Hz a short acquisition leaves (a cell found as it comes
    /// back, its CFO from one PSS pair: 25 Hz at 44 dB-Hz); a 10 ms FLL can, within its
    /// `+-50 Hz`.
    pub pull_in_s: f64,
    /// FLL noise bandwidth during the pull-in (Hz, default 5).
    pub pull_in_fll_bandwidth_hz: f64,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            pll_bandwidth_hz: 4.0,
            fll_bandwidth_hz: 0.2,
            dll_bandwidth_hz: 0.001,
            early_late_chips: 1.0,
            carrier_hz: None,
            discriminator: DllDiscriminator::DotProduct,
            dll_order: DllOrder::Second,
            pull_in_s: 0.3,
            pull_in_fll_bandwidth_hz: 5.0,
        }
    }
}

/// Output of one tracking epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingEpoch {
    /// Code (frame) start time used for this epoch, seconds from sample 0.
    pub frame_start_s: f64,
    /// Doppler (carrier offset) estimate after the update, Hz.
    pub doppler_hz: f64,
    /// Prompt correlation.
    pub prompt: Complex64,
    /// `atan2` phase discriminator, rad.
    pub e_pll_rad: f64,
    /// Frequency discriminator, rad/s (0 on the first epoch).
    pub e_fll_rad_s: f64,
    /// Normalised dot-product discriminator, s.
    pub e_dll_s: f64,
}

/// The SSS tracking loops of one cell.
#[derive(Debug, Clone)]
pub struct SssTracker {
    ofdm: Ofdm,
    sample_rate_hz: f64,
    sss_offset: usize,
    replica: Vec<(usize, f64, f32)>,
    unused: Vec<f32>,
    half_spacing_s: f64,
    slope: f64,
    r_half: f64,
    cfg: TrackingConfig,
    pll: FllAssistedPll,
    /// The pull-in FLL and the epochs it has left.
    pull_in: Option<(FllAssistedPll, usize)>,
    dll: DllFilter,
    frame_start_s: f64,
    doppler_hz: f64,
    phase_rad: f64,
    last_window: Option<usize>,
    prev_prompt: Option<Complex64>,
    mean_power: Option<f64>,
    noise_var: Option<f64>,
    n_id_1: u16,
    n_id_2: u8,
    duplex: DuplexMode,
    cp: CyclicPrefix,
    /// The cell's carrier minus the tuned centre ([`CellSearchResult::raster_offset_hz`]):
    /// not part of the oscillator error that carries the code.
    raster_offset_hz: f64,
}

/// The SSS window start (stream sample) for an SSS whose useful part starts at `t_sss` with
/// prefix `cp`, other cells' symbols nearby at `others` (useful start, prefix): inside every
/// one's prefix when that is possible, so that each of them is a cyclic shift within the
/// window (their cancelled sync symbols leave nothing, their data on other subcarriers stays
/// orthogonal); otherwise `backoff` samples into our own prefix.
fn window_start(t_sss: f64, cp: usize, backoff: usize, others: &[(f64, usize)]) -> usize {
    let own = t_sss.floor() as usize - backoff;
    // Integer starts w with u - cp <= w <= u for our symbol and every other one.
    let mut lo = (t_sss - cp as f64).ceil();
    let mut hi = t_sss.floor();
    for &(u, c) in others {
        lo = lo.max((u - c as f64).ceil());
        hi = hi.min(u.floor());
    }
    if lo <= hi {
        ((lo + hi) / 2.0).floor() as usize
    } else {
        own
    }
}

/// Another cell's SSS (same root `n_id_2`, subframe 0 or 5) least correlated with `d`, the
/// SSS of cell `n_id_1` (the first one found when one is exactly orthogonal), and that inner
/// product.
fn least_correlated_sss(n_id_1: u16, n_id_2: u8, d: &[f32]) -> Result<(Vec<f32>, f32), LteError> {
    let mut best = (Vec::new(), f32::MAX);
    for n1 in (0..168u16).filter(|&n1| n1 != n_id_1) {
        for sf in [SssSubframe::Zero, SssSubframe::Five] {
            let cand = sss_sequence(n1, n_id_2, sf)?;
            let dot: f32 = cand.iter().zip(d).map(|(a, b)| a * b).sum::<f32>().abs();
            if dot < best.1 {
                best = (cand, dot);
                if dot == 0.0 {
                    return Ok(best);
                }
            }
        }
    }
    Ok(best)
}

/// The "orthogonal sequence that is not transmitted" of chapter Section 6.2.3 for the cell
/// whose SSS (subframe 0) is `d`: [`least_correlated_sss`] with what is left of `d` in it
/// projected out (no SSS of a root is exactly orthogonal to every other: the best leaves an
/// inner product of 2, a constant leak of the cell's own SSS at -30 dB that capped the C/N0
/// estimate near 50 dB-Hz), scaled back to `d`'s norm.
fn untransmitted_sequence(n_id_1: u16, n_id_2: u8, d: &[f32]) -> Result<Vec<f32>, LteError> {
    Ok(orthogonal_to(
        &least_correlated_sss(n_id_1, n_id_2, d)?.0,
        d,
    ))
}

/// `u` minus its projection on `d`, scaled to `|d|`: exactly orthogonal to `d` (in `f64`).
fn orthogonal_to(u: &[f32], d: &[f32]) -> Vec<f32> {
    let dd: f64 = d.iter().map(|&v| f64::from(v) * f64::from(v)).sum();
    let ud: f64 = u
        .iter()
        .zip(d)
        .map(|(&a, &b)| f64::from(a) * f64::from(b))
        .sum();
    let r: Vec<f64> = u
        .iter()
        .zip(d)
        .map(|(&a, &b)| f64::from(a) - ud / dd * f64::from(b))
        .collect();
    let rr: f64 = r.iter().map(|v| v * v).sum();
    r.iter().map(|v| (v * (dd / rr).sqrt()) as f32).collect()
}

fn dsp(e: cellnav_dsp::DspError) -> LteError {
    LteError::Dsp(e.to_string())
}

impl SssTracker {
    /// Starts tracking from an acquisition result (its frame start and CFO) for samples at
    /// `fft_size * 15 kHz`.
    pub fn new(
        cell: &CellSearchResult,
        fft_size: usize,
        cfg: TrackingConfig,
    ) -> Result<Self, LteError> {
        if !(cfg.early_late_chips > 0.0 && cfg.early_late_chips < 2.0) {
            return Err(invalid(
                "early_late_chips",
                cfg.early_late_chips,
                "0 < spacing < 2 chips",
            ));
        }
        if !(cfg.pull_in_s >= 0.0 && cfg.pull_in_s <= 60.0) {
            return Err(invalid("pull_in_s", cfg.pull_in_s, "0 ..= 60 s"));
        }
        let ofdm = Ofdm::new(fft_size, 6, cell.cp)?;
        let fs = fft_size as f64 * SUBCARRIER_SPACING_HZ;
        let timing = FrameTiming::new(fft_size, cell.cp)?;
        let sss_offset = timing.useful_start(sss_symbols(cell.duplex, cell.cp)[0]);
        let d = sss_sequence(cell.n_id_1, cell.n_id_2, SssSubframe::Zero)?;
        let replica: Vec<(usize, f64, f32)> = (0..62)
            .map(|n| {
                let k = pss_subcarrier(n, 6);
                (k, subcarrier_freq_hz(k, 6), d[n])
            })
            .collect();
        let unused = untransmitted_sequence(cell.n_id_1, cell.n_id_2, &d)?;
        let half_spacing_s = 0.5 * cfg.early_late_chips / SSS_BANDWIDTH_HZ;
        // |R'(Delta)| of R(tau) = (1/62) sum cos(2 pi f_k tau).
        let slope = replica
            .iter()
            .map(|&(_, f, _)| {
                2.0 * std::f64::consts::PI
                    * f
                    * (2.0 * std::f64::consts::PI * f * half_spacing_s).sin()
            })
            .sum::<f64>()
            / 62.0;
        let mut pll = FllAssistedPll::new(cfg.pll_bandwidth_hz, cfg.fll_bandwidth_hz, T_SUB_S)
            .map_err(dsp)?;
        pll.set_frequency_rad_s(2.0 * std::f64::consts::PI * cell.cfo_hz);
        let pull_in_epochs = (cfg.pull_in_s / T_SUB_S).round();
        let pull_in = if pull_in_epochs >= 1.0 {
            let mut fll =
                FllAssistedPll::new(cfg.pll_bandwidth_hz, cfg.pull_in_fll_bandwidth_hz, T_SUB_S)
                    .map_err(dsp)?;
            fll.set_frequency_rad_s(2.0 * std::f64::consts::PI * cell.cfo_hz);
            Some((fll, pull_in_epochs as usize))
        } else {
            None
        };
        let dll = match cfg.dll_order {
            DllOrder::First => DllFilter::first_order(cfg.dll_bandwidth_hz, 1.0, T_SUB_S),
            DllOrder::Second => DllFilter::second_order(cfg.dll_bandwidth_hz, T_SUB_S),
        }
        .map_err(dsp)?;
        // R(Delta) of the same correlation, for the power discriminator's normalisation.
        let r_half = replica
            .iter()
            .map(|&(_, f, _)| (2.0 * std::f64::consts::PI * f * half_spacing_s).cos())
            .sum::<f64>()
            / 62.0;
        Ok(Self {
            ofdm,
            sample_rate_hz: fs,
            sss_offset,
            replica,
            unused,
            half_spacing_s,
            slope,
            r_half,
            cfg,
            pll,
            pull_in,
            dll,
            frame_start_s: cell.frame_start as f64 / fs,
            doppler_hz: cell.cfo_hz,
            phase_rad: 0.0,
            last_window: None,
            prev_prompt: None,
            mean_power: None,
            noise_var: None,
            n_id_1: cell.n_id_1,
            n_id_2: cell.n_id_2,
            duplex: cell.duplex,
            cp: cell.cp,
            raster_offset_hz: cell.raster_offset_hz,
        })
    }

    /// This cell as [`crate::sync_cancel`] describes one (identity, frame start, Doppler).
    pub fn as_interferer(&self) -> SyncInterferer {
        SyncInterferer {
            n_id_1: self.n_id_1,
            n_id_2: self.n_id_2,
            duplex: self.duplex,
            cp: self.cp,
            frame_start_s: self.frame_start_s,
            doppler_hz: self.doppler_hz,
            drift: crate::scan::sampling_offset(
                self.doppler_hz,
                self.raster_offset_hz,
                self.cfg.carrier_hz,
            ),
        }
    }

    /// Current code (frame) start estimate, seconds from sample 0. Times the speed of light, a
    /// pseudorange up to the receiver and transmitter clock offsets (chapter eq. (10)).
    pub fn frame_start_s(&self) -> f64 {
        self.frame_start_s
    }

    /// FFT size of the sample rate tracked at.
    pub fn fft_size(&self) -> usize {
        self.ofdm.fft_size()
    }

    /// Current Doppler estimate, Hz.
    pub fn doppler_hz(&self) -> f64 {
        self.doppler_hz
    }

    /// Running means (weight 0.1 per epoch) of the prompt power `|S_p|^2` and of the
    /// interference-plus-noise power `|S_u|^2` from the untransmitted SSS; `None` before the
    /// first epoch.
    pub fn powers(&self) -> Option<(f64, f64)> {
        self.mean_power.zip(self.noise_var)
    }

    fn correlate(&self, y: &[Complex32], tau_s: f64, seq: impl Fn(usize) -> f32) -> Complex64 {
        self.replica
            .iter()
            .enumerate()
            .map(|(i, &(k, f, _))| {
                let ph = 2.0 * std::f64::consts::PI * f * tau_s;
                let v = y[k];
                Complex64::new(v.re as f64, v.im as f64)
                    * Complex64::new(ph.cos(), ph.sin())
                    * seq(i) as f64
            })
            .sum()
    }

    /// Advances the loops by one frame, using the SSS of the frame that starts near the current
    /// estimate; skips forward by whole frames while that SSS lies before `samples`' start.
    /// Errors when the SSS window runs past the end of `samples`.
    pub fn update(&mut self, samples: &[Complex32]) -> Result<TrackingEpoch, LteError> {
        self.update_at(samples, 0)
    }

    /// [`SssTracker::update`] on a streaming buffer whose first element is sample `offset` of
    /// the stream (times stay seconds from stream sample 0).
    pub fn update_at(
        &mut self,
        samples: &[Complex32],
        offset: usize,
    ) -> Result<TrackingEpoch, LteError> {
        self.update_cancelling(samples, offset, None)
    }

    /// [`SssTracker::update_at`] with the sync symbols of other tracked cells removed from
    /// around the SSS window first ([`crate::sync_cancel`]).
    pub fn update_cancelling(
        &mut self,
        samples: &[Complex32],
        offset: usize,
        others: Option<&SyncCanceller>,
    ) -> Result<TrackingEpoch, LteError> {
        let fs = self.sample_rate_hz;
        let n = self.ofdm.fft_size();
        let backoff = self.ofdm.cp_len(1) / 4;
        while (self.frame_start_s * fs + self.sss_offset as f64) < (offset + backoff) as f64 {
            self.frame_start_s += T_SUB_S;
        }
        let t_sss = self.frame_start_s * fs + self.sss_offset as f64;
        let n0 = match others.filter(|c| !c.is_empty()) {
            None => t_sss.floor() as usize - backoff,
            Some(c) => window_start(
                t_sss,
                self.ofdm.cp_len(1),
                backoff,
                &c.nearest_symbols(t_sss),
            ),
        };
        if n0 + n > offset + samples.len() {
            return Err(LteError::NotEnoughSamples {
                stage: "SSS tracking",
                needed: n0 + n - offset,
                got: samples.len(),
            });
        }
        let tau_p = (t_sss - n0 as f64) / fs;
        let cleaned;
        let window = match others.filter(|c| !c.is_empty()) {
            None => &samples[n0 - offset..n0 - offset + n],
            Some(c) => {
                // The other cells' SSS and PSS symbols around this window (two symbols either
                // side suffice) are subtracted.
                let a = n0.saturating_sub(2 * n).max(offset);
                let b = (n0 + 3 * n).min(offset + samples.len());
                let mut region = samples[a - offset..b - offset].to_vec();
                // Fitted over the correlation window alone (inside every nearby cell's
                // prefix): over the whole region the fit took in the cells' data and their
                // neighbouring symbols, and a same-root neighbour 3 us away was left at about
                // -15 dB, beating with this cell (a 2 m, 0.9 Hz wander in the 6.4.2 scene).
                let fit = n0 - a..n0 - a + n;
                c.cancel_keeping(&mut region, a, Some(&self.as_interferer()), Some(fit))?;
                cleaned = region;
                &cleaned[n0 - a..n0 - a + n]
            }
        };
        // Carrier NCO: phase advanced with the last Doppler over the time between windows.
        if let Some(prev) = self.last_window {
            let dt = (n0 as f64 - prev as f64) / fs;
            self.phase_rad = (self.phase_rad + 2.0 * std::f64::consts::PI * self.doppler_hz * dt)
                .rem_euclid(2.0 * std::f64::consts::PI);
        }
        self.last_window = Some(n0);
        let w = 2.0 * std::f64::consts::PI * self.doppler_hz / fs;
        let wiped: Vec<Complex32> = window
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let ph = -(self.phase_rad + w * i as f64);
                s * Complex32::new(ph.cos() as f32, ph.sin() as f32)
            })
            .collect();
        let y = self.ofdm.demodulate_symbol(&wiped)?;
        let d = |i: usize| self.replica[i].2;
        let prompt = self.correlate(&y, tau_p, d);
        let early = self.correlate(&y, tau_p - self.half_spacing_s, d);
        let late = self.correlate(&y, tau_p + self.half_spacing_s, d);
        let other = self.correlate(&y, tau_p, |i| self.unused[i]);
        // Running means of |S_p|^2 and of the interference-plus-noise power.
        let alpha = 0.1;
        let p = prompt.norm_sqr();
        let mp = self.mean_power.map_or(p, |m| (1.0 - alpha) * m + alpha * p);
        let nv = self.noise_var.map_or(other.norm_sqr(), |m| {
            (1.0 - alpha) * m + alpha * other.norm_sqr()
        });
        self.mean_power = Some(mp);
        self.noise_var = Some(nv);
        let e_pll = prompt.im.atan2(prompt.re);
        let e_fll = self.prev_prompt.map_or(0.0, |q| {
            (prompt.im * q.re - prompt.re * q.im).atan2(prompt.re * q.re + prompt.im * q.im)
                / T_SUB_S
        });
        self.prev_prompt = Some(prompt);
        let a2 = (mp - nv).max(0.1 * mp);
        let e_dll = match self.cfg.discriminator {
            DllDiscriminator::DotProduct => {
                ((early.re - late.re) * prompt.re + (early.im - late.im) * prompt.im)
                    / (2.0 * self.slope * (mp - 2.0 * nv).max(0.1 * mp))
            }
            DllDiscriminator::Coherent => (early.re - late.re) / (2.0 * self.slope * a2.sqrt()),
            DllDiscriminator::EarlyMinusLatePower => {
                (early.norm_sqr() - late.norm_sqr()) / (4.0 * self.slope * self.r_half * a2)
            }
        };
        let omega = match &mut self.pull_in {
            Some((fll, left)) => {
                let omega = fll.update(0.0, e_fll);
                *left -= 1;
                if *left == 0 {
                    self.pll.set_frequency_rad_s(omega);
                    self.pull_in = None;
                }
                omega
            }
            None => self.pll.update(e_pll, e_fll),
        };
        let v_dll = self.dll.update(e_dll);
        let used = self.frame_start_s;
        // The code moves with the oscillator's error and the motion, not with the offset the
        // tuning put between the centre and the cell's carrier.
        let aiding_doppler = if self.cfg.carrier_hz.is_some() {
            self.doppler_hz - self.raster_offset_hz
        } else {
            0.0
        };
        let carrier = self.cfg.carrier_hz.unwrap_or(1.0);
        self.frame_start_s =
            code_start_time_update(used, v_dll, aiding_doppler, carrier, T_SUB_S) + T_SUB_S;
        // The prompt's phase was measured with the old frequency; the PLL corrects it.
        self.doppler_hz = omega / (2.0 * std::f64::consts::PI);
        Ok(TrackingEpoch {
            frame_start_s: used,
            doppler_hz: self.doppler_hz,
            prompt,
            e_pll_rad: e_pll,
            e_fll_rad_s: e_fll,
            e_dll_s: e_dll,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::window_start;

    #[test]
    fn the_untransmitted_sequence_is_orthogonal_to_ours() {
        use crate::sss::{SssSubframe, sss_sequence};
        // For every cell of root 0, ours against the sequence the tracker uses.
        let mut worst = 0.0f64;
        let mut leaky = 0;
        for n1 in 0..168u16 {
            let d = sss_sequence(n1, 0, SssSubframe::Zero).unwrap();
            if super::least_correlated_sss(n1, 0, &d).unwrap().1 != 0.0 {
                leaky += 1;
            }
            let u = super::untransmitted_sequence(n1, 0, &d).unwrap();
            let dot: f64 = u.iter().zip(&d).map(|(a, b)| f64::from(a * b)).sum();
            let norm: f64 = u.iter().map(|a| f64::from(a * a)).sum();
            assert!((norm - 62.0).abs() < 1e-3, "{norm}");
            worst = worst.max(dot.abs());
        }
        assert!(worst < 1e-4, "{worst}");
        eprintln!("{leaky} of 168 cells had no exactly orthogonal SSS of their root");
    }

    #[test]
    fn the_window_sits_inside_every_prefix_when_it_can() {
        // Ours at 1000 (prefix 9), another at 1004: both prefixes hold 995..=1000.
        assert_eq!(window_start(1000.0, 9, 2, &[(1004.0, 9)]), 997);
        // Another 12 samples later: no common start, our own back-off.
        assert_eq!(window_start(1000.0, 9, 2, &[(1012.0, 9)]), 998);
    }
}
