//! Tests of the whole DL-SCH chain (encode -> decode) in [`super`].

use super::*;

fn bits(n: usize, seed: u64) -> Vec<u8> {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 29) as u8 & 1
        })
        .collect()
}

fn llr(coded: &[u8]) -> Vec<f32> {
    coded
        .iter()
        .map(|&b| if b == 0 { 2.5 } else { -2.5 })
        .collect()
}

fn cfg(tbs_bits: usize, g_bits: usize, qm: usize, n_layers: usize, rv: u8) -> DlschConfig {
    DlschConfig {
        tbs_bits,
        g_bits,
        qm,
        n_layers,
        rv,
        n_soft_bits: None,
    }
}

fn round_trip(c: &DlschConfig) -> DlschDecode {
    let tb = bits(c.tbs_bits, (c.tbs_bits * 31 + c.g_bits) as u64);
    let coded = encode_transport_block(&tb, c).unwrap();
    assert_eq!(coded.len(), c.g_bits);
    let out = decode_transport_block(&llr(&coded), c, 8).unwrap();
    assert!(out.crc_ok, "{c:?}");
    assert_eq!(out.tb_bits, tb, "{c:?}");
    out
}

#[test]
fn single_and_multi_block_round_trips() {
    // TBS 6200 and 20000 give C = 2 and C = 4 (B = 6224 and 20024 bits).
    for tbs in [16usize, 56, 152, 1000, 6200, 20_000] {
        let unit = 2;
        let g = (3 * (tbs + 24) + 200).div_ceil(unit) * unit;
        let out = round_trip(&cfg(tbs, g, 2, 1, 0));
        assert_eq!(out.iterations, 1, "TBS {tbs}");
    }
}

#[test]
fn every_rv_modulation_and_layer_count() {
    for (tbs, c_expected) in [(1000usize, 1), (12_960, 3)] {
        assert_eq!(Segmentation::new(tbs + 24).unwrap().c, c_expected);
        for qm in [2, 4, 6] {
            for n_layers in [1, 2] {
                for rv in 0..4 {
                    // Code rate about 0.5: every rv alone carries enough parity.
                    let unit = qm * n_layers;
                    let g = (2 * (tbs + 24)).div_ceil(unit) * unit;
                    round_trip(&cfg(tbs, g, qm, n_layers, rv));
                }
            }
        }
    }
}

#[test]
fn punctured_and_repeated_rates() {
    // Rate 0.9 (puncturing) and rate 0.1 (the circular buffer repeats about 3.3 times).
    round_trip(&cfg(1000, 1136, 2, 1, 0));
    round_trip(&cfg(1000, 10_240, 4, 1, 0));
    round_trip(&cfg(6200, 6912, 6, 1, 0));
}

#[test]
fn limited_soft_buffer_round_trips() {
    // Category 1 soft buffer: N_IR = 250368 / 8 = 31296 bits shared by C = 4 blocks gives
    // N_cb = 7824 < K_w = 3 * 5088 = 15264 (K+ = 5056): a mother code rate of about 0.65,
    // and the transmitter and receiver agree on it.
    let mut c = cfg(20_000, 40_000, 2, 1, 0);
    c.n_soft_bits = Some(250_368);
    for rv in 0..4 {
        c.rv = rv;
        round_trip(&c);
    }
    let seg = Segmentation::new(20_024).unwrap();
    let rm = TurboRateMatcher::new(seg.k_plus, 0, seg.c, c.n_ir()).unwrap();
    assert_eq!(rm.n_cb(), 31_296 / seg.c);
}

#[test]
fn corrupted_word_fails_the_crc() {
    let c = cfg(1000, 3200, 2, 1, 0);
    // Random signs: no codeword is near, the decoder must report a CRC failure.
    let noise = bits(3200, 99);
    let soft: Vec<f32> = noise
        .iter()
        .map(|&b| if b == 0 { 1.0 } else { -1.0 })
        .collect();
    let out = decode_transport_block(&soft, &c, 4).unwrap();
    assert!(!out.crc_ok);
    assert_eq!(out.iterations, 4);
    assert_eq!(out.tb_bits.len(), 1000);
    // A multi-block word with one block wiped out fails too.
    let c = cfg(20_000, 62_000, 2, 1, 0);
    let tb = bits(20_000, 6);
    let mut soft = llr(&encode_transport_block(&tb, &c).unwrap());
    for v in &mut soft[20_000..30_000] {
        *v = -*v;
    }
    let out = decode_transport_block(&soft, &c, 3).unwrap();
    assert!(!out.crc_ok);
}

#[test]
fn bad_arguments_are_errors() {
    let c = cfg(1000, 3200, 2, 1, 0);
    let tb = bits(1000, 1);
    assert!(encode_transport_block(&tb[..999], &c).is_err());
    let mut not_bits = tb.clone();
    not_bits[7] = 3;
    assert!(encode_transport_block(&not_bits, &c).is_err());
    for bad in [
        cfg(1000, 3201, 2, 1, 0),
        cfg(1000, 3200, 3, 1, 0),
        cfg(1000, 3200, 2, 0, 0),
        cfg(1000, 3200, 2, 1, 4),
        cfg(0, 3200, 2, 1, 0),
        cfg(1000, 0, 2, 1, 0),
        cfg(1000, 3204, 4, 2, 0),
    ] {
        assert!(encode_transport_block(&tb, &bad).is_err(), "{bad:?}");
        assert!(decode_transport_block(&vec![0.0; bad.g_bits], &bad, 8).is_err());
    }
    assert!(decode_transport_block(&[0.0; 3199], &c, 8).is_err());
    assert!(decode_transport_block(&[0.0; 3200], &c, 0).is_err());
    let mut nan = vec![1.0f32; 3200];
    nan[5] = f32::NAN;
    assert!(decode_transport_block(&nan, &c, 8).is_err());
}

#[test]
fn fewer_coded_bits_than_blocks_is_not_a_panic() {
    // G' = 1 < C = 4: three blocks get E = 0 (TS 36.212 §5.1.4.1.2 allows it); nothing can be
    // decoded, and the decoder says so through the CRC.
    let c = cfg(20_000, 2, 2, 1, 0);
    let coded = encode_transport_block(&bits(20_000, 2), &c).unwrap();
    assert_eq!(coded.len(), 2);
    let out = decode_transport_block(&llr(&coded), &c, 2).unwrap();
    assert!(!out.crc_ok);
    assert_eq!(out.tb_bits.len(), 20_000);
}
