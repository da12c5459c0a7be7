//! PBCH receiver: demodulates the central 6 resource blocks of subframe 0, estimates every
//! port's channel from the CRS, combines the SFBC for 1, 2 and 4 ports and decodes the BCH with
//! a blind search over the port count and the 40 ms block offset (chapter Section 6.2.2:
//! "the UE needs to perform a blind search over the number of all possible transmitting
//! antennas"). A hypothesis is accepted only if the CRC mask it yields names the same port
//! count that was used for combining.

use crate::channel_estimate::{GridSymbol, estimate_channels};
use crate::error::LteError;
use crate::frame::SymbolIndex;
use crate::mib::Mib;
use crate::ofdm::{CyclicPrefix, Ofdm};
use crate::pbch::{
    BchDecoded, bch_decode_frame, bch_decode_frames, bch_encode, pbch_bits_per_frame, qpsk_soft,
};
use crate::pbch_mapping::pbch_resource_elements;
use crate::transmit_diversity::combine;
use num_complex::Complex32;

/// Result of MIB decoding.
#[derive(Debug, Clone, PartialEq)]
pub struct MibDecode {
    /// The decoded MIB.
    pub mib: Mib,
    /// Antenna ports given by the CRC mask.
    pub n_ports: usize,
    /// `SFN mod 4` found by the blind 40 ms search.
    pub block_offset: usize,
    /// Full system frame number of the decoded frame.
    pub sfn: u16,
    /// CRS coherence of ports 0..=3 (see `channel_estimate`), a by-product for diagnostics.
    pub port_coherence: [f32; 4],
}

/// The PBCH of one frame, demodulated and combined under each port-count hypothesis.
#[derive(Debug, Clone, PartialEq)]
pub struct PbchFrame {
    /// Soft bits (`E/4`, scrambled, bit 0 positive, normalised to a mean magnitude of 1) after
    /// SFBC combining for 1, 2 and 4 ports.
    pub soft: [Vec<f32>; 3],
    /// CRS coherence of ports 0..=3.
    pub port_coherence: [f32; 4],
}

/// The port counts of [`PbchFrame::soft`].
const PORT_HYPOTHESES: [usize; 3] = [1, 2, 4];

/// Decodes the PBCH of the frame starting at sample `frame_start` (FFT size `fft_size`, i.e.
/// sample rate `fft_size * 15 kHz`, carrier offset already removed).
pub fn decode_pbch(
    samples: &[Complex32],
    frame_start: i64,
    fft_size: usize,
    cell_id: u16,
    cp: CyclicPrefix,
) -> Result<MibDecode, LteError> {
    decode_pbch_frame(
        &pbch_frame(samples, frame_start, fft_size, cell_id, cp)?,
        cell_id,
        cp,
    )
}

/// Decodes the MIB of one demodulated frame ([`pbch_frame`]): every port count and 40 ms
/// offset.
pub fn decode_pbch_frame(
    frame: &PbchFrame,
    cell_id: u16,
    cp: CyclicPrefix,
) -> Result<MibDecode, LteError> {
    let mut tried = 0;
    for (h, &n_ports) in PORT_HYPOTHESES.iter().enumerate() {
        tried += 4;
        for d in bch_decode_frame(&frame.soft[h], cell_id, cp)? {
            if d.n_ports == n_ports {
                return mib_decode(&d, frame.port_coherence);
            }
        }
    }
    Err(LteError::PbchCrcFailed { hypotheses: tried })
}

fn mib_decode(d: &BchDecoded, port_coherence: [f32; 4]) -> Result<MibDecode, LteError> {
    let mib = Mib::from_bits(&d.mib_bits)?;
    Ok(MibDecode {
        sfn: mib.sfn(d.block_offset),
        mib,
        n_ports: d.n_ports,
        block_offset: d.block_offset,
        port_coherence,
    })
}

/// Decodes the MIB from consecutive frames (`frames[j]` the PBCH of the frame 10 ms after
/// `frames[j - 1]`) when no frame decodes alone: for every first frame and every position of
/// it in its 40 ms period, the frames up to the end of that period are combined
/// ([`bch_decode_frames`]). A decode is taken only when its port count is the one combined
/// for and, re-encoded, it agrees (positive correlation) with every frame it combined, so a
/// frame the CRC check did not weigh cannot hide behind the others. `sfn` is that of the
/// first frame combined.
pub fn decode_pbch_combined(
    frames: &[PbchFrame],
    cell_id: u16,
    cp: CyclicPrefix,
) -> Result<MibDecode, LteError> {
    let per_frame = pbch_bits_per_frame(cp);
    let mut tried = 0;
    for first in 0..frames.len() {
        for offset in 0..4 {
            let n = (4 - offset).min(frames.len() - first);
            if n < 2 {
                continue;
            }
            for (h, &n_ports) in PORT_HYPOTHESES.iter().enumerate() {
                tried += 1;
                let soft: Vec<&[f32]> = frames[first..first + n]
                    .iter()
                    .map(|f| f.soft[h].as_slice())
                    .collect();
                for d in bch_decode_frames(&soft, offset, cell_id, cp)? {
                    if d.n_ports != n_ports {
                        continue;
                    }
                    let e = bch_encode(&d.mib_bits, n_ports, cell_id, cp)?;
                    let agrees = soft.iter().enumerate().all(|(k, f)| {
                        let q = &e[(offset + k) * per_frame..(offset + k + 1) * per_frame];
                        f.iter()
                            .zip(q)
                            .map(|(s, &b)| s * (1.0 - 2.0 * f32::from(b)))
                            .sum::<f32>()
                            > 0.0
                    });
                    if agrees {
                        return mib_decode(&d, frames[first].port_coherence);
                    }
                }
            }
        }
    }
    Err(LteError::PbchCrcFailed { hypotheses: tried })
}

/// Demodulates the PBCH of the frame starting at sample `frame_start` and combines it under
/// each port-count hypothesis.
///
/// The FFT windows are advanced by a quarter of the CP into the prefix (a timing estimate a
/// sample late would otherwise cut into the next symbol); the resulting linear phase across
/// subcarriers is part of the CRS channel estimate.
pub fn pbch_frame(
    samples: &[Complex32],
    frame_start: i64,
    fft_size: usize,
    cell_id: u16,
    cp: CyclicPrefix,
) -> Result<PbchFrame, LteError> {
    let ofdm = Ofdm::new(fft_size, 6, cp)?;
    let slot_len = ofdm.slot_len();
    let backoff = ofdm.cp_len(1) / 4;
    let need = frame_start + 2 * slot_len as i64;
    if need > samples.len() as i64 || need < slot_len as i64 {
        return Err(LteError::NotEnoughSamples {
            stage: "PBCH (slot 1 of subframe 0)",
            needed: need.max(0) as usize,
            got: samples.len(),
        });
    }
    let n_symb = cp.symbols_per_slot();
    // Window start of symbol l of slot `slot`, or None if it is not entirely in the buffer.
    let window = |slot: usize, l: usize| -> Option<usize> {
        let start =
            frame_start + (slot * slot_len + ofdm.useful_offset_in_slot(l)) as i64 - backoff as i64;
        (start >= 0 && start as usize + fft_size <= samples.len()).then_some(start as usize)
    };
    let demod = |slot: usize, l: usize| -> Result<Vec<Complex32>, LteError> {
        let start = window(slot, l).ok_or(LteError::NotEnoughSamples {
            stage: "PBCH symbol",
            needed: need.max(0) as usize,
            got: samples.len(),
        })?;
        ofdm.demodulate_symbol(&samples[start..start + fft_size])
    };
    let mut crs_symbols = Vec::new();
    for slot in 0..2 {
        for l in [0, 1, n_symb - 3] {
            if window(slot, l).is_some() {
                crs_symbols.push(GridSymbol {
                    index: SymbolIndex { slot, l },
                    values: demod(slot, l)?,
                });
            }
        }
    }
    let channels = estimate_channels(&crs_symbols, cell_id, 6, cp, 4)?;
    let mut port_coherence = [0.0f32; 4];
    for (c, ch) in port_coherence.iter_mut().zip(&channels) {
        *c = ch.coherence;
    }
    let pbch_grid: Vec<Vec<Complex32>> = (0..4).map(|l| demod(1, l)).collect::<Result<_, _>>()?;
    let res = pbch_resource_elements(cell_id, cp);
    let r: Vec<Complex32> = res.iter().map(|re| pbch_grid[re.l][re.k]).collect();
    let mut soft: [Vec<f32>; 3] = Default::default();
    for (out, &n_ports) in soft.iter_mut().zip(&PORT_HYPOTHESES) {
        let h: Vec<Vec<Complex32>> = channels[..n_ports]
            .iter()
            .map(|ch| res.iter().map(|re| ch.h[re.k]).collect())
            .collect();
        let x = combine(&r, &h, n_ports)?;
        // Normalise so the soft values are O(1) whatever the input scale.
        let scale = x.iter().map(|v| v.norm()).sum::<f32>() / x.len().max(1) as f32;
        *out = qpsk_soft(&x)
            .iter()
            .map(|v| v / scale.max(f32::MIN_POSITIVE))
            .collect();
    }
    Ok(PbchFrame {
        soft,
        port_coherence,
    })
}
