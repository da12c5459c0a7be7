//! One tracking channel of the receiver (chapter Figure 30, per cell): the SSS loops of
//! [`crate::tracking`] run over every frame the buffer holds; each epoch updates the C/N0
//! (from the untransmitted SSS), the loss test, and, at the configured rate, emits a
//! pseudorange with its eq. (41) standard deviation and the CRS timing correction, smoothed
//! and fed back ([`CrsSmoother`]).

use crate::error::LteError;
use crate::events::{CellStatus, PseudorangeEpoch, ReceiverConfig, ReceiverEvent};
use crate::pseudorange::{
    CrsTimingInput, SPEED_OF_LIGHT_M_S, cn0_db_hz, crs_delay_s, tracking_sigma_s,
};
use crate::sync_cancel::SyncCanceller;
use crate::tracking::{SssTracker, T_SUB_S};
use num_complex::Complex32;

/// A cell being tracked.
#[derive(Debug)]
pub(crate) struct Channel {
    pub(crate) status: CellStatus,
    pub(crate) tracker: SssTracker,
    pub(crate) epochs: usize,
    pub(crate) low_epochs: usize,
    pub(crate) n_rb: usize,
    pub(crate) crs: CrsSmoother,
    /// SSS time and Doppler of the last output epoch.
    pub(crate) last_output: Option<(f64, f64)>,
}

/// Largest CRS correction taken (s): 2 us (600 m), well past any multipath delay the first
/// peak corrects (ETU's 5 us tail is never the first peak of a LOS channel) and below the
/// 4.7 us cyclic prefix the CRS windows sit in. Larger ones are first peaks on noise or
/// interference and are skipped (counted in [`CrsSmoother::rejected`]).
pub(crate) const MAX_CRS_TAU_S: f64 = 2e-6;

/// The smoothed CRS timing of one channel (chapter Section 6.2.4, Figure 40), a Hatch filter
/// on the CRS-corrected code start time: each output epoch the previous smoothed value is
/// carried forward by the code start's expected advance, from the carrier when the loops know
/// it (`T_sub (1 - f_D / f_c)` per frame, the carrier-aided DLL's own propagation; not touched
/// by code multipath) and else from the SSS loop's own advance, then moved by `k` towards this
/// epoch's SSS time plus its first-peak `tau`, `k = 1 - exp(-T_epoch / T_smooth)` (the first
/// epoch takes it whole). The smoothed correction (smoothed time minus SSS time) is fed back:
/// the next CRS are read at the SSS frame start plus it. The mean square of the innovations
/// (same gain) gives the scatter.
#[derive(Debug, Clone, Default)]
pub(crate) struct CrsSmoother {
    /// (smoothed code start time, the SSS time of the same epoch), s.
    last: Option<(f64, f64)>,
    innovation_var_s2: f64,
    pub(crate) rejected: usize,
}

impl CrsSmoother {
    /// Where the next CRS are read, relative to the SSS frame start (s).
    pub(crate) fn feedback_s(&self) -> f64 {
        self.last.map_or(0.0, |(t, sss)| t - sss)
    }

    /// Takes this epoch's correction `tau = feedback + residual` (the residual measured at
    /// [`CrsSmoother::feedback_s`]) at SSS time `sss_s`, the code start having advanced by
    /// `advance_s` since the last epoch (`None`: the SSS loop's own advance); returns the
    /// smoothed code start time and its standard deviation (s), or `None` when `tau` is
    /// rejected (the state is kept).
    pub(crate) fn update(
        &mut self,
        sss_s: f64,
        residual_s: f64,
        advance_s: Option<f64>,
        k: f64,
    ) -> Option<(f64, f64)> {
        let tau = self.feedback_s() + residual_s;
        if !(tau.is_finite() && tau.abs() <= MAX_CRS_TAU_S) {
            self.rejected += 1;
            return None;
        }
        let measured = sss_s + tau;
        let (t, var) = match self.last {
            None => (measured, 0.0),
            Some((prev, prev_sss)) => {
                let predicted = prev + advance_s.unwrap_or(sss_s - prev_sss);
                let innovation = measured - predicted;
                (
                    predicted + k * innovation,
                    (1.0 - k) * self.innovation_var_s2 + k * innovation * innovation,
                )
            }
        };
        self.last = Some((t, sss_s));
        self.innovation_var_s2 = var;
        Some((t, (var * k / (2.0 - k)).sqrt()))
    }
}

/// Runs one channel's loops over every frame `buf` holds.
pub(crate) fn track(
    ch: &mut Channel,
    buf: &[Complex32],
    base: usize,
    cfg: &ReceiverConfig,
    every: usize,
    others: Option<&SyncCanceller>,
    events: &mut Vec<ReceiverEvent>,
) -> Result<(), LteError> {
    let fft = ch.tracker.fft_size();
    loop {
        let epoch = match ch.tracker.update_cancelling(buf, base, others) {
            Ok(e) => e,
            Err(LteError::NotEnoughSamples { .. }) => return Ok(()),
            Err(e) => {
                ch.status.tracking = false;
                events.push(ReceiverEvent::Lost {
                    cell_id: ch.status.cell.cell_id,
                    time_s: ch.tracker.frame_start_s(),
                    reason: e.to_string(),
                });
                return Ok(());
            }
        };
        ch.epochs += 1;
        ch.status.lock_time_s = ch.epochs as f64 * T_SUB_S;
        ch.status.doppler_hz = epoch.doppler_hz;
        // No estimate while the prompt is not above the interference-plus-noise (the cell
        // is then counted towards its loss, and gives no pseudorange: a floor value would
        // read as a measurement).
        let cn0 = ch
            .tracker
            .powers()
            .filter(|&(p, n)| n > 0.0 && p > n)
            .map(|(p, n)| cn0_db_hz(p, n, T_SUB_S));
        ch.status.cn0_db_hz = cn0;
        ch.low_epochs = if cn0.is_none_or(|v| v < cfg.loss_cn0_db_hz) {
            ch.low_epochs + 1
        } else {
            0
        };
        if ch.low_epochs >= cfg.loss_epochs {
            ch.status.tracking = false;
            events.push(ReceiverEvent::Lost {
                cell_id: ch.status.cell.cell_id,
                time_s: epoch.frame_start_s,
                reason: format!(
                    "C/N0 below {} dB-Hz for {} frames",
                    cfg.loss_cn0_db_hz, cfg.loss_epochs
                ),
            });
            return Ok(());
        }
        if !(ch.epochs - 1).is_multiple_of(every) {
            continue;
        }
        let Some(cn0) = cn0 else {
            continue;
        };
        let sigma_s = tracking_sigma_s(
            cfg.tracking.discriminator,
            cn0,
            cfg.tracking.dll_bandwidth_hz,
            cfg.tracking.early_late_chips,
            T_SUB_S,
        )
        .unwrap_or(f64::INFINITY);
        // The smoothing gain per output epoch (`every` frames apart).
        let k = if cfg.crs_smoothing_s > 0.0 {
            1.0 - (-(every as f64) * T_SUB_S / cfg.crs_smoothing_s).exp()
        } else {
            1.0
        };
        let feedback = ch.crs.feedback_s();
        let tau = cfg
            .crs_timing
            .then(|| {
                let input = CrsTimingInput {
                    cell_id: ch.status.cell.cell_id,
                    n_rb: ch.n_rb,
                    cp: ch.status.cell.cp,
                    frame_start_s: epoch.frame_start_s + feedback,
                    doppler_hz: epoch.doppler_hz,
                };
                crs_delay_s(buf, base, fft, &input).ok()
            })
            .flatten();
        // The code start's advance since the last output epoch from the carrier (the
        // carrier-aided DLL's propagation), when the loops know it.
        let advance = cfg.tracking.carrier_hz.and_then(|fc| {
            let (t_prev, f_prev) = ch.last_output?;
            let frames = ((epoch.frame_start_s - t_prev) / T_SUB_S).round();
            let f_mean = 0.5 * (f_prev + epoch.doppler_hz) - ch.status.cell.raster_offset_hz;
            Some(frames * T_SUB_S * (1.0 - f_mean / fc))
        });
        ch.last_output = Some((epoch.frame_start_s, epoch.doppler_hz));
        let smoothed = tau.and_then(|r| ch.crs.update(epoch.frame_start_s, r, advance, k));
        ch.status.crs_rejected = ch.crs.rejected;
        events.push(ReceiverEvent::Pseudorange(PseudorangeEpoch {
            cell_id: ch.status.cell.cell_id,
            code_start_s: epoch.frame_start_s,
            pseudorange_m: SPEED_OF_LIGHT_M_S * epoch.frame_start_s,
            sigma_m: SPEED_OF_LIGHT_M_S * sigma_s,
            crs_pseudorange_m: smoothed.map(|(t, _)| SPEED_OF_LIGHT_M_S * t),
            crs_sigma_m: smoothed.map(|(_, sd)| SPEED_OF_LIGHT_M_S * sd),
            crs_tau_s: tau.map(|r| feedback + r),
            cn0_db_hz: cn0,
            doppler_hz: epoch.doppler_hz,
            lock_time_s: ch.status.lock_time_s,
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first correction is taken whole; later ones move the smoothed time by `k` times
    /// their innovation against the prediction; white innovations give a scatter of about
    /// `sd sqrt(k / (2 - k))`.
    #[test]
    fn crs_smoother_is_a_hatch_filter_with_feedback() {
        let mut s = CrsSmoother::default();
        assert_eq!(s.feedback_s(), 0.0);
        let (t, _) = s.update(1.0, 100e-9, None, 0.1).expect("taken");
        assert!((t - (1.0 + 100e-9)).abs() < 1e-15);
        assert!((s.feedback_s() - 100e-9).abs() < 1e-15);
        // Ten frames later by the carrier; a residual of 10 ns (at the fed-back timing) moves
        // the smoothed time by 1 ns.
        let (t2, _) = s.update(1.1, 10e-9, Some(0.1), 0.1).expect("taken");
        assert!((t2 - (1.1 + 101e-9)).abs() < 1e-13, "{t2}");
        // Without the carrier the SSS loop's advance carries it (here the same 0.1 s).
        let mut a = CrsSmoother::default();
        a.update(1.0, 100e-9, None, 0.1).expect("taken");
        let (t3, _) = a.update(1.1, 10e-9, None, 0.1).expect("taken");
        assert!((t3 - t2).abs() < 1e-13);
        // Beyond the prefix-sized bound: rejected, the state kept.
        let before = s.feedback_s();
        assert!(s.update(1.2, 5e-6, Some(0.1), 0.1).is_none());
        assert!(s.update(1.2, f64::NAN, Some(0.1), 0.1).is_none());
        assert_eq!((s.rejected, s.feedback_s()), (2, before));

        // White 50 ns errors on a CRS time that is 80 ns after an SSS time wandering by 30 ns
        // (the SSS loop's multipath): with the carrier, the smoothed time follows the CRS and
        // not the SSS wander, with a scatter near 50 sqrt(k / (2 - k)) ns.
        let mut s = CrsSmoother::default();
        let k: f64 = 0.05;
        let mut state = 7u64;
        let mut noise = || {
            (0..12)
                .map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (state >> 11) as f64 / (1u64 << 53) as f64
                })
                .sum::<f64>()
                - 6.0
        };
        let (mut errs, mut sds) = (Vec::new(), Vec::new());
        for i in 0..4000 {
            let true_s = i as f64 * 0.1;
            let sss = true_s - 80e-9 + 30e-9 * (i as f64 * 0.7).sin();
            let measured = true_s + 50e-9 * noise();
            let residual = measured - sss - s.feedback_s();
            let (t, sd) = s.update(sss, residual, Some(0.1), k).expect("taken");
            if i > 200 {
                errs.push(t - true_s);
                sds.push(sd);
            }
        }
        let mean = errs.iter().sum::<f64>() / errs.len() as f64;
        let sd = (errs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / errs.len() as f64).sqrt();
        let predicted = 50e-9 * (k / (2.0 - k)).sqrt();
        let reported = sds.iter().sum::<f64>() / sds.len() as f64;
        assert!(mean.abs() < 3e-9, "{mean}");
        assert!((sd / predicted - 1.0).abs() < 0.25, "{sd} vs {predicted}");
        assert!(
            (reported / predicted - 1.0).abs() < 0.25,
            "{reported} vs {predicted}"
        );
    }
}
