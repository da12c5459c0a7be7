//! Transmit -> receive round trips of the control and shared channels on synthetic subframes:
//! CRS of every port, PCFICH, PHICH REGs left empty, an SI-RNTI PDCCH (DCI 1A or 1C) and a
//! PDSCH, through per-port frequency-selective channels and white Gaussian noise.

use cellnav_lte::control::dci::{Dci, Dci1A, Dci1C, DciFormat, dci_bits, dci_encode, pack};
use cellnav_lte::control::decode::{
    bits_to_bytes, decode_si_control, decode_system_information, demodulate_subframe, find_dci,
    si_schedule,
};
use cellnav_lte::control::equalizer::estimate_subframe_channel;
use cellnav_lte::control::modulation::Modulation;
use cellnav_lte::control::pcfich::{decode_pcfich, map_pcfich};
use cellnav_lte::control::pdcch::{PdcchLayout, PdcchTx, map_pdcch};
use cellnav_lte::control::pdsch::{
    SlotPrbs, localized, map_pdsch, pdsch_elements, pdsch_soft_bits,
};
use cellnav_lte::control::{ControlConfig, FrameStructure, SI_RNTI, SubframeGrid, control_symbols};
use cellnav_lte::crs::crs_elements;
use cellnav_lte::dlsch::{DlschConfig, encode_transport_block};
use cellnav_lte::frame::DuplexMode;
use cellnav_lte::mib::{PhichDuration, PhichResource};
use cellnav_lte::ofdm::{CyclicPrefix, Ofdm};
use num_complex::Complex32;
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

/// Raw (uncoded) 16QAM bit-error bound at about 20 dB SNR with estimated channels: one error in
/// 100 (theory gives about 1e-4 with a perfect channel; a broken chain gives 0.5).
const MAX_RAW_BER_INV: usize = 100;

const ZERO: Complex32 = Complex32::new(0.0, 0.0);

struct Noise(ChaCha8Rng);

impl Noise {
    fn uniform(&mut self) -> f32 {
        (self.0.next_u32() as f32 + 0.5) / 4_294_967_296.0
    }
    /// Complex Gaussian of variance `var` (Box-Muller).
    fn gaussian(&mut self, var: f32) -> Complex32 {
        let (u, v) = (self.uniform(), self.uniform());
        let r = (-var * u.ln()).sqrt();
        Complex32::from_polar(r, 2.0 * std::f32::consts::PI * v)
    }
    fn bits(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| (self.0.next_u32() & 1) as u8).collect()
    }
}

fn config(cell_id: u16, n_rb: usize, n_ports: usize) -> ControlConfig {
    ControlConfig {
        cell_id,
        n_rb,
        n_ports,
        cp: CyclicPrefix::Normal,
        phich_duration: PhichDuration::Normal,
        phich_resource: PhichResource::One,
        frame: FrameStructure::Fdd,
    }
}

/// Per-port grids with the CRS of every port of subframe `sf`.
fn crs_grids(cfg: &ControlConfig, sf: usize) -> Vec<SubframeGrid> {
    let n_symb = cfg.cp.symbols_per_slot();
    (0..cfg.n_ports)
        .map(|p| {
            let mut g = vec![vec![ZERO; 12 * cfg.n_rb]; 2 * n_symb];
            for s in 0..2 {
                for l in 0..n_symb {
                    for e in crs_elements(p, 2 * sf + s, l, cfg.cell_id, cfg.n_rb, cfg.cp).unwrap()
                    {
                        g[s * n_symb + l][e.k] = e.value;
                    }
                }
            }
            g
        })
        .collect()
}

/// Port `p` through `a_p e^{-j 2 pi k tau_p / N}` (a delay of a few samples at FFT size 2048),
/// summed, plus noise of variance `noise_var` per element.
fn channel(grids: &[SubframeGrid], noise: &mut Noise, noise_var: f32) -> SubframeGrid {
    let taps = [
        (Complex32::new(0.8, 0.3), 3.0f32),
        (Complex32::new(-0.4, 0.6), 5.0),
        (Complex32::new(0.5, -0.5), 2.0),
        (Complex32::new(0.2, 0.7), 7.0),
    ];
    let (n_sym, n_sc) = (grids[0].len(), grids[0][0].len());
    (0..n_sym)
        .map(|s| {
            (0..n_sc)
                .map(|k| {
                    let mut v = noise.gaussian(noise_var);
                    for (p, g) in grids.iter().enumerate() {
                        let (a, tau) = taps[p];
                        let ph = -2.0 * std::f32::consts::PI * k as f32 * tau / 2048.0;
                        v += a * Complex32::from_polar(1.0, ph) * g[s][k];
                    }
                    v
                })
                .collect()
        })
        .collect()
}

struct Sent {
    grid: SubframeGrid,
    pdsch_bits: Vec<u8>,
    prbs: SlotPrbs,
}

#[allow(clippy::too_many_arguments)]
fn transmit(
    cfg: &ControlConfig,
    cfi: u8,
    sf: usize,
    dci: &Dci,
    rnti: u16,
    level: usize,
    prbs: Vec<usize>,
    m: Modulation,
    noise: &mut Noise,
    noise_var: f32,
) -> Sent {
    let mut grids = crs_grids(cfg, sf);
    map_pcfich(&mut grids, cfg, cfi, sf).unwrap();
    let layout = PdcchLayout::new(cfg, control_symbols(cfi, cfg.n_rb).unwrap(), sf).unwrap();
    let bits = dci_encode(
        &pack(dci, cfg.n_rb, cfg.frame.duplex()).unwrap(),
        rnti,
        72 * level,
    )
    .unwrap();
    let first_cce = if layout.n_cce >= 2 * level { level } else { 0 };
    map_pdcch(&mut grids, cfg, &layout, sf, &[PdcchTx { first_cce, bits }]).unwrap();
    let prbs = localized(&prbs);
    let g = pdsch_elements(cfg, cfi, sf, &prbs).unwrap().len() * m.bits_per_symbol();
    let pdsch_bits = noise.bits(g);
    map_pdsch(&mut grids, cfg, cfi, sf, &prbs, SI_RNTI, &pdsch_bits, m).unwrap();
    Sent {
        grid: channel(&grids, noise, noise_var),
        pdsch_bits,
        prbs,
    }
}

#[test]
fn cfi_dci_and_pdsch_round_trip_for_every_port_count_bandwidth_and_cfi() {
    let mut noise = Noise(ChaCha8Rng::seed_from_u64(7));
    let mut cases = 0;
    for n_ports in [1usize, 2, 4] {
        for (n_rb, cell_id) in [(6usize, 1u16), (25, 77), (50, 150)] {
            for cfi in 1..=3u8 {
                let cfg = config(cell_id, n_rb, n_ports);
                let sf = (cfi as usize * 3 + n_ports) % 10;
                let n_cce = PdcchLayout::new(&cfg, control_symbols(cfi, n_rb).unwrap(), sf)
                    .unwrap()
                    .n_cce;
                let level = if n_cce >= 8 { 8 } else { 4 };
                if n_cce < 4 {
                    continue;
                }
                // 1A with a localized allocation, or 1C (parsing only: the PDSCH here uses
                // the 1A allocation of the first two PRBs).
                let dci = if cfi == 2 {
                    Dci::Format1C(Dci1C {
                        gap2: n_rb >= 50,
                        riv: 3,
                        tbs_index: 4,
                    })
                } else {
                    Dci::Format1A(Dci1A {
                        distributed: false,
                        riv: 11,
                        mcs: 2,
                        harq: 0,
                        ndi: false,
                        rv: 1,
                        tpc: 1,
                        dai: 0,
                    })
                };
                // SNR 20 dB per element: signal power about |a|^2 per port.
                let s = transmit(
                    &cfg,
                    cfi,
                    sf,
                    &dci,
                    SI_RNTI,
                    level,
                    vec![0, 1],
                    Modulation::Qam16,
                    &mut noise,
                    0.01,
                );
                let (ctl, ch) = decode_si_control(&s.grid, &cfg, sf).unwrap();
                assert_eq!(ctl.pcfich.cfi, cfi, "ports {n_ports} n_rb {n_rb}");
                assert!(ctl.pcfich.correlation > 0.8, "{:?}", ctl.pcfich);
                assert_eq!(ctl.dci.dci, dci, "ports {n_ports} n_rb {n_rb} cfi {cfi}");
                let soft = pdsch_soft_bits(
                    &s.grid,
                    &ch,
                    &cfg,
                    cfi,
                    sf,
                    &s.prbs,
                    SI_RNTI,
                    Modulation::Qam16,
                )
                .unwrap();
                let errors = soft
                    .iter()
                    .zip(&s.pdsch_bits)
                    .filter(|(v, b)| (**v < 0.0) != (**b == 1))
                    .count();
                assert!(
                    errors * MAX_RAW_BER_INV <= soft.len(),
                    "ports {n_ports} n_rb {n_rb} cfi {cfi}: {errors} of {}",
                    soft.len()
                );
                cases += 1;
            }
        }
    }
    // Fewer than 4 CCEs, hence no common search space candidate: CFI 1 on 6 RB (2 CCEs) and
    // on 25 RB (3 CCEs: 50 REGs less 4 PCFICH and 12 PHICH), and CFI 2 on 6 RB with 4 ports.
    assert_eq!(cases, 20);
}

#[test]
fn every_modulation_at_high_snr_is_error_free() {
    let mut noise = Noise(ChaCha8Rng::seed_from_u64(11));
    for n_ports in [1usize, 2, 4] {
        let cfg = config(150, 25, n_ports);
        let dci = Dci::Format1A(Dci1A {
            distributed: false,
            riv: 30,
            mcs: 5,
            harq: 0,
            ndi: false,
            rv: 0,
            tpc: 0,
            dai: 0,
        });
        for m in [Modulation::Qpsk, Modulation::Qam16, Modulation::Qam64] {
            let s = transmit(
                &cfg,
                2,
                0,
                &dci,
                SI_RNTI,
                4,
                (3..10).collect(),
                m,
                &mut noise,
                1e-4,
            );
            let ch = estimate_subframe_channel(&s.grid, &cfg, 0).unwrap();
            let soft = pdsch_soft_bits(&s.grid, &ch, &cfg, 2, 0, &s.prbs, SI_RNTI, m).unwrap();
            let hard: Vec<u8> = soft.iter().map(|&v| u8::from(v < 0.0)).collect();
            assert_eq!(hard, s.pdsch_bits, "ports {n_ports} {m:?}");
        }
    }
}

#[test]
fn wrong_rnti_fails_the_crc_and_noise_alone_finds_nothing() {
    let mut noise = Noise(ChaCha8Rng::seed_from_u64(3));
    let cfg = config(150, 50, 2);
    let dci = Dci::Format1A(Dci1A {
        distributed: false,
        riv: 100,
        mcs: 3,
        harq: 0,
        ndi: false,
        rv: 0,
        tpc: 0,
        dai: 0,
    });
    let s = transmit(
        &cfg,
        2,
        5,
        &dci,
        0x1234,
        8,
        vec![10],
        Modulation::Qpsk,
        &mut noise,
        0.001,
    );
    let ch = estimate_subframe_channel(&s.grid, &cfg, 5).unwrap();
    assert_eq!(decode_pcfich(&s.grid, &ch, &cfg, 5).unwrap().cfi, 2);
    assert!(
        find_dci(&s.grid, &ch, &cfg, 2, 5, SI_RNTI)
            .unwrap()
            .is_none()
    );
    assert!(
        find_dci(&s.grid, &ch, &cfg, 2, 5, 0x1234)
            .unwrap()
            .is_some()
    );
    // The same PDCCH decoded as the wrong subframe descrambles to noise.
    assert!(
        find_dci(&s.grid, &ch, &cfg, 2, 6, 0x1234)
            .unwrap()
            .is_none()
    );
    assert!(matches!(
        decode_si_control(&s.grid, &cfg, 5),
        Err(cellnav_lte::LteError::DciNotFound { .. })
    ));
}

#[test]
fn bad_inputs_are_errors() {
    let cfg = config(1, 6, 1);
    let grid = vec![vec![ZERO; 72]; 14];
    assert!(decode_si_control(&grid[..13], &cfg, 0).is_err());
    assert!(decode_si_control(&grid, &cfg, 10).is_err());
    assert!(decode_si_control(&grid, &config(1, 6, 3), 0).is_err());
    assert!(decode_si_control(&grid, &config(504, 6, 1), 0).is_err());
    let short = vec![vec![ZERO; 71]; 14];
    assert!(decode_si_control(&short, &cfg, 0).is_err());
    let mut grids = crs_grids(&cfg, 0);
    assert!(map_pcfich(&mut grids, &cfg, 4, 0).is_err());
    let layout = PdcchLayout::new(&cfg, 4, 0).unwrap();
    let bad = PdcchTx {
        first_cce: 4,
        bits: vec![0; 288],
    };
    assert!(map_pdcch(&mut grids, &cfg, &layout, 0, &[bad]).is_err());
    assert!(
        map_pdsch(
            &mut grids,
            &cfg,
            3,
            0,
            &localized(&[0]),
            SI_RNTI,
            &[0; 5],
            Modulation::Qpsk
        )
        .is_err()
    );
    assert!(dci_bits(DciFormat::Format1C, 111, DuplexMode::Fdd).is_err());
    assert!(demodulate_subframe(&[ZERO; 100], 0, 128, 6, CyclicPrefix::Normal, 0).is_err());
}

#[test]
fn time_domain_subframe_through_ofdm() {
    // A subframe OFDM-modulated at 1.92 Msps, placed 300 samples into a buffer, demodulated
    // with the quarter-CP window advance.
    let mut noise = Noise(ChaCha8Rng::seed_from_u64(5));
    let cfg = config(1, 6, 1);
    let dci = Dci::Format1A(Dci1A {
        distributed: false,
        riv: 11,
        mcs: 2,
        harq: 0,
        ndi: false,
        rv: 0,
        tpc: 0,
        dai: 0,
    });
    let mut grids = crs_grids(&cfg, 5);
    map_pcfich(&mut grids, &cfg, 3, 5).unwrap();
    let layout = PdcchLayout::new(&cfg, 4, 0).unwrap();
    let bits = dci_encode(&pack(&dci, 6, DuplexMode::Fdd).unwrap(), SI_RNTI, 288).unwrap();
    map_pdcch(
        &mut grids,
        &cfg,
        &layout,
        5,
        &[PdcchTx { first_cce: 0, bits }],
    )
    .unwrap();
    let ofdm = Ofdm::new(128, 6, CyclicPrefix::Normal).unwrap();
    let mut x = vec![ZERO; 300 + 5 * 1920];
    for slot in 0..2 {
        let t = ofdm
            .modulate_slot(&grids[0][slot * 7..slot * 7 + 7])
            .unwrap();
        x.extend(t);
    }
    x.extend(vec![ZERO; 200]);
    for v in &mut x {
        *v += noise.gaussian(1e-4);
    }
    let grid = demodulate_subframe(&x, 300, 128, 6, CyclicPrefix::Normal, 5).unwrap();
    let (ctl, _) = decode_si_control(&grid, &cfg, 5).unwrap();
    assert_eq!(ctl.pcfich.cfi, 3);
    assert_eq!(ctl.dci.dci, dci);
}

/// The DCIs of the transport block round trip: 1A localized (4 PRBs from PRB 1, I_MCS 4,
/// N_PRB^1A = 3, RV 2), 1A distributed (gap 2 on 50 RB via the NDI bit), 1C (gap 2 on 50 RB).
fn si_dcis(n_rb: usize) -> Vec<(Dci, u8)> {
    use cellnav_lte::control::allocation::riv_encode;
    let n1c = if n_rb == 50 {
        9
    } else {
        cellnav_lte::control::allocation::n_vrb_distributed(n_rb, false).unwrap() / 2
    };
    let a1 = |distributed: bool| Dci1A {
        distributed,
        riv: riv_encode(1, 4, n_rb).unwrap(),
        mcs: 4,
        harq: 0,
        ndi: n_rb >= 50,
        rv: 2,
        tpc: 1,
        dai: 0,
    };
    vec![
        (Dci::Format1A(a1(false)), 2),
        (Dci::Format1A(a1(true)), 2),
        // 1C: 2 N_step-blocks from the second, TBS index 3 (120 bits), sent with RV 3.
        (
            Dci::Format1C(Dci1C {
                gap2: n_rb >= 50,
                riv: riv_encode(1, 2, n1c).unwrap(),
                tbs_index: 3,
            }),
            3,
        ),
    ]
}

#[test]
fn system_information_transport_block_round_trip() {
    let mut noise = Noise(ChaCha8Rng::seed_from_u64(21));
    for (n_ports, n_rb, cell_id, cfi) in
        [(1usize, 6usize, 1u16, 3u8), (2, 25, 77, 2), (4, 50, 150, 3)]
    {
        let cfg = config(cell_id, n_rb, n_ports);
        let sf = 5;
        for (dci, rv) in si_dcis(n_rb) {
            let sched = si_schedule(&dci, n_rb).unwrap();
            if let Dci::Format1A(d) = dci {
                assert_eq!(
                    (
                        sched.allocation.start,
                        sched.allocation.length,
                        sched.tbs_bits
                    ),
                    (1, 4, 208)
                );
                assert_eq!(sched.prbs[0] == sched.prbs[1], !d.distributed);
            } else {
                assert_eq!(sched.tbs_bits, 120);
            }
            let g = pdsch_elements(&cfg, cfi, sf, &sched.prbs).unwrap().len() * 2;
            let tb = noise.bits(sched.tbs_bits);
            let dl = DlschConfig {
                tbs_bits: sched.tbs_bits,
                g_bits: g,
                qm: 2,
                n_layers: n_ports.min(2),
                rv,
                n_soft_bits: None,
            };
            let coded = encode_transport_block(&tb, &dl).unwrap();
            let mut grids = crs_grids(&cfg, sf);
            map_pcfich(&mut grids, &cfg, cfi, sf).unwrap();
            let layout = PdcchLayout::new(&cfg, control_symbols(cfi, n_rb).unwrap(), sf).unwrap();
            let bits =
                dci_encode(&pack(&dci, n_rb, DuplexMode::Fdd).unwrap(), SI_RNTI, 288).unwrap();
            map_pdcch(
                &mut grids,
                &cfg,
                &layout,
                sf,
                &[PdcchTx { first_cce: 0, bits }],
            )
            .unwrap();
            map_pdsch(
                &mut grids,
                &cfg,
                cfi,
                sf,
                &sched.prbs,
                SI_RNTI,
                &coded,
                Modulation::Qpsk,
            )
            .unwrap();
            // About 5 dB SNR per element: the raw QPSK bits are far from clean, the code cleans
            // them.
            let grid = channel(&grids, &mut noise, 0.3);
            let si = decode_system_information(&grid, &cfg, sf).unwrap();
            assert_eq!((si.cfi, si.dci.dci), (cfi, dci));
            assert!(si.crc_ok, "ports {n_ports} n_rb {n_rb} {dci:?}");
            assert_eq!(si.tb_bytes, bits_to_bytes(&tb));
            // Decoded as the wrong subframe number the PCFICH/PDCCH scrambling no longer
            // matches: no DCI.
            assert!(decode_system_information(&grid, &cfg, 4).is_err());
            // Drowned in noise the transport block CRC fails (or the DCI is not found).
            let bad = channel(&grids, &mut noise, 30.0);
            assert!(decode_system_information(&bad, &cfg, sf).map_or(true, |d| !d.crc_ok));
        }
    }
}

#[test]
fn extended_cp_and_extended_phich_duration() {
    let mut noise = Noise(ChaCha8Rng::seed_from_u64(9));
    for (n_ports, n_rb, cfi, duration) in [
        (1usize, 6usize, 3u8, PhichDuration::Extended),
        (2, 25, 3, PhichDuration::Extended),
        (4, 50, 2, PhichDuration::Normal),
    ] {
        let cfg = ControlConfig {
            cp: CyclicPrefix::Extended,
            phich_duration: duration,
            ..config(150, n_rb, n_ports)
        };
        let riv = cellnav_lte::control::allocation::riv_encode(0, 3, n_rb).unwrap();
        let dci = Dci::Format1A(Dci1A {
            distributed: false,
            riv,
            mcs: 1,
            harq: 0,
            ndi: false,
            rv: 0,
            tpc: 0,
            dai: 0,
        });
        let s = transmit(
            &cfg,
            cfi,
            6,
            &dci,
            SI_RNTI,
            4,
            vec![0, 1, 2],
            Modulation::Qpsk,
            &mut noise,
            0.01,
        );
        let (ctl, ch) = decode_si_control(&s.grid, &cfg, 6).unwrap();
        assert_eq!(
            (ctl.pcfich.cfi, ctl.dci.dci),
            (cfi, dci),
            "ports {n_ports} n_rb {n_rb}"
        );
        let soft = pdsch_soft_bits(
            &s.grid,
            &ch,
            &cfg,
            cfi,
            6,
            &s.prbs,
            SI_RNTI,
            Modulation::Qpsk,
        )
        .unwrap();
        let hard: Vec<u8> = soft.iter().map(|&v| u8::from(v < 0.0)).collect();
        assert_eq!(hard, s.pdsch_bits, "ports {n_ports} n_rb {n_rb}");
    }
}
