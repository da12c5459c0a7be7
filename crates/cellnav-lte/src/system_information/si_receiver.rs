//! The receiver's system-information stage (chapter Section 6.2.2, Figure 37): once the serving
//! cell's MIB is known, subframe 5 of every frame (SIB1's, TS 36.331 §5.2.1.2) and, once SIB1
//! is decoded, every complete subframe of the stream is searched for an SI-RNTI grant and its
//! PDSCH decoded ([`crate::control::decode::find_system_information_in`]); the transport
//! blocks whose CRC-24A holds are decoded as BCCH-DL-SCH messages (TS 36.331 §6.2.1) into SIB1
//! (PLMN, tracking area, cell identity, the SI schedule) and the SystemInformation message
//! with SIB4, whose intra-frequency neighbour PCIs the receiver then searches for by identity.
//!
//! The subframe grid is the tracking loop's latest frame timing (subframe boundaries every
//! 1 ms from it) and carrier offset. An SI message decoded before SIB1 is not kept (SIB1 says
//! what to expect; the message comes again next period). The stage stops once SIB1 and (when SIB1 schedules one)
//! SIB4 are decoded, or after [`crate::receiver::ReceiverConfig::si_decode_s`] of stream.

use crate::channel::Channel;
use crate::control::decode::find_system_information_in;
pub use crate::events::SystemInfo;
use crate::frame::UlDlConfig;
use cellnav_rrc::{BcchDlSchMessage, decode_bcch_dl_sch};
use num_complex::Complex32;

/// Decoding state of the serving cell.
#[derive(Debug, Clone, Default)]
pub(crate) struct SiState {
    /// Absolute processing-rate sample of the next subframe to decode.
    next_sub: Option<i64>,
    /// Subframes decoded so far.
    subframes: usize,
    /// What is known.
    pub(crate) info: Option<SystemInfo>,
    /// Whether the stage has stopped.
    pub(crate) done: bool,
}

impl SiState {
    /// The first sample the stage still needs.
    pub(crate) fn needs_from(&self) -> Option<i64> {
        if self.done { None } else { self.next_sub }
    }
}

/// Decodes every complete, not yet decoded subframe of `buf` (absolute sample `base` first).
/// Returns the new state of the cell's system information when it changed.
pub(crate) fn decode_si(
    st: &mut SiState,
    ch: &Channel,
    buf: &[Complex32],
    base: usize,
    rate_hz: f64,
    max_subframes: usize,
) -> Option<SystemInfo> {
    let mib = ch.status.mib.as_ref()?;
    if st.done {
        return None;
    }
    let fft = ch.tracker.fft_size();
    let sub = (fft * 15) as i64;
    let base = base as i64;
    let end = base + buf.len() as i64;
    let anchor = (ch.tracker.frame_start_s() * rate_hz).round() as i64;
    // Re-align to the loop's timing, then start no earlier than the buffer.
    let mut next = st.next_sub.unwrap_or(base);
    next = anchor + (next - anchor).div_euclid(sub) * sub;
    while next < base {
        next += sub;
    }
    if next + sub > end {
        st.next_sub = Some(next);
        return None;
    }
    // A little of the previous subframe for the FFT windows' backoff into the CP.
    let margin = (sub / 4).min(next - base);
    let from = (next - margin - base) as usize;
    let slice = &buf[from..];
    let mut cell = ch.status.cell.clone();
    cell.frame_start = anchor - (next - margin);
    cell.cfo_hz = ch.status.doppler_hz;
    let n_sub = ((slice.len() as i64 - margin) / sub) as usize;
    st.next_sub = Some(next + n_sub as i64 * sub);
    st.subframes += n_sub;
    // Before SIB1 only its subframe (5, TS 36.331 §5.2.1.2) is searched; then every one (the
    // SI windows SIB1 announces).
    // A TDD cell's SIB1 says which subframes are downlink (TS 36.331 §6.3.8 `tdd-Config`).
    let sib1_known = st.info.is_some();
    let ul_dl = st
        .info
        .as_ref()
        .and_then(|i| i.sib1.tdd_config)
        .and_then(|t| UlDlConfig::new(t.subframe_assignment).ok());
    let found =
        find_system_information_in(slice, fft, &cell, mib, ul_dl, |sf| sib1_known || sf == 5)
            .unwrap_or_default();
    let mut changed = false;
    for (_, si) in found.iter().filter(|(_, si)| si.crc_ok) {
        match decode_bcch_dl_sch(&si.tb_bytes) {
            Ok(BcchDlSchMessage::Sib1(sib1)) => {
                if st.info.as_ref().is_none_or(|i| i.sib1 != sib1) {
                    let sib4 = st.info.take().and_then(|i| i.sib4);
                    st.info = Some(SystemInfo { sib1, sib4 });
                    changed = true;
                }
            }
            Ok(BcchDlSchMessage::SystemInformation(m)) => {
                if let (Some(info), Some(sib4)) = (st.info.as_mut(), m.sib4())
                    && info.sib4.as_ref() != Some(sib4)
                {
                    info.sib4 = Some(sib4.clone());
                    changed = true;
                }
            }
            Err(_) => {}
        }
    }
    if st.info.as_ref().is_some_and(SystemInfo::complete) || st.subframes >= max_subframes {
        st.done = true;
    }
    if changed { st.info.clone() } else { None }
}
