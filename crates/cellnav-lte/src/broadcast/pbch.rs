//! BCH transport channel and PBCH bit/symbol processing (TS 36.212 §5.3.1, TS 36.211 §6.6;
//! chapter Section 6.2.2, Figure 33).
//!
//! Transmit: 24 MIB bits -> CRC-16 (§5.1.1 `g_CRC16`) masked by the antenna-port mask
//! (§5.3.1.1, Table 5.3.1.1-1) -> tail-biting convolutional code `K = 7`, rate 1/3,
//! generators 133, 171, 165 octal (§5.1.3.1) -> rate matching to `E = 1920` bits (normal CP) or
//! 1728 (extended CP) (§5.1.4.2) -> scrambling with the Gold sequence `c_init = N_ID^cell`
//! (TS 36.211 §6.6.1), restarted every frame with `n_f mod 4 = 0` -> QPSK (§7.1.2); frame
//! `n_f` carries bits `[(n_f mod 4) E/4, (n_f mod 4 + 1) E/4)`.
//! Receive: the same in reverse on soft values, with a blind search over the 40 ms block
//! offset (the two SFN LSBs) and the CRC mask (the port count).

use crate::error::{LteError, invalid};
use crate::gold::gold_sequence;
use crate::mib::MIB_BITS;
use crate::ofdm::CyclicPrefix;
use crate::rate_match::{rate_dematch, rate_match};
use cellnav_dsp::conv::ConvCode;
use cellnav_dsp::crc::CRC16_LTE;
use num_complex::Complex32;

/// BCH transport block plus CRC, `K = A + L = 40` bits.
pub const BCH_CODED_INPUT: usize = MIB_BITS + 16;
/// Generators of the LTE convolutional code (TS 36.212 §5.1.3.1, Figure 5.1.3-1).
pub const LTE_CONV_GENERATORS: [u32; 3] = [0o133, 0o171, 0o165];
/// Constraint length of the LTE convolutional code.
pub const LTE_CONV_K: usize = 7;

/// Rate-matched PBCH bits over the 40 ms period: 1920 (normal CP) or 1728 (extended CP).
pub fn pbch_e(cp: CyclicPrefix) -> usize {
    match cp {
        CyclicPrefix::Normal => 1920,
        CyclicPrefix::Extended => 1728,
    }
}

/// PBCH bits per radio frame (a quarter of [`pbch_e`]): 480 or 432.
pub fn pbch_bits_per_frame(cp: CyclicPrefix) -> usize {
    pbch_e(cp) / 4
}

/// CRC mask `x_ant` for 1, 2 or 4 transmit antenna ports (TS 36.212 Table 5.3.1.1-1).
pub fn crc_mask(n_ports: usize) -> Result<u16, LteError> {
    match n_ports {
        1 => Ok(0x0000),
        2 => Ok(0xFFFF),
        4 => Ok(0x5555), // <0,1,0,1,...,0,1>, first bit first = MSB.
        _ => Err(invalid("n_ports", n_ports, "1, 2 or 4")),
    }
}

fn lte_code() -> Result<ConvCode, LteError> {
    ConvCode::new(LTE_CONV_K, &LTE_CONV_GENERATORS).map_err(|e| LteError::Dsp(e.to_string()))
}

/// The scrambling sequence of the whole 40 ms period (`c_init = N_ID^cell`, §6.6.1).
pub fn pbch_scrambling(cell_id: u16, cp: CyclicPrefix) -> Vec<u8> {
    gold_sequence(cell_id as u32, pbch_e(cp))
}

/// The `E` scrambled PBCH bits of a 40 ms period for a 24-bit MIB.
pub fn bch_encode(
    mib_bits: &[u8],
    n_ports: usize,
    cell_id: u16,
    cp: CyclicPrefix,
) -> Result<Vec<u8>, LteError> {
    if mib_bits.len() != MIB_BITS {
        return Err(LteError::BadLength {
            field: "mib_bits",
            got: mib_bits.len(),
            expected: MIB_BITS,
        });
    }
    if cell_id > crate::crs::MAX_CELL_ID {
        return Err(invalid("cell_id", cell_id, "0..=503"));
    }
    let mask = crc_mask(n_ports)?;
    let mut c = CRC16_LTE.append_bits(mib_bits);
    for (i, b) in c[MIB_BITS..].iter_mut().enumerate() {
        *b ^= ((mask >> (15 - i)) & 1) as u8;
    }
    let coded = lte_code()?.encode_tail_biting(&c);
    let e = rate_match(&coded, pbch_e(cp))?;
    let scr = pbch_scrambling(cell_id, cp);
    Ok(e.iter().zip(&scr).map(|(a, b)| a ^ b).collect())
}

/// QPSK of TS 36.211 §7.1.2: `(b0, b1) -> ((1 - 2 b0) + j (1 - 2 b1)) / sqrt(2)`.
pub fn qpsk(bits: &[u8]) -> Vec<Complex32> {
    let a = std::f32::consts::FRAC_1_SQRT_2;
    bits.chunks_exact(2)
        .map(|p| Complex32::new(a * (1.0 - 2.0 * p[0] as f32), a * (1.0 - 2.0 * p[1] as f32)))
        .collect()
}

/// Soft bits of QPSK symbols (bit 0 -> positive), the inverse of [`qpsk`].
pub fn qpsk_soft(symbols: &[Complex32]) -> Vec<f32> {
    symbols.iter().flat_map(|s| [s.re, s.im]).collect()
}

/// A successfully decoded BCH block.
#[derive(Debug, Clone, PartialEq)]
pub struct BchDecoded {
    /// The 24 MIB bits.
    pub mib_bits: Vec<u8>,
    /// Port count given by the CRC mask (1, 2 or 4).
    pub n_ports: usize,
    /// Position of the frame in the 40 ms PBCH period (`SFN mod 4`).
    pub block_offset: usize,
}

/// Decodes the soft bits of one frame's PBCH (`E/4` values, bit 0 positive, scrambled) trying
/// the four 40 ms offsets. Returns the decodes whose CRC matches one of the three masks (normally
/// zero or one).
pub fn bch_decode_frame(
    soft: &[f32],
    cell_id: u16,
    cp: CyclicPrefix,
) -> Result<Vec<BchDecoded>, LteError> {
    let mut found = Vec::new();
    for offset in 0..4 {
        found.extend(bch_decode_frames(&[soft], offset, cell_id, cp)?);
    }
    Ok(found)
}

/// Decodes the soft bits of consecutive frames of one 40 ms period, the first at position
/// `offset` (`SFN mod 4`) of it: frame `k` fills quarter `offset + k` of the `E` rate-matched
/// bits (TS 36.211 §6.6.1, §6.6.4), the quarters not received stay at zero. Combining the
/// frames of a period gains up to 6 dB over one frame (TS 36.212 §5.3.1: one codeword sent over
/// four frames). Returns the decodes whose CRC matches one of the three masks.
pub fn bch_decode_frames(
    frames: &[&[f32]],
    offset: usize,
    cell_id: u16,
    cp: CyclicPrefix,
) -> Result<Vec<BchDecoded>, LteError> {
    let per_frame = pbch_bits_per_frame(cp);
    if frames.is_empty() || offset + frames.len() > 4 {
        return Err(invalid(
            "PBCH frames",
            format!("{} from offset {offset}", frames.len()),
            "1 to 4 frames inside one 40 ms period",
        ));
    }
    if let Some(f) = frames.iter().find(|f| f.len() != per_frame) {
        return Err(LteError::BadLength {
            field: "soft",
            got: f.len(),
            expected: per_frame,
        });
    }
    let code = lte_code()?;
    let scr = pbch_scrambling(cell_id, cp);
    let mut full = vec![0.0f32; pbch_e(cp)];
    for (k, soft) in frames.iter().enumerate() {
        for (i, s) in soft.iter().enumerate() {
            let j = (offset + k) * per_frame + i;
            full[j] = if scr[j] == 0 { *s } else { -*s };
        }
    }
    let coded = rate_dematch(&full, BCH_CODED_INPUT);
    let bits = code
        .decode_tail_biting(&coded)
        .map_err(|e| LteError::Dsp(e.to_string()))?;
    let crc = CRC16_LTE.compute_bits(&bits[..MIB_BITS]) as u16;
    let got = bits[MIB_BITS..]
        .iter()
        .fold(0u16, |acc, &b| (acc << 1) | b as u16);
    let mut found = Vec::new();
    for n_ports in [1, 2, 4] {
        if crc ^ got == crc_mask(n_ports)? {
            found.push(BchDecoded {
                mib_bits: bits[..MIB_BITS].to_vec(),
                n_ports,
                block_offset: offset,
            });
        }
    }
    Ok(found)
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the standard's formulas
mod tests {
    use super::*;

    fn payload() -> Vec<u8> {
        "011010000001110000000000"
            .bytes()
            .map(|b| b - b'0')
            .collect()
    }

    #[test]
    fn masks_of_table_5_3_1_1_1() {
        assert_eq!(crc_mask(1).unwrap(), 0);
        assert_eq!(crc_mask(2).unwrap(), 0xFFFF);
        // <0,1,0,1,...>: first (MSB) bit 0, last bit 1.
        assert_eq!(crc_mask(4).unwrap() >> 15, 0);
        assert_eq!(crc_mask(4).unwrap() & 1, 1);
        assert!(crc_mask(3).is_err());
    }

    #[test]
    fn noiseless_round_trip_every_offset_and_port_count() {
        for cp in [CyclicPrefix::Normal, CyclicPrefix::Extended] {
            for n_ports in [1, 2, 4] {
                let e = bch_encode(&payload(), n_ports, 150, cp).unwrap();
                assert_eq!(e.len(), pbch_e(cp));
                let q = pbch_bits_per_frame(cp);
                for offset in 0..4 {
                    let soft: Vec<f32> = e[offset * q..(offset + 1) * q]
                        .iter()
                        .map(|&b| 1.0 - 2.0 * b as f32)
                        .collect();
                    let d = bch_decode_frame(&soft, 150, cp).unwrap();
                    assert_eq!(
                        d,
                        vec![BchDecoded {
                            mib_bits: payload(),
                            n_ports,
                            block_offset: offset
                        }],
                        "{cp:?} ports {n_ports} offset {offset}"
                    );
                }
            }
        }
    }

    /// At Es/N0 = -10 dB per coded bit one frame holds 480 coded bits of the 40 (24 MIB + 16
    /// CRC): Eb/N0 = 0.8 dB, below what the K = 7 rate-1/3 code needs for a 40-bit block;
    /// the four frames of the period give 6.8 dB, well above it.
    #[test]
    fn four_frames_of_a_period_decode_where_one_does_not() {
        let cp = CyclicPrefix::Normal;
        let e = bch_encode(&payload(), 2, 77, cp).unwrap();
        let sigma = 10f32.sqrt();
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (mut single, mut combined) = (0, 0);
        let trials = 20;
        for _ in 0..trials {
            let soft: Vec<f32> = e
                .iter()
                .map(|&b| {
                    let n = (-2.0 * uniform().ln()).sqrt()
                        * (2.0 * std::f64::consts::PI * uniform()).cos();
                    1.0 - 2.0 * b as f32 + sigma * n as f32
                })
                .collect();
            let frames: Vec<&[f32]> = soft.chunks(480).collect();
            let good =
                |d: &[BchDecoded]| d.iter().any(|d| d.mib_bits == payload() && d.n_ports == 2);
            if good(&bch_decode_frames(&frames[..1], 0, 77, cp).unwrap()) {
                single += 1;
            }
            if good(&bch_decode_frames(&frames, 0, 77, cp).unwrap()) {
                combined += 1;
            }
        }
        assert!(
            single <= trials / 2,
            "one frame decoded {single} of {trials}"
        );
        assert!(
            combined >= trials - 1,
            "four frames decoded {combined} of {trials}"
        );
        // Frames 2 and 3 alone, at offset 2.
        let clean: Vec<f32> = e.iter().map(|&b| 1.0 - 2.0 * b as f32).collect();
        let two: Vec<&[f32]> = clean[960..].chunks(480).collect();
        assert_eq!(
            bch_decode_frames(&two, 2, 77, cp).unwrap()[0].mib_bits,
            payload()
        );
        assert!(bch_decode_frames(&two, 3, 77, cp).is_err());
        assert!(bch_decode_frames(&[], 0, 77, cp).is_err());
    }

    #[test]
    fn wrong_cell_or_corruption_fails_the_crc() {
        let e = bch_encode(&payload(), 2, 150, CyclicPrefix::Normal).unwrap();
        let soft: Vec<f32> = e[..480].iter().map(|&b| 1.0 - 2.0 * b as f32).collect();
        assert!(
            bch_decode_frame(&soft, 151, CyclicPrefix::Normal)
                .unwrap()
                .is_empty()
        );
        // Flip every second soft bit: far beyond what the code corrects.
        let bad: Vec<f32> = soft
            .iter()
            .enumerate()
            .map(|(i, s)| if i % 2 == 0 { -s } else { *s })
            .collect();
        assert!(
            bch_decode_frame(&bad, 150, CyclicPrefix::Normal)
                .unwrap()
                .is_empty()
        );
        assert!(bch_decode_frame(&soft[..100], 150, CyclicPrefix::Normal).is_err());
        assert!(bch_encode(&payload()[..20], 1, 0, CyclicPrefix::Normal).is_err());
        assert!(bch_encode(&payload(), 3, 0, CyclicPrefix::Normal).is_err());
    }

    #[test]
    fn qpsk_round_trip() {
        let bits = [0u8, 0, 0, 1, 1, 0, 1, 1];
        let s = qpsk(&bits);
        assert!((s[1] - Complex32::new(1.0, -1.0) / 2f32.sqrt()).norm() < 1e-6);
        let back: Vec<u8> = qpsk_soft(&s).iter().map(|&v| u8::from(v < 0.0)).collect();
        assert_eq!(back, bits);
    }
}
