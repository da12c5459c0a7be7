//! The chips and the shaped waveform of one cdma2000 forward link (TIA/EIA-95-B §7.1.3.1,
//! chapter Section 5.1).
//!
//! Chip `n` of a BTS's own code (its short code delayed by `64 PN` chips, counted from an
//! even second of its system time minus that offset) carries the Pilot (Walsh 0, all zeros),
//! Sync (Walsh 32, one symbol per 256 chips) and Paging (Walsh 1, one symbol per 64 chips)
//! channels, `sum_ch sqrt(f_ch) (1 - 2 (w XOR d))`, spread by the I and Q short codes as
//! `c_I - j c_Q` (chapter eq. (5)). Channel symbols come from [`cellnav_cdma::broadcast`]
//! (indexed from chip 0, repeating cyclically past their end).
//!
//! The pulse is the IS-95 transmit FIR of chapter Table 3 as a band-limited continuous pulse
//! (`cellnav_dsp::pulse_shape::cdma_pulse`: taps every `T_c / 4` under a Kaiser-windowed sinc,
//! zero group delay, unit average power for a white chip stream); it is tabulated at [`PULSE_PHASES`] fractional chip phases
//! and each sample takes the nearest phase (at most `1 / 8192` chip, 3 cm, away).

use cellnav_cdma::CdmaError;
use cellnav_cdma::broadcast::{BtsBroadcast, broadcast_symbols};
use cellnav_cdma::paging_message::SystemParametersMessage;
use cellnav_cdma::short_code::{SHORT_CODE_LENGTH, ShortCode};
use cellnav_cdma::sync_message::{PagingRate, SyncChannelMessage};
use cellnav_cdma::walsh::{PAGING_WALSH, SYNC_WALSH, walsh_chip};
use cellnav_dsp::pulse_shape::cdma_pulse;
use num_complex::Complex32;

/// Fractional chip phases of the pulse table.
pub(crate) const PULSE_PHASES: usize = 4096;
/// Chips each sample sums (`[k - 7, k + 8]` around `k = floor(u)`: the pulse reaches 7.375
/// chips either side).
pub(crate) const PULSE_SPAN: usize = 16;
/// Chips before `floor(u)` in the span.
pub(crate) const PULSE_BEFORE: i64 = 7;

/// The pulse at `PULSE_PHASES + 1` phases: `table[ph][i] = p(ph / P + 7 - i)`.
#[derive(Debug, Clone)]
pub(crate) struct PulseTable {
    rows: Vec<[f32; PULSE_SPAN]>,
}

impl PulseTable {
    pub(crate) fn new() -> Self {
        let rows = (0..=PULSE_PHASES)
            .map(|ph| {
                let f = ph as f64 / PULSE_PHASES as f64;
                std::array::from_fn(|i| cdma_pulse(f + PULSE_BEFORE as f64 - i as f64) as f32)
            })
            .collect();
        Self { rows }
    }

    /// The row nearest fractional phase `f` in `[0, 1)` (by truncation of `f P + 1/2`: no
    /// libm call).
    pub(crate) fn row(&self, f: f64) -> &[f32; PULSE_SPAN] {
        let i = ((f * PULSE_PHASES as f64 + 0.5) as usize).min(PULSE_PHASES);
        &self.rows[i]
    }
}

/// One BTS's channel content.
#[derive(Debug, Clone)]
pub(crate) struct ForwardChips {
    /// `sqrt` of the pilot, sync and paging power fractions.
    pub(crate) gains: [f32; 3],
    pub(crate) sync_symbols: Vec<u8>,
    pub(crate) paging_symbols: Vec<u8>,
}

/// What one BTS's Sync and Paging Channels carry.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct BroadcastPlan {
    pub(crate) pn: u16,
    /// BASE_ID of the System Parameters Message.
    pub(crate) base_id: u16,
    /// BASE_LAT, BASE_LONG (quarter arc-seconds).
    pub(crate) lat_qas: i32,
    pub(crate) lon_qas: i32,
    /// CDMA_FREQ of the Sync Channel Message.
    pub(crate) cdma_freq: u16,
    pub(crate) lc_state_at_start: u64,
    /// SYS_TIME (80 ms units) at chip 0 of the BTS's own code.
    pub(crate) sys_time_at_start_80ms: u64,
    /// 80 ms superframes generated (a multiple of 3).
    pub(crate) superframes: usize,
}

impl ForwardChips {
    /// The pilot alone, with power share `pilot_fraction`.
    pub(crate) fn pilot_only(pilot_fraction: f64) -> Self {
        Self {
            gains: [pilot_fraction.sqrt() as f32, 0.0, 0.0],
            sync_symbols: Vec::new(),
            paging_symbols: Vec::new(),
        }
    }

    /// Pilot, Sync and Paging Channels (power shares `fractions`) with the symbols of
    /// [`broadcast_symbols`] for `plan` (SID = NID = 1, P_REV 3, 9600 bps paging).
    pub(crate) fn broadcasting(
        plan: &BroadcastPlan,
        fractions: [f64; 3],
    ) -> Result<Self, CdmaError> {
        let spm = SystemParametersMessage::new(
            plan.pn,
            1,
            1,
            plan.base_id,
            1,
            plan.lat_qas,
            plan.lon_qas,
        )?;
        let sync = SyncChannelMessage {
            p_rev: 3,
            min_p_rev: 1,
            sid: 1,
            nid: 1,
            pilot_pn: plan.pn,
            lc_state: 0,
            sys_time_80ms: 0,
            lp_sec: 18,
            ltm_off_30min: 0,
            daylt: false,
            prat: PagingRate::Bps9600,
            cdma_freq: plan.cdma_freq,
            ext_cdma_freq: None,
        };
        let b = BtsBroadcast {
            sync,
            spm,
            lc_state_at_start: plan.lc_state_at_start,
            sys_time_at_start_80ms: plan.sys_time_at_start_80ms,
        };
        let sym = broadcast_symbols(&b, plan.superframes)?;
        Ok(Self {
            gains: fractions.map(|f| f.sqrt() as f32),
            sync_symbols: sym.sync_symbols,
            paging_symbols: sym.paging_symbols,
        })
    }

    /// Chips `first .. first + out.len()` of the BTS's own code (`first >= 0`).
    pub(crate) fn fill(&self, code: &ShortCode, first: i64, out: &mut Vec<Complex32>, len: usize) {
        out.clear();
        let (ic, qc) = (code.i_chips(), code.q_chips());
        let bip = |b: u8| 1.0 - 2.0 * f32::from(b & 1);
        let sym = |s: &[u8], n: i64, per: i64| -> u8 {
            if s.is_empty() {
                0
            } else {
                s[(n.div_euclid(per)).rem_euclid(s.len() as i64) as usize]
            }
        };
        for n in first..first + len as i64 {
            let j = n.rem_euclid(64) as usize;
            let data = self.gains[0]
                + self.gains[1] * bip(walsh_chip(SYNC_WALSH, j) ^ sym(&self.sync_symbols, n, 256))
                + self.gains[2]
                    * bip(walsh_chip(PAGING_WALSH, j) ^ sym(&self.paging_symbols, n, 64));
            let c = n.rem_euclid(SHORT_CODE_LENGTH as i64) as usize;
            out.push(Complex32::new(data * bip(ic[c]), -data * bip(qc[c])));
        }
    }
}

/// Adds `amp e^{j (phase0 + w j)} s(u_a + r j)` for `j = 0 .. out.len()` to `out`, `s` the
/// shaped chip stream whose chip `first_chip + i` is `chips[i]`.
#[allow(clippy::too_many_arguments)] // one call site; the arguments are the block's timing
pub(crate) fn render(
    table: &PulseTable,
    chips: &[Complex32],
    first_chip: i64,
    u_a: f64,
    r: f64,
    amp: f64,
    phase0: f64,
    w: f64,
    out: &mut [Complex32],
) {
    let zero = Complex32::new(0.0, 0.0);
    let step = num_complex::Complex64::from_polar(1.0, w);
    for (c, chunk) in out.chunks_mut(1024).enumerate() {
        let j0 = c * 1024;
        let mut p = num_complex::Complex64::from_polar(amp, phase0 + w * j0 as f64);
        // Code time tracked as whole chip + fraction, re-anchored exactly every chunk (no
        // floor or round per sample).
        let u0 = u_a + r * j0 as f64;
        let mut k = u0.floor() as i64;
        let mut f = u0 - k as f64;
        for o in chunk.iter_mut() {
            let row = table.row(f);
            let start = k - PULSE_BEFORE - first_chip;
            let mut s = zero;
            if let Some(cs) = usize::try_from(start)
                .ok()
                .and_then(|st| chips.get(st..st + PULSE_SPAN))
            {
                for (x, h) in cs.iter().zip(row.iter()) {
                    s += x * *h;
                }
            }
            *o += s * Complex32::new(p.re as f32, p.im as f32);
            p *= step;
            f += r;
            while f >= 1.0 {
                f -= 1.0;
                k += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pulse_is_symmetric_unit_power_and_peaks_at_zero() {
        let t = PulseTable::new();
        // p(0) is in row 0 at i = 7; p(1) at i = 6, p(-1) at i = 8.
        let r0 = t.row(0.0);
        assert!(r0[7] > r0[6] && (r0[6] - r0[8]).abs() < 1e-6);
        // Row f and row 1 - f mirror: p(f + 7 - i) = p(-(f + 7 - i)).
        let (a, b) = (t.row(0.25), t.row(0.75));
        for i in 0..PULSE_SPAN {
            assert!((a[i] - b[PULSE_SPAN - 1 - i]).abs() < 1e-6, "{i}");
        }
        let power: f64 = (0..64)
            .map(|k| {
                t.row(k as f64 / 64.0)
                    .iter()
                    .map(|v| f64::from(*v).powi(2))
                    .sum::<f64>()
            })
            .sum::<f64>()
            / 64.0;
        assert!((power - 1.0).abs() < 1e-3, "{power}");
    }
}
