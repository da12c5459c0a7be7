//! SIB1 and SIB4 round trips through the whole chain: [`si_broadcast`] frames (PCFICH, SI-RNTI
//! DCI 1A, DL-SCH-coded PDSCH) -> OFDM -> per-port complex gains, a carrier offset and white
//! Gaussian noise -> cell search and MIB -> `find_system_information` -> cellnav-rrc decoding,
//! at MCS 2, 5 and 9, on 6, 25 and 50 PRB, with 1 and 2 antenna ports; and SIB1 at each of
//! its four redundancy versions (15 PRB, 2 ports).
//!
//! [`si_broadcast`]: cellnav_lte::si_broadcast

use cellnav_lte::cell_search::{CellSearchConfig, decode_mib, search_cell};
use cellnav_lte::control::decode::find_system_information;
use cellnav_lte::frame::DuplexMode;
use cellnav_lte::mib::{Mib, PhichDuration, PhichResource};
use cellnav_lte::ofdm::{Bandwidth, CyclicPrefix};
use cellnav_lte::si_broadcast::{SiBroadcast, SiMessageKind, build_frame_with_si};
use cellnav_lte::transmitter::{CellConfig, modulate_frame};
use cellnav_rrc::{BcchDlSchMessage, decode_bcch_dl_sch};
use num_complex::Complex32;
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

/// Signal-to-noise ratio per time-domain sample over the whole FFT band (the SNR per used
/// resource element is `10 log10(N_FFT / 12 N_RB)` higher: 2.5 dB on 6 PRB, 2.3 dB on 50).
const SNR_DB: f32 = 6.0;

fn gaussian(rng: &mut ChaCha8Rng, var: f32) -> Complex32 {
    let u = (rng.next_u32() as f32 + 0.5) / 4_294_967_296.0;
    let v = (rng.next_u32() as f32 + 0.5) / 4_294_967_296.0;
    Complex32::from_polar((-var * u.ln()).sqrt(), 2.0 * std::f32::consts::PI * v)
}

/// Frames SFN 0 and 1 through the channel, 777 noise samples first.
fn received(cfg: &CellConfig, si: &SiBroadcast, seed: u64) -> (Vec<Complex32>, usize) {
    let bw = cfg.mib.bandwidth;
    let gains = [Complex32::new(0.8, 0.3), Complex32::new(-0.3, 0.5)];
    let mut x = vec![Complex32::new(0.0, 0.0); 777];
    for sfn in 0..2 {
        let (grid, sent) = build_frame_with_si(cfg, si, sfn).expect("frame with SI");
        assert_eq!(sent.len(), if sfn == 0 { 2 } else { 0 }, "{sent:?}");
        let ports = modulate_frame(&grid, bw.n_rb(), bw.fft_size(), cfg.cp).expect("OFDM");
        for i in 0..ports[0].len() {
            x.push(ports.iter().zip(&gains).map(|(p, g)| p[i] * g).sum());
        }
    }
    let fs = bw.fft_size() as f64 * 15e3;
    let mut x = cellnav_lte::cfo::mix(&x, 1_234.0, fs);
    let power = x[777..].iter().map(|v| v.norm_sqr()).sum::<f32>() / (x.len() - 777) as f32;
    let var = power / 10f32.powf(SNR_DB / 10.0);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for v in &mut x {
        *v += gaussian(&mut rng, var);
    }
    (x, bw.fft_size())
}

#[test]
fn sib1_and_sib4_round_trip_for_every_mcs_bandwidth_and_port_count() {
    let mut cases = 0;
    for (bw, cell_id) in [
        (Bandwidth::Mhz1_4, 1u16),
        (Bandwidth::Mhz5, 77),
        (Bandwidth::Mhz10, 150),
    ] {
        for n_ports in [1usize, 2] {
            for mcs in [2u8, 5, 9] {
                let mib = Mib::new(bw, PhichDuration::Normal, PhichResource::One, 0).unwrap();
                let cfg = CellConfig {
                    cell_id,
                    cp: CyclicPrefix::Normal,
                    duplex: DuplexMode::Fdd,
                    n_ports,
                    mib,
                };
                let mut si = SiBroadcast::new(
                    [0, 0, 1],
                    &[0, 1],
                    1,
                    0x019B_0000 + u32::from(cell_id),
                    &[cell_id + 1, 300, 503],
                );
                si.mcs = mcs;
                let label = format!("{} PRB, {n_ports} port(s), MCS {mcs}", bw.n_rb());
                let (_, plan) = build_frame_with_si(&cfg, &si, 0).unwrap();
                let (x, fft) = received(&cfg, &si, 11 + cases);
                let cell = search_cell(&x, fft, &CellSearchConfig::default()).expect(&label);
                assert_eq!(cell.cell_id, cell_id, "{label}");
                let mib_rx = decode_mib(&x, fft, &cell).expect(&label);
                assert_eq!(mib_rx.n_ports, n_ports, "{label}");
                let found = find_system_information(&x, fft, &cell, &mib_rx).unwrap();
                let good: Vec<_> = found.iter().filter(|(_, s)| s.crc_ok).collect();
                // Exactly the two transmissions of SFN 0, and nothing in SFN 1.
                let subframes: Vec<usize> = good.iter().map(|(sf, _)| *sf).collect();
                let expected: Vec<usize> = plan.iter().map(|t| t.subframe).collect();
                assert_eq!(subframes, expected, "{label}: {found:?}");
                for ((_, d), t) in good.iter().zip(&plan) {
                    assert_eq!(d.tbs_bits, t.tbs_bits, "{label}");
                    assert_eq!(d.allocation.length, t.n_prb, "{label}");
                    match (decode_bcch_dl_sch(&d.tb_bytes).expect(&label), t.kind) {
                        (BcchDlSchMessage::Sib1(s), SiMessageKind::Sib1) => {
                            assert_eq!(s, si.sib1, "{label}")
                        }
                        (BcchDlSchMessage::SystemInformation(m), SiMessageKind::Sib4) => {
                            let sib4 = m.sib4().expect("SIB4 in the SI message");
                            assert_eq!(sib4.neighbour_ids(), vec![cell_id + 1, 300, 503]);
                        }
                        (m, k) => panic!("{label}: {k:?} decoded as {m:?}"),
                    }
                }
                eprintln!("{label}: {plan:?}");
                cases += 1;
            }
        }
    }
    assert_eq!(cases, 18);
}

#[test]
fn a_message_too_long_for_the_mcs_is_an_error() {
    let mib = Mib::new(
        Bandwidth::Mhz1_4,
        PhichDuration::Normal,
        PhichResource::One,
        0,
    )
    .unwrap();
    let cfg = CellConfig {
        cell_id: 3,
        cp: CyclicPrefix::Normal,
        duplex: DuplexMode::Fdd,
        n_ports: 1,
        mib,
    };
    let neighbours: Vec<u16> = (10..26).collect();
    let mut si = SiBroadcast::new([0, 0, 1], &[0, 1], 1, 5, &neighbours);
    si.mcs = 0; // TBS at most 56 bits: SIB1 does not fit.
    let e = build_frame_with_si(&cfg, &si, 0).unwrap_err();
    assert!(e.to_string().contains("mcs"), "{e}");
    let mut tdd = cfg.clone();
    tdd.duplex = DuplexMode::Tdd;
    si.mcs = 5;
    assert!(build_frame_with_si(&tdd, &si, 0).is_err());
}

/// SIB1 of SFN 0, 2, 4, 6 goes out at redundancy versions 0, 2, 3, 1 (TS 36.321 §5.3.1); each
/// transmission decodes on its own.
#[test]
fn sib1_decodes_at_every_redundancy_version() {
    let mib = Mib::new(
        Bandwidth::Mhz3,
        PhichDuration::Normal,
        PhichResource::One,
        0,
    )
    .unwrap();
    let cfg = CellConfig {
        cell_id: 301,
        cp: CyclicPrefix::Normal,
        duplex: DuplexMode::Fdd,
        n_ports: 2,
        mib,
    };
    let si = SiBroadcast::new([2, 0, 8], &[9, 3], 1234, 0x0ABC_DEF1, &[]);
    let gains = [Complex32::new(0.6, -0.4), Complex32::new(0.5, 0.5)];
    let mut x = vec![Complex32::new(0.0, 0.0); 1234];
    let mut rvs = Vec::new();
    for sfn in 0..8u16 {
        let (grid, sent) = build_frame_with_si(&cfg, &si, sfn).unwrap();
        rvs.extend(sent.iter().map(|t| t.rv));
        let ports = modulate_frame(&grid, 15, 256, cfg.cp).unwrap();
        for i in 0..ports[0].len() {
            x.push(ports.iter().zip(&gains).map(|(p, g)| p[i] * g).sum());
        }
    }
    assert_eq!(
        rvs,
        vec![0, 2, 3, 1],
        "SIB1 only (no SIB4 without neighbours)"
    );
    let power = x.iter().map(|v| v.norm_sqr()).sum::<f32>() / x.len() as f32;
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for v in &mut x {
        *v += gaussian(&mut rng, power / 10f32.powf(SNR_DB / 10.0));
    }
    let cell = search_cell(&x, 256, &CellSearchConfig::default()).unwrap();
    let mib_rx = decode_mib(&x, 256, &cell).unwrap();
    let found = find_system_information(&x, 256, &cell, &mib_rx).unwrap();
    let got: Vec<(u8, bool)> = found
        .iter()
        .map(|(_, d)| {
            let rv = match d.dci.dci {
                cellnav_lte::control::dci::Dci::Format1A(a) => a.rv,
                _ => 9,
            };
            let sib1 = d.crc_ok
                && matches!(decode_bcch_dl_sch(&d.tb_bytes), Ok(BcchDlSchMessage::Sib1(ref s)) if *s == si.sib1);
            (rv, sib1)
        })
        .collect();
    assert_eq!(got, vec![(0, true), (2, true), (3, true), (1, true)]);
}

/// A TDD cell (the transmitter's configuration 1 frame, SIB1 announcing it): SIB1 in subframe
/// 5 and SIB4 in subframe 0 decode before the configuration is known (the PHICH hypotheses of
/// subframes 0 and 5), and with it; announced wrongly (configuration 0: twice the PHICH groups
/// of configuration 1's none in subframes 0 and 5) the PDCCH is not found.
#[test]
fn tdd_sib1_decodes_before_and_after_its_configuration_is_known() {
    use cellnav_lte::control::decode::find_system_information_in;
    use cellnav_lte::frame::UlDlConfig;
    let mib = Mib::new(
        Bandwidth::Mhz5,
        PhichDuration::Normal,
        PhichResource::One,
        0,
    )
    .unwrap();
    let cfg = CellConfig {
        cell_id: 144,
        cp: CyclicPrefix::Normal,
        duplex: DuplexMode::Tdd,
        n_ports: 2,
        mib,
    };
    let mut si = SiBroadcast::new([4, 6, 0], &[0, 0], 4391, 0x0122_6401, &[145, 146]);
    si.sib1.tdd_config = Some(cellnav_rrc::TddConfig {
        subframe_assignment: 1,
        special_subframe_patterns: 0,
    });
    si.sib1.freq_band = 38;
    let (x, fft) = received(&cfg, &si, 5);
    let cell = search_cell(&x, fft, &CellSearchConfig::default()).expect("TDD cell");
    assert_eq!((cell.cell_id, cell.duplex), (144, DuplexMode::Tdd));
    let mib_rx = decode_mib(&x, fft, &cell).expect("MIB");
    let decoded = |ul_dl: Option<UlDlConfig>| -> Vec<(usize, BcchDlSchMessage)> {
        find_system_information_in(&x, fft, &cell, &mib_rx, ul_dl, |_| true)
            .unwrap()
            .into_iter()
            .filter(|(_, d)| d.crc_ok)
            .map(|(sf, d)| (sf, decode_bcch_dl_sch(&d.tb_bytes).expect("BCCH-DL-SCH")))
            .collect()
    };
    for known in [None, Some(UlDlConfig::new(1).unwrap())] {
        let got = decoded(known);
        let subframes: Vec<usize> = got.iter().map(|(sf, _)| *sf).collect();
        assert_eq!(subframes, vec![0, 5], "{known:?}: {got:?}");
        assert!(
            matches!(&got[1].1, BcchDlSchMessage::Sib1(s) if *s == si.sib1),
            "{got:?}"
        );
        assert!(
            matches!(&got[0].1, BcchDlSchMessage::SystemInformation(m)
                if m.sib4().map(|s| s.neighbour_ids()) == Some(vec![145, 146])),
            "{got:?}"
        );
    }
    assert!(decoded(Some(UlDlConfig::new(0).unwrap())).is_empty());
}
