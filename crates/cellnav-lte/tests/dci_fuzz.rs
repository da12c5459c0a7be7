//! Fuzzing the DCI decoders (issue 6): random and mutated inputs through the blind PDCCH
//! decoder (`dci_decode`: rate recovery, Viterbi, CRC with RNTI mask), the bit-field parser
//! (`unpack` for formats 1A and 1C at every bandwidth, including sizes that do not match) and
//! the resource-allocation decoders it feeds (`Dci1A::allocation`, `Dci1C::allocation`,
//! `riv_decode`, `distributed_prbs`). Asserted: no panic, every error is an `Err`, and whatever
//! `unpack` accepts packs to the same size and unpacks back to the same fields.
//!
//! `PROPTEST_CASES` sets the case count (default below keeps the test to a few seconds); the
//! issue's long run: `PROPTEST_CASES=200000 cargo test -p cellnav-lte --test dci_fuzz --release`.

use cellnav_lte::control::allocation::{distributed_prbs, riv_decode};
use cellnav_lte::control::dci::{Dci, DciFormat, dci_bits, dci_decode, pack, unpack};
use cellnav_lte::frame::DuplexMode;
use proptest::prelude::*;

/// The bandwidths of TS 36.101 (chapter Table 4), plus out-of-range values.
const N_RB: [usize; 8] = [6, 15, 25, 50, 75, 100, 0, 111];

fn config() -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    ProptestConfig {
        cases,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    /// Random bit strings of any length through `unpack` (both formats, every bandwidth);
    /// accepted ones round-trip through `pack` and their allocations decode or fail cleanly.
    #[test]
    fn unpack_never_panics(
        bits in proptest::collection::vec(0u8..=1, 0..64),
        rb in 0usize..N_RB.len(),
        one_c in any::<bool>(),
        tdd in any::<bool>(),
    ) {
        let n_rb = N_RB[rb];
        let format = if one_c { DciFormat::Format1C } else { DciFormat::Format1A };
        let duplex = if tdd { DuplexMode::Tdd } else { DuplexMode::Fdd };
        if let Ok(dci) = unpack(&bits, format, n_rb, duplex) {
            // Value-level round trip (padding bits are written as the zeros TS 36.212
            // §5.3.3.1.3 prescribes and ignored on receipt, so the bits themselves may differ
            // there: the fuzzer found a 1A with a set padding bit).
            let again = pack(&dci, n_rb, duplex).expect("an unpacked DCI packs");
            prop_assert_eq!(again.len(), bits.len());
            prop_assert_eq!(
                unpack(&again, format, n_rb, duplex).expect("packed DCI unpacks"),
                dci
            );
            let _ = match &dci {
                Dci::Format1A(d) => d.allocation(n_rb).map(|_| ()),
                Dci::Format1C(d) => d.allocation(n_rb).map(|_| ()),
            };
        }
    }

    /// Random soft values (including NaN, infinities and huge magnitudes) at random lengths,
    /// payload sizes and RNTIs through the blind decoder.
    #[test]
    fn dci_decode_never_panics(
        soft in proptest::collection::vec(
            prop_oneof![
                8 => -20.0f32..20.0,
                1 => Just(f32::NAN),
                1 => Just(f32::INFINITY),
                1 => Just(f32::NEG_INFINITY),
                1 => Just(1e30f32),
            ],
            0..700,
        ),
        a_bits in 0usize..80,
        rnti in any::<u16>(),
    ) {
        let _ = dci_decode(&soft, a_bits, rnti);
    }

    /// The real sizes: random payloads of the right size for 1A and 1C, encoded, corrupted by
    /// random sign flips, decoded: the decoder either returns a payload of that size or none.
    #[test]
    fn mutated_codewords_decode_or_fail_cleanly(
        rb in 0usize..6,
        one_c in any::<bool>(),
        seed in any::<u64>(),
        flips in proptest::collection::vec(0usize..576, 0..40),
        level in prop_oneof![Just(4usize), Just(8usize)],
        tdd in any::<bool>(),
    ) {
        let n_rb = N_RB[rb];
        let format = if one_c { DciFormat::Format1C } else { DciFormat::Format1A };
        let duplex = if tdd { DuplexMode::Tdd } else { DuplexMode::Fdd };
        let a = dci_bits(format, n_rb, duplex).expect("size");
        let mut state = seed | 1;
        let payload: Vec<u8> = (0..a)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state & 1) as u8
            })
            .collect();
        let e = cellnav_lte::control::dci::dci_encode(&payload, 0xFFFF, 72 * level)
            .expect("encodes");
        let mut soft: Vec<f32> = e.iter().map(|&b| if b == 0 { 1.0 } else { -1.0 }).collect();
        let len = soft.len();
        for f in flips {
            if let Some(s) = soft.get_mut(f % len) {
                *s = -*s;
            }
        }
        if let Ok(Some(p)) = dci_decode(&soft, a, 0xFFFF) {
            prop_assert_eq!(p.len(), a);
        }
    }

    /// Random RIVs and VRB lists through the allocation decoders.
    #[test]
    fn allocations_never_panic(
        riv in any::<u32>(),
        rb in 0usize..N_RB.len(),
        vrbs in proptest::collection::vec(0usize..200, 0..20),
        gap2 in any::<bool>(),
    ) {
        let n_rb = N_RB[rb];
        let _ = riv_decode(riv, n_rb);
        let _ = distributed_prbs(&vrbs, n_rb, gap2);
    }
}
