//! The signal-level source on the first seconds of the chapter's Section 5.4.2 scenario
//! (`scenarios/cdma_ground_5_4_2.toml`): baseband synthesis, the cdma2000 receiver, agent
//! epochs. Checked against the measurement-level simulator's noise-free truth of the same
//! scenario and seed:
//! - epochs at the scenario's 10 Hz, the simulator's times, with the GNSS fixes it has;
//! - every BTS in every epoch once acquired, identified and warmed up;
//! - pseudorange differences between BTSs within the receiver's eq. (17) sigmas of the true
//!   differences; each pseudorange is the truth minus `c T0` modulo the code period;
//! - the common offset cancels: BTS clocks from the mapper's pseudoranges and its known state,
//!   then a 2-D solution of the navigator's pseudoranges with them, lands on the true position
//!   with its clock estimate carrying `O_nav - O_mapper`.
//!
//! Run: `cargo test -p cellnav-agent --test signal_source -- --nocapture`.

use std::collections::BTreeMap;

use cellnav_agent::{AgentEpoch, MeasurementSource, SignalSource};
use cellnav_proto::ids::TransmitterId;
use cellnav_sim::{Scenario, Simulator};
use nalgebra::{Matrix3, Vector3};

const SCENARIO: &str = include_str!("../../../scenarios/cdma_ground_5_4_2.toml");
/// Epochs run (5 s at 10 Hz).
const EPOCHS: usize = 50;
/// By this time every BTS is tracked: acquisition on the first period, a Sync Channel
/// Message within about 0.5 s, then the DLL warm-up of five time constants
/// `5 / (4 B_DLL) = 2.5 s` at the scenario's `B_DLL = 0.5 Hz`.
const ALL_BTS_BY_S: f64 = 3.5;
/// Model error allowed on top of 4 eq. (17) sigmas (m), as in `cellnav-sim`'s
/// `signal_cdma` test: the DLL's residual pull-in and the pulse-table quantisation, plus the
/// Doppler carry to the epoch time (below 1 cm).
const MODEL_MARGIN_M: f64 = 1.0;

fn wrap(x: f64, p: f64) -> f64 {
    (x + p / 2.0).rem_euclid(p) - p / 2.0
}

/// One vehicle at one epoch: ENU position, `c dt_r`, wire key -> noise-free rho.
type VehicleAt = ([f64; 3], f64, BTreeMap<String, f64>);

struct Truth {
    /// Per epoch time: vehicle id -> its truth.
    epochs: BTreeMap<i64, BTreeMap<String, VehicleAt>>,
    /// Wire key -> BTS ENU position.
    bts: BTreeMap<String, Vector3<f64>>,
}

fn truth(s: &Scenario) -> Truth {
    let sim = Simulator::noise_free(s).expect("simulator");
    let keys: Vec<String> = sim
        .transmitters()
        .iter()
        .map(|t| TransmitterId::cdma(t.carrier_hz.round() as u64, t.pn_offset.expect("cdma")).key())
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
    for e in sim.take(EPOCHS + 1) {
        let mut vs = BTreeMap::new();
        for v in &e.vehicles {
            let prs = v
                .pseudoranges
                .iter()
                .filter_map(|p| {
                    let i = infos.iter().position(|t| t.tx == p.tx)?;
                    Some((keys[i].clone(), p.truth.noiseless_m()))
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

fn run(s: &Scenario, vehicle: &str) -> (Vec<AgentEpoch>, f64, f64) {
    let mut src = SignalSource::cdma(s, vehicle).expect("signal source");
    assert_eq!(src.period_ns(), 100_000_000, "10 Hz");
    let (t0_m, p_m) = (src.code_epoch_offset_m(), src.ambiguity_period_m());
    let start = std::time::Instant::now();
    let epochs: Vec<AgentEpoch> = (0..EPOCHS).map_while(|_| src.next_epoch()).collect();
    let wall = start.elapsed().as_secs_f64();
    eprintln!(
        "{vehicle}: {} epochs ({:.1} s of signal) in {wall:.1} s wall: {:.2}x real time",
        epochs.len(),
        EPOCHS as f64 * 0.1,
        EPOCHS as f64 * 0.1 / wall
    );
    assert!(src.failure().is_none(), "{:?}", src.failure());
    assert_eq!(epochs.len(), EPOCHS);
    (epochs, t0_m, p_m)
}

/// Checks one vehicle's epochs against the truth; returns its common offset per epoch time.
fn check_vehicle(
    vehicle: &str,
    epochs: &[AgentEpoch],
    truth: &Truth,
    t0_m: f64,
    p_m: f64,
) -> BTreeMap<i64, f64> {
    let times: Vec<i64> = truth.epochs.keys().copied().take(EPOCHS).collect();
    let got: Vec<i64> = epochs.iter().map(|e| e.time_ns).collect();
    assert_eq!(got, times, "{vehicle}: the simulator's epoch times");
    let start = times[0];
    let mut offsets = BTreeMap::new();
    let (mut worst_ratio, mut pairs) = (0.0f64, 0usize);
    let mut z2 = 0.0f64;
    for e in epochs {
        let t_s = (e.time_ns - start) as f64 * 1e-9;
        let (_, _, rho) = &truth.epochs[&e.time_ns][vehicle];
        if t_s >= ALL_BTS_BY_S {
            assert_eq!(
                e.pseudoranges.len(),
                rho.len(),
                "{vehicle} at {t_s:.1} s: {:?}",
                e.pseudoranges
                    .iter()
                    .map(|m| m.tx.key())
                    .collect::<Vec<_>>()
            );
        }
        let mut offs = Vec::new();
        for m in &e.pseudoranges {
            let key = m.tx.key();
            let r = rho[&key];
            assert!(
                m.sigma_m > 0.0 && m.sigma_m < 10.0,
                "{key}: sigma {}",
                m.sigma_m
            );
            assert!(
                (40.0..70.0).contains(&m.cn0_db_hz),
                "{key}: C/N0 {}",
                m.cn0_db_hz
            );
            assert!(m.lock_time_s > 0.0 && m.lock_time_s <= t_s + 0.03);
            assert!(m.tx.site.is_some(), "{key}: site");
            // Absolute: the truth minus c T0, modulo the code period.
            let abs = wrap(m.pseudorange_m - (r - t0_m), p_m);
            assert!(
                abs.abs() <= 4.0 * m.sigma_m + MODEL_MARGIN_M,
                "{vehicle} {key} at {t_s:.1} s: {abs:.2} m from rho - c T0"
            );
            offs.push(m.pseudorange_m - r);
        }
        for (i, a) in e.pseudoranges.iter().enumerate() {
            for b in &e.pseudoranges[i + 1..] {
                let err =
                    (a.pseudorange_m - b.pseudorange_m) - (rho[&a.tx.key()] - rho[&b.tx.key()]);
                let budget = 4.0 * a.sigma_m.hypot(b.sigma_m) + MODEL_MARGIN_M;
                worst_ratio = worst_ratio.max(err.abs() / budget);
                z2 += (err / a.sigma_m.hypot(b.sigma_m)).powi(2);
                pairs += 1;
                assert!(
                    err.abs() <= budget,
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
    let first_full = epochs
        .iter()
        .find(|e| e.pseudoranges.len() == 3)
        .map(|e| (e.time_ns - start) as f64 * 1e-9);
    let sigmas: Vec<f64> = epochs
        .iter()
        .flat_map(|e| e.pseudoranges.iter().map(|m| m.sigma_m))
        .collect();
    // The budgets above bound the errors from above only: an inflated sigma passes them. The
    // RMS of each difference's error over its own sigma must also stay near 1, within 0.5-2.5
    // (as in the CLI's rx_publish test), so a sigma more than twice the real spread fails.
    // Measured: 1.34 and 1.63 over 75 differences.
    let rms_z = (z2 / pairs.max(1) as f64).sqrt();
    eprintln!("{vehicle}: RMS of difference error / its sigma {rms_z:.2} over {pairs}");
    assert!(
        (0.5..=2.5).contains(&rms_z),
        "{vehicle}: RMS of error / sigma {rms_z:.2} over {pairs} differences"
    );
    eprintln!(
        "{vehicle}: all 3 BTS from {first_full:?} s; {pairs} pairwise differences within \
         4 sigma + {MODEL_MARGIN_M} m (mean sigma {:.2} m), worst at {worst_ratio:.2} of the budget",
        sigmas.iter().sum::<f64>() / sigmas.len().max(1) as f64
    );
    assert!(pairs >= 3 * 10, "{vehicle}: {pairs} differences");
    // One common offset for the whole run (no period jump): it moves by less than the
    // noise between epochs.
    let vals: Vec<f64> = offsets.values().copied().collect();
    let spread =
        vals.iter().fold(f64::MIN, |a, &b| a.max(b)) - vals.iter().fold(f64::MAX, |a, &b| a.min(b));
    assert!(spread < 10.0, "{vehicle}: common offset spread {spread} m");
    offsets
}

#[test]
fn cdma_5_4_2_epochs_match_the_truth_and_the_offset_cancels() {
    let s = Scenario::from_toml_str(SCENARIO, "cdma_ground_5_4_2.toml").expect("scenario");
    let truth = truth(&s);
    let (mapper, t0_m, p_m) = run(&s, "mapper");
    let (nav, ..) = run(&s, "navigator");
    // GNSS: the mapper has its 1 Hz fixes at the simulator's times; the navigator too (until
    // its cutoff at 30 s).
    let fixes = mapper.iter().filter(|e| e.gnss.is_some()).count();
    assert_eq!(fixes, EPOCHS / 10, "mapper GNSS fixes at 1 Hz");
    assert!(nav.iter().all(|e| e.imu.is_none()));
    let off_m = check_vehicle("mapper", &mapper, &truth, t0_m, p_m);
    let off_n = check_vehicle("navigator", &nav, &truth, t0_m, p_m);

    // The mapper's view of the BTS clocks (its state known, as from GNSS: here the truth),
    // then the navigator's 2-D WNLS (Gauss-Newton, known height) with them.
    let (mut solved, mut worst_m, mut worst_budget) = (0, 0.0f64, 0.0f64);
    for (m, n) in mapper.iter().zip(&nav) {
        if m.pseudoranges.len() < 3 || n.pseudoranges.len() < 3 {
            continue;
        }
        let t = m.time_ns;
        let (rm, bm, _) = &truth.epochs[&t]["mapper"];
        let (rn, bn, _) = &truth.epochs[&t]["navigator"];
        let rm = Vector3::from(*rm);
        let mut rows = Vec::new();
        for p in &n.pseudoranges {
            let key = p.tx.key();
            let q = m
                .pseudoranges
                .iter()
                .find(|q| q.tx.key() == key)
                .expect("same BTS");
            let s_pos = truth.bts[&key];
            let clock = (rm - s_pos).norm() + bm - q.pseudorange_m; // c dt_s - O_mapper
            let var = p.sigma_m.powi(2) + q.sigma_m.powi(2);
            rows.push((s_pos, p.pseudorange_m + clock, var));
        }
        // Unknowns x, y, clock; z known.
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
        // The clock carries c dt_r,nav + O_nav - O_mapper.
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
        "navigator with the mapper's offset BTS clocks: {solved} 2-D fixes, worst error \
         {worst_m:.2} m (budget up to {worst_budget:.2} m); offsets O_mapper {:.0} m, O_nav {:.0} m",
        off_m.values().next().copied().unwrap_or(f64::NAN),
        off_n.values().next().copied().unwrap_or(f64::NAN)
    );
    assert!(solved >= 10, "{solved} epochs solved");
}

/// The CDMA front end needs a CDMA transmitter: on an LTE-only scenario (which
/// `SignalSource::new` gives the LTE front end, `tests/signal_source_lte.rs`) it is an error
/// naming the file and what is missing, not a panic.
#[test]
fn an_lte_only_scenario_is_refused_by_the_cdma_front_end() {
    let text = include_str!("../../../scenarios/lte_ground_6_4_2.toml");
    let s = Scenario::from_toml_str(text, "lte_ground_6_4_2.toml").expect("scenario");
    let e = SignalSource::cdma(&s, "car").expect_err("no cdma BTS");
    let e = format!("{e:#}");
    assert!(
        e.contains("lte_ground_6_4_2.toml") && e.contains("no cdma transmitter"),
        "{e}"
    );
}
