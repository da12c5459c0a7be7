//! Modulation mapper (TS 36.211 §7.1.2-§7.1.4) and its max-log soft demapper.
//!
//! Each modulation is the product of two Gray-coded PAMs: the even bits `b0, b2, b4` set the
//! in-phase level, the odd bits `b1, b3, b5` the quadrature level (Tables 7.1.2-1, 7.1.3-1,
//! 7.1.4-1 written as formulas):
//! - QPSK: `I = (1 - 2 b0) / sqrt 2`;
//! - 16QAM: `I = (1 - 2 b0)(2 - (1 - 2 b2)) / sqrt 10`;
//! - 64QAM: `I = (1 - 2 b0)(4 - (1 - 2 b2)(2 - (1 - 2 b4))) / sqrt 42`;
//!
//! and likewise `Q` from the odd bits. Soft values: for an equalised symbol `x_hat = x + n`
//! with complex noise variance `1 / snr`, `LLR(b) = snr (min_{b=1} |y - s|^2 - min_{b=0}
//! |y - s|^2)` per dimension (max-log), so **positive means bit 0** as elsewhere in the crate.

use crate::error::{LteError, invalid};
use num_complex::Complex32;

/// A PDSCH modulation (`Q_m` = 2, 4, 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Modulation {
    /// `Q_m = 2`.
    Qpsk,
    /// `Q_m = 4`.
    Qam16,
    /// `Q_m = 6`.
    Qam64,
}

impl Modulation {
    /// Bits per symbol `Q_m`.
    pub fn bits_per_symbol(self) -> usize {
        match self {
            Modulation::Qpsk => 2,
            Modulation::Qam16 => 4,
            Modulation::Qam64 => 6,
        }
    }

    /// The modulation of modulation order `Q_m`.
    pub fn from_qm(qm: usize) -> Result<Self, LteError> {
        match qm {
            2 => Ok(Modulation::Qpsk),
            4 => Ok(Modulation::Qam16),
            6 => Ok(Modulation::Qam64),
            _ => Err(invalid("qm", qm, "2, 4 or 6")),
        }
    }

    /// The PAM level of one dimension for its `Q_m / 2` bits (`bits[0]` the sign bit).
    fn level(self, bits: &[u8]) -> f32 {
        let s = |i: usize| 1.0 - 2.0 * f32::from(bits[i]);
        match self {
            Modulation::Qpsk => s(0) * std::f32::consts::FRAC_1_SQRT_2,
            Modulation::Qam16 => s(0) * (2.0 - s(1)) / 10f32.sqrt(),
            Modulation::Qam64 => s(0) * (4.0 - s(1) * (2.0 - s(2))) / 42f32.sqrt(),
        }
    }

    /// Every `(bits, level)` of one dimension.
    fn levels(self) -> Vec<(Vec<u8>, f32)> {
        let m = self.bits_per_symbol() / 2;
        (0..1usize << m)
            .map(|v| {
                let bits: Vec<u8> = (0..m).map(|i| ((v >> (m - 1 - i)) & 1) as u8).collect();
                let level = self.level(&bits);
                (bits, level)
            })
            .collect()
    }
}

/// Maps `bits` (a multiple of `Q_m`, values 0/1) to unit-power symbols.
pub fn modulate(bits: &[u8], m: Modulation) -> Result<Vec<Complex32>, LteError> {
    let qm = m.bits_per_symbol();
    if !bits.len().is_multiple_of(qm) {
        return Err(LteError::BadLength {
            field: "bits",
            got: bits.len(),
            expected: bits.len().div_ceil(qm) * qm,
        });
    }
    Ok(bits
        .chunks_exact(qm)
        .map(|c| {
            let even: Vec<u8> = c.iter().step_by(2).map(|&b| u8::from(b != 0)).collect();
            let odd: Vec<u8> = c
                .iter()
                .skip(1)
                .step_by(2)
                .map(|&b| u8::from(b != 0))
                .collect();
            Complex32::new(m.level(&even), m.level(&odd))
        })
        .collect())
}

/// Max-log soft bits of equalised symbols with per-symbol SNR `snr` (positive = bit 0).
pub fn demodulate_soft(
    symbols: &[Complex32],
    snr: &[f32],
    m: Modulation,
) -> Result<Vec<f32>, LteError> {
    if snr.len() != symbols.len() {
        return Err(LteError::BadLength {
            field: "snr",
            got: snr.len(),
            expected: symbols.len(),
        });
    }
    let levels = m.levels();
    let half = m.bits_per_symbol() / 2;
    let mut out = Vec::with_capacity(symbols.len() * m.bits_per_symbol());
    for (x, &rho) in symbols.iter().zip(snr) {
        let mut dims = [[0.0f32; 3]; 2];
        for (d, y) in [x.re, x.im].into_iter().enumerate() {
            for (b, llr) in dims[d].iter_mut().enumerate().take(half) {
                let (mut d0, mut d1) = (f32::INFINITY, f32::INFINITY);
                for (bits, s) in &levels {
                    let e = (y - s) * (y - s);
                    if bits[b] == 0 {
                        d0 = d0.min(e);
                    } else {
                        d1 = d1.min(e);
                    }
                }
                *llr = rho * (d1 - d0);
            }
        }
        for (i_llr, q_llr) in dims[0].iter().zip(&dims[1]).take(half) {
            out.push(*i_llr);
            out.push(*q_llr);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_entries() {
        let q = modulate(&[0, 1], Modulation::Qpsk).unwrap()[0];
        assert!((q - Complex32::new(1.0, -1.0) / 2f32.sqrt()).norm() < 1e-6);
        // Table 7.1.3-1: 0001 -> (1, 3)/sqrt10, 1110 -> (-3, -1)/sqrt10.
        let s = modulate(&[0, 0, 0, 1, 1, 1, 1, 0], Modulation::Qam16).unwrap();
        assert!((s[0] - Complex32::new(1.0, 3.0) / 10f32.sqrt()).norm() < 1e-6);
        assert!((s[1] - Complex32::new(-3.0, -1.0) / 10f32.sqrt()).norm() < 1e-6);
        // Table 7.1.4-1: 000000 -> (3, 3), 001000 -> (5, 3), 000101 -> (3, 7), 111111 -> (-7, -7).
        let b = [
            0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 1, 0, 1, 1, 1, 1, 1, 1, 1,
        ];
        let s = modulate(&b, Modulation::Qam64).unwrap();
        let r = 42f32.sqrt();
        for (got, want) in s
            .iter()
            .zip([(3.0, 3.0), (5.0, 3.0), (3.0, 7.0), (-7.0, -7.0)])
        {
            assert!(
                (got - Complex32::new(want.0, want.1) / r).norm() < 1e-6,
                "{got}"
            );
        }
        assert!(modulate(&[0, 1, 0], Modulation::Qam16).is_err());
        assert!(Modulation::from_qm(3).is_err());
    }

    #[test]
    fn unit_power_and_hard_decisions_round_trip() {
        for m in [Modulation::Qpsk, Modulation::Qam16, Modulation::Qam64] {
            let qm = m.bits_per_symbol();
            let n = 1 << qm;
            let bits: Vec<u8> = (0..n)
                .flat_map(|v| (0..qm).map(move |i| ((v >> (qm - 1 - i)) & 1) as u8))
                .collect();
            let s = modulate(&bits, m).unwrap();
            let p = s.iter().map(|x| x.norm_sqr()).sum::<f32>() / n as f32;
            assert!((p - 1.0).abs() < 1e-5, "{m:?} power {p}");
            let soft = demodulate_soft(&s, &vec![10.0; s.len()], m).unwrap();
            let hard: Vec<u8> = soft.iter().map(|&v| u8::from(v < 0.0)).collect();
            assert_eq!(hard, bits, "{m:?}");
            assert!(soft.iter().all(|v| v.abs() > 0.1));
        }
        assert!(demodulate_soft(&[Complex32::new(0.0, 0.0)], &[], Modulation::Qpsk).is_err());
    }
}
