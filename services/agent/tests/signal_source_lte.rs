//! The signal-level source with the LTE front end (issues 5 and 6), checked against the
//! measurement-level simulator's noise-free truth of the same scenario and seed.
//!
//! - The chapter's Section 6.4.2 scenario (`scenarios/lte_ground_6_4_2.toml`, its first
//!   seconds; the DLL at 5 Hz instead of the chapter's 0.001 Hz so that the loops settle within
//!   them): both carriers (1955 MHz, 20 MHz cells; 739 MHz, 10 MHz cells) at 1.92 Msps, the
//!   receivers given the scenario's PCIs; epochs at the simulator's times; pairwise
//!   pseudorange differences within their eq. (41) budget; every pseudorange the truth minus
//!   `c T0` modulo a frame; then the mapper's BTS clocks and the car's 2-D solution with them
//!   (the common offsets cancel).
//! - Near-far (issue 6, `scenarios/lte_near_far_signal.toml`): four 1.4 MHz eNodeBs
//!   on two carriers broadcasting SIB1 and SIB4, one neighbour 6 dB below the serving cell at
//!   the navigator.
//!   The receiver is given no PCI: with SI decoding it learns the neighbours from the serving
//!   cell's SIB4 and the weak one's pseudoranges come out (within their budget); with SI
//!   decoding off only the serving cell is there.
//!
//! Run: `cargo test -p cellnav-agent --test signal_source_lte -- --nocapture`.

use std::collections::BTreeMap;

use cellnav_agent::signal_source::{LteFrontend, LteOptions, NeighbourList};
use cellnav_agent::{AgentEpoch, MeasurementSource, SignalSource};
use cellnav_proto::ids::TransmitterId;
use cellnav_sim::{Scenario, Simulator};
use nalgebra::{Matrix3, Vector3};

const SCENARIO_6_4_2: &str = include_str!("../../../scenarios/lte_ground_6_4_2.toml");
const SCENARIO_NEAR_FAR: &str = include_str!("../../../scenarios/lte_near_far_signal.toml");
/// Model error allowed on top of 4 eq. (41) sigmas of a difference (m), as in `cellnav-sim`'s
/// `signal_lte` test: the loops' residual pull-in and the synthesis's fractional-delay model.
const MODEL_MARGIN_M: f64 = 1.0;
/// A channel's pseudoranges are checked once it has tracked this long (s): the 5 Hz DLL's
/// pull-in from the acquisition's timing (`signal_lte`: settled after 1.4 s). The front end
/// holds a channel back until 7 / B_n = 1.4 s, less up to 5 ms of carry to the epoch: every
/// published pseudorange is checked.
const SETTLED_S: f64 = 1.39;

fn wrap(x: f64, p: f64) -> f64 {
    (x + p / 2.0).rem_euclid(p) - p / 2.0
}

/// One vehicle at one epoch: ENU position, `c dt_r`, wire key -> (noise-free rho, C/N0).
type VehicleAt = ([f64; 3], f64, BTreeMap<String, (f64, f64)>);

struct Truth {
    epochs: BTreeMap<i64, BTreeMap<String, VehicleAt>>,
    /// Wire key -> eNodeB ENU position.
    bts: BTreeMap<String, Vector3<f64>>,
}

fn truth(s: &Scenario, epochs: usize) -> Truth {
    let sim = Simulator::noise_free(s).expect("simulator");
    let keys: Vec<String> = sim
        .transmitters()
        .iter()
        .map(|t| TransmitterId::lte(t.carrier_hz.round() as u64, t.pci.expect("lte")).key())
        .collect();
    let bts = sim
        .transmitters()
        .iter()
        .zip(&keys)
        .map(|(t, k)| (k.clone(), Vector3::from(t.position_m)))
        .collect();
    let infos = sim.transmitters().to_vec();
    let mut out = Truth {
        epochs: BTreeMap::new(),
        bts,
    };
    for e in sim.take(epochs + 1) {
        let mut vs = BTreeMap::new();
        for v in &e.vehicles {
            let prs = v
                .pseudoranges
                .iter()
                .filter_map(|p| {
                    let i = infos.iter().position(|t| t.tx == p.tx)?;
                    Some((keys[i].clone(), (p.truth.noiseless_m(), p.cn0_db_hz)))
                })
                .collect();
            vs.insert(
                v.vehicle.clone(),
                (v.truth.position_m, v.truth.clock_bias_m, prs),
            );
        }
        out.epochs.insert(e.time.0, vs);
    }
    out
}

fn run(mut src: SignalSource, vehicle: &str, epochs: usize) -> (Vec<AgentEpoch>, f64, f64) {
    let (t0_m, p_m) = (src.code_epoch_offset_m(), src.ambiguity_period_m());
    let start = std::time::Instant::now();
    let out: Vec<AgentEpoch> = (0..epochs).map_while(|_| src.next_epoch()).collect();
    let wall = start.elapsed().as_secs_f64();
    let signal_s = epochs as f64 * src.period_ns() as f64 * 1e-9;
    eprintln!(
        "{vehicle}: {} epochs ({signal_s:.1} s of signal) in {wall:.1} s wall: {:.2}x real time",
        out.len(),
        signal_s / wall
    );
    assert!(src.failure().is_none(), "{:?}", src.failure());
    assert_eq!(out.len(), epochs);
    (out, t0_m, p_m)
}

/// Checks one vehicle's epochs against the truth: the simulator's epoch times, sigmas and
/// C/N0 in range, each settled pseudorange `rho - c T0` modulo a frame and each pairwise
/// difference within 4 sigma + margin. Returns the common offset per epoch and, per wire
/// key, the first time it appeared (s).
/// With `strict` false the budgets are measured and printed, not asserted.
fn check_vehicle(
    vehicle: &str,
    epochs: &[AgentEpoch],
    truth: &Truth,
    t0_m: f64,
    p_m: f64,
    strict: bool,
) -> (BTreeMap<i64, f64>, BTreeMap<String, f64>) {
    let times: Vec<i64> = truth.epochs.keys().copied().take(epochs.len()).collect();
    let got: Vec<i64> = epochs.iter().map(|e| e.time_ns).collect();
    assert_eq!(got, times, "{vehicle}: the simulator's epoch times");
    let start = times[0];
    let mut offsets = BTreeMap::new();
    let mut first_seen = BTreeMap::new();
    let (mut worst_ratio, mut pairs, mut worst_abs) = (0.0f64, 0usize, 0.0f64);
    let mut z2 = 0.0f64;
    let mut sigmas = Vec::new();
    for e in epochs {
        let t_s = (e.time_ns - start) as f64 * 1e-9;
        let (_, _, rho) = &truth.epochs[&e.time_ns][vehicle];
        let settled: Vec<_> = e
            .pseudoranges
            .iter()
            .filter(|m| m.lock_time_s >= SETTLED_S)
            .collect();
        let mut offs = Vec::new();
        for m in &e.pseudoranges {
            let key = m.tx.key();
            first_seen.entry(key.clone()).or_insert(t_s);
            let Some(&(r, _)) = rho.get(&key) else {
                panic!("{vehicle} at {t_s:.1} s: {key} is not a link of the simulator");
            };
            // Interference-limited links have eq. (41) sigmas of tens of metres.
            assert!(
                m.sigma_m > 0.0 && m.sigma_m < 100.0,
                "{key}: sigma {}",
                m.sigma_m
            );
            assert!(
                (25.0..80.0).contains(&m.cn0_db_hz),
                "{key}: C/N0 {}",
                m.cn0_db_hz
            );
            assert!(m.lock_time_s > 0.0 && m.lock_time_s <= t_s + 0.02);
            assert!(m.tx.site.is_some(), "{key}: site");
            if m.lock_time_s < SETTLED_S {
                continue;
            }
            sigmas.push(m.sigma_m);
            // Absolute: the truth minus c T0, modulo a frame.
            let abs = wrap(m.pseudorange_m - (r - t0_m), p_m);
            worst_abs = worst_abs.max(abs.abs() / (4.0 * m.sigma_m + MODEL_MARGIN_M));
            assert!(
                !strict || abs.abs() <= 4.0 * m.sigma_m + MODEL_MARGIN_M,
                "{vehicle} {key} at {t_s:.1} s: {abs:.2} m from rho - c T0"
            );
            offs.push(m.pseudorange_m - r);
        }
        for (i, a) in settled.iter().enumerate() {
            for b in &settled[i + 1..] {
                let err =
                    (a.pseudorange_m - b.pseudorange_m) - (rho[&a.tx.key()].0 - rho[&b.tx.key()].0);
                let budget = 4.0 * a.sigma_m.hypot(b.sigma_m) + MODEL_MARGIN_M;
                worst_ratio = worst_ratio.max(err.abs() / budget);
                z2 += (err / a.sigma_m.hypot(b.sigma_m)).powi(2);
                pairs += 1;
                assert!(
                    !strict || err.abs() <= budget,
                    "{vehicle} at {t_s:.1} s: {} - {}: {err:.2} m, budget {budget:.2} m",
                    a.tx.key(),
                    b.tx.key()
                );
            }
        }
        if !offs.is_empty() {
            offsets.insert(e.time_ns, offs.iter().sum::<f64>() / offs.len() as f64);
        }
    }
    // The budgets above bound the errors from above only: an inflated sigma passes them. The
    // RMS of each difference's error over its own sigma must also stay near 1, within 0.5-2.5
    // (as in the CLI's rx_publish test), so a sigma more than twice the real spread fails.
    // Measured: 1.00-1.08 over 211-300 differences (the interference-limited near-far run, not held to it, 2.75).
    let rms_z = (z2 / pairs.max(1) as f64).sqrt();
    eprintln!("{vehicle}: RMS of difference error / its sigma {rms_z:.2} over {pairs}");
    assert!(
        !strict || (0.5..=2.5).contains(&rms_z),
        "{vehicle}: RMS of error / sigma {rms_z:.2} over {pairs} differences"
    );
    eprintln!(
        "{vehicle}: first seen {first_seen:?}; {pairs} settled pairwise differences within \
         4 sigma + {MODEL_MARGIN_M} m (mean sigma {:.2} m), worst at {worst_ratio:.2} of the \
         budget; worst absolute at {worst_abs:.2} of its budget",
        sigmas.iter().sum::<f64>() / sigmas.len().max(1) as f64
    );
    // One common offset for the whole run: within the budgets' scale when they are asserted;
    // otherwise (interference measured, not bounded) at least no frame or sample slip (a
    // sample is 156 m at 1.92 Msps).
    let vals: Vec<f64> = offsets.values().copied().collect();
    if !vals.is_empty() {
        let spread = vals.iter().fold(f64::MIN, |a, &b| a.max(b))
            - vals.iter().fold(f64::MAX, |a, &b| a.min(b));
        eprintln!("{vehicle}: common offset spread {spread:.2} m");
        let bound = if strict { 10.0 } else { 100.0 };
        assert!(spread < bound, "{vehicle}: common offset spread {spread} m");
    }
    (offsets, first_seen)
}

/// The 6.4.2 scenario with the DLL at 5 Hz (see the module).
fn scenario_6_4_2() -> Scenario {
    let mut s = Scenario::from_toml_str(SCENARIO_6_4_2, "lte_ground_6_4_2.toml").expect("valid");
    s.receiver.lte.b_n_hz = 5.0;
    s.validate().expect("still valid");
    s
}

/// 6.4.2, 4 s: pairwise differences and absolute values within budget on both vehicles;
/// then the navigator's 2-D WNLS with the mapper's offset BTS clocks lands on the truth.
#[test]
fn lte_6_4_2_epochs_match_the_truth_and_the_offset_cancels() {
    const EPOCHS: usize = 40;
    let s = scenario_6_4_2();
    let truth = truth(&s, EPOCHS);
    let (mapper, t0_m, p_m) = run(
        SignalSource::new(&s, "mapper").expect("lte"),
        "mapper",
        EPOCHS,
    );
    let (car, ..) = run(SignalSource::new(&s, "car").expect("lte"), "car", EPOCHS);
    let (off_m, seen_m) = check_vehicle("mapper", &mapper, &truth, t0_m, p_m, true);
    let (off_n, seen_n) = check_vehicle("car", &car, &truth, t0_m, p_m, true);
    // All six eNodeBs on each vehicle within 3.5 s (acquisition of the strongest cell per
    // carrier on the first frames, the others by identity 1 s later, then the 1.4 s of DLL
    // warm-up the front end holds them back). Every resource element of every cell carries
    // energy and the eNodeBs are synchronised, so every cell's SSS falls on the others': the
    // receiver cancels the sync symbols of the cells it tracks (`cellnav_lte::sync_cancel`;
    // without it the receiver estimated 27-43 dB-Hz for links of 51-66 dB-Hz and missed
    // enb489, which shares its PSS root with enb216 and arrives within 3 us of it).
    let keys = keys_by_pci(&s);
    for (vehicle, seen) in [("mapper", &seen_m), ("car", &seen_n)] {
        let early: Vec<&String> = seen
            .iter()
            .filter(|(_, t)| **t <= 3.5)
            .map(|(k, _)| k)
            .collect();
        let missing: Vec<&String> = keys.values().filter(|k| !seen.contains_key(*k)).collect();
        eprintln!("{vehicle}: not tracked {missing:?}");
        assert!(
            missing.is_empty() && early.len() == keys.len(),
            "{vehicle}: {seen:?}"
        );
    }
    // The mapper's view of the BTS clocks (its state known: the truth), then the car's 2-D
    // WNLS (Gauss-Newton, known height) with them.
    let (mut solved, mut worst_m, mut worst_budget) = (0, 0.0f64, 0.0f64);
    for (m, n) in mapper.iter().zip(&car) {
        let t = m.time_ns;
        let (rm, bm, _) = &truth.epochs[&t]["mapper"];
        let (rn, bn, _) = &truth.epochs[&t]["car"];
        let rm = Vector3::from(*rm);
        let mut rows = Vec::new();
        for p in n.pseudoranges.iter().filter(|p| p.lock_time_s >= SETTLED_S) {
            let key = p.tx.key();
            let Some(q) = m
                .pseudoranges
                .iter()
                .find(|q| q.tx.key() == key && q.lock_time_s >= SETTLED_S)
            else {
                continue;
            };
            let s_pos = truth.bts[&key];
            let clock = (rm - s_pos).norm() + bm - q.pseudorange_m; // c dt_s - O_mapper
            let var = p.sigma_m.powi(2) + q.sigma_m.powi(2);
            rows.push((s_pos, p.pseudorange_m + clock, var));
        }
        if rows.len() < 4 {
            continue;
        }
        let mut x = Vector3::new(0.0, 0.0, 0.0);
        let mut cov = Matrix3::zeros();
        for _ in 0..10 {
            let (mut a, mut b) = (Matrix3::zeros(), Vector3::zeros());
            for (s_pos, z, var) in &rows {
                let r = Vector3::new(x[0], x[1], rn[2]);
                let d = (r - s_pos).norm();
                let h = Vector3::new((r.x - s_pos.x) / d, (r.y - s_pos.y) / d, 1.0);
                let res = z - (d + x[2]);
                a += h * h.transpose() / *var;
                b += h * res / *var;
            }
            cov = a.try_inverse().expect("geometry");
            x += cov * b;
        }
        let err = ((x[0] - rn[0]).powi(2) + (x[1] - rn[1]).powi(2)).sqrt();
        let budget = 4.0 * (cov[(0, 0)] + cov[(1, 1)]).sqrt() + 2.0 * MODEL_MARGIN_M;
        assert!(
            err <= budget,
            "{t}: 2-D error {err:.2} m, budget {budget:.2} m"
        );
        let want_clock = bn + off_n[&t] - off_m[&t];
        assert!(
            (x[2] - want_clock).abs() <= budget,
            "{t}: clock {} vs {want_clock}",
            x[2]
        );
        worst_m = worst_m.max(err);
        worst_budget = worst_budget.max(budget);
        solved += 1;
    }
    eprintln!(
        "car with the mapper's offset eNodeB clocks: {solved} 2-D fixes, worst error \
         {worst_m:.2} m (budget up to {worst_budget:.2} m)"
    );
    assert!(solved >= 10, "{solved} epochs solved");
}

/// A scenario's eNodeBs: PCI -> wire key.
fn keys_by_pci(s: &Scenario) -> BTreeMap<u16, String> {
    s.bts
        .iter()
        .filter_map(|b| {
            let pci = b.pci?;
            Some((
                pci,
                TransmitterId::lte(b.carrier_hz.round() as u64, pci).key(),
            ))
        })
        .collect()
}

/// The serving (strongest) eNodeB and the weak neighbour on 1955 MHz of the near-far scenario.
const SERVING_PCI: u16 = 101;
const WEAK_PCI: u16 = 19;

/// Issue 6: the weak neighbour, found only through the serving cell's SIB4, is tracked and
/// ranged within the first test's budgets, as is every other eNodeB (the sync symbols of the
/// tracked cells cancelled); without SI decoding it is absent, and the serving cells' accuracy
/// is only measured (their untracked neighbours are not cancelled: measured 17 m of spread in
/// the common offset, 1.7 budgets).
#[test]
fn near_far_neighbour_comes_from_sib4() {
    const EPOCHS: usize = 50;
    let s = Scenario::from_toml_str(SCENARIO_NEAR_FAR, "lte_near_far_signal.toml").expect("valid");
    let keys = keys_by_pci(&s);
    let truth = truth(&s, EPOCHS);
    let first = truth.epochs.values().next().expect("epoch");
    let (_, _, links) = &first["navigator"];
    let (serving_cn0, weak_cn0) = (links[&keys[&SERVING_PCI]].1, links[&keys[&WEAK_PCI]].1);
    let strongest = links
        .iter()
        .max_by(|a, b| a.1.1.total_cmp(&b.1.1))
        .map(|(k, _)| k.clone());
    eprintln!(
        "navigator: serving C/N0 {serving_cn0:.1} dB-Hz, weak neighbour {weak_cn0:.1} dB-Hz \
         ({:.1} dB below); all {links:?}",
        serving_cn0 - weak_cn0
    );
    assert_eq!(strongest.as_ref(), Some(&keys[&SERVING_PCI]));
    assert!(serving_cn0 - weak_cn0 >= 5.5, "the neighbour is not weak");

    // With SIB1/SIB4 decoding (the default) and no PCI given: every eNodeB, the weak one
    // included, within budget.
    let src = SignalSource::new(&s, "navigator").expect("lte");
    let (nav, t0_m, p_m) = run(src, "navigator", EPOCHS);
    let (_, seen) = check_vehicle("navigator", &nav, &truth, t0_m, p_m, true);
    // Every eNodeB: the serving cell, the weak neighbour, and both cells of 739 MHz.
    for pci in [SERVING_PCI, WEAK_PCI, 330, 152] {
        let key = &keys[&pci];
        assert!(seen.contains_key(key), "{key} never published: {seen:?}");
    }
    let weak_settled = nav
        .iter()
        .flat_map(|e| &e.pseudoranges)
        .filter(|m| m.tx.key() == keys[&WEAK_PCI] && m.lock_time_s >= SETTLED_S)
        .count();
    eprintln!(
        "weak neighbour: first published at {:.1} s, {weak_settled} settled epochs",
        seen[&keys[&WEAK_PCI]]
    );
    assert!(
        weak_settled >= 10,
        "{weak_settled} settled weak-neighbour epochs"
    );
    // Each carrier's serving cell's global identity (its SIB1: PLMN 001-01, cellIdentity =
    // PCI in the synthesis) on its measurements once decoded; neighbours have none (only the
    // first cell's SI is decoded).
    let ids: std::collections::BTreeSet<(String, Option<String>)> = nav
        .iter()
        .flat_map(|e| &e.pseudoranges)
        .map(|m| (m.tx.key(), m.tx.global_id.clone()))
        .collect();
    eprintln!("global identities: {ids:?}");
    let expected = format!("ecgi:001-01-{SERVING_PCI}");
    assert!(
        ids.contains(&(keys[&SERVING_PCI].clone(), Some(expected))),
        "{ids:?}"
    );
    for (key, id) in &ids {
        if let Some(id) = id {
            let pci = key.rsplit("-pci").next().expect("pci");
            assert_eq!(*id, format!("ecgi:001-01-{pci}"), "{key}");
        }
    }
    assert!(
        !ids.iter()
            .any(|(k, g)| g.is_some() && *k == keys[&WEAK_PCI]),
        "{ids:?}"
    );

    // SI decoding off, no PCI given: the blind search's serving cell only.
    let options = LteOptions {
        decode_si: false,
        neighbours: NeighbourList::None,
        ..LteOptions::default()
    };
    let fe = LteFrontend::with_options(&s, "navigator", &options).expect("front end");
    let src = SignalSource::with_frontend(&s, "navigator", Box::new(fe)).expect("source");
    let (plain, ..) = run(src, "navigator (SI off)", EPOCHS);
    // (The truth is keyed by the vehicle's identifier, not the run's label.)
    let (_, seen_plain) = check_vehicle("navigator", &plain, &truth, t0_m, p_m, false);
    // Each carrier's receiver has its blind search's strongest cell only.
    let plain_keys: Vec<String> = seen_plain.keys().cloned().collect();
    assert!(
        plain_keys.contains(&keys[&SERVING_PCI]) && !plain_keys.contains(&keys[&WEAK_PCI]),
        "without SI: {plain_keys:?}"
    );
    assert!(
        !plain_keys.contains(&keys[&152]),
        "without SI, 739 MHz: {plain_keys:?}"
    );
}

/// A vehicle the scenario does not have is refused with an error naming it.
#[test]
fn an_unknown_vehicle_is_refused_by_name() {
    let s = scenario_6_4_2();
    let e = SignalSource::new(&s, "bus").expect_err("no such vehicle");
    assert!(format!("{e:#}").contains("bus"), "{e:#}");
}
