//! Collaborative mapping of unknown towers (issue 17) on the shipped
//! `scenarios/unknown_towers_fleet.toml`: eight unsurveyed sites (five with a coarse database
//! prior 340-980 m off, three with none), three mapping cars with GNSS for 15 minutes, two
//! navigators. Over a Monte Carlo of seeds:
//! - every BTS is mapped by the end; at least `MIN_WITHIN_FRACTION` of the (BTS, run) cases
//!   within `MAX_FINAL_ERROR_M` (2-D), none beyond twice that (the error is a random
//!   variable: a tower whose final sigma is 2 m is 5 m off in a few percent of runs);
//! - the final 95 % horizontal ellipses hold the truth in at least 90 % of the (BTS, run)
//!   cases;
//! - once every tower is mapped, each navigator's WNLS RMSE stays within 1.3x of the same run
//!   with every tower surveyed (the whole-run ratio, which includes the minutes when only
//!   three or four towers are mapped and a multipath burst cannot be detected, is printed).

use std::path::PathBuf;

use cellnav_sim::report::RunReport;
use cellnav_sim::{Scenario, offline};

const FILE: &str = "unknown_towers_fleet.toml";
/// Seeds of the Monte Carlo (the scenario's own first).
const RUNS: u64 = 12;
/// Goal of the issue: every BTS the geometry allows within 5 m (2-D) by the end.
const MAX_FINAL_ERROR_M: f64 = 5.0;
/// Share of the (BTS, run) cases that must meet it.
const MIN_WITHIN_FRACTION: f64 = 0.95;
/// The ellipses are consistent when they hold the truth this often (goal: >= 90 %).
const MIN_INSIDE_FRACTION: f64 = 0.9;
/// Navigator WNLS RMSE with mapped towers against surveyed ones, once all are mapped.
const MAX_RMSE_RATIO: f64 = 1.3;

fn scenario() -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(FILE);
    let text = std::fs::read_to_string(&path).expect("shipped scenario");
    Scenario::from_toml_str(&text, FILE).expect("valid scenario")
}

fn run(seed_offset: u64) -> RunReport {
    let mut s = scenario();
    s.seed += seed_offset;
    offline::run_compared(&s, &mut |_, _| {}).expect("runs")
}

#[test]
fn unknown_towers_are_mapped_consistently_and_navigators_use_them() {
    let mut inside = 0usize;
    let mut cases = 0usize;
    let mut worst_final = 0.0f64;
    let mut within = 0usize;
    let mut worst_ratio = 0.0f64;
    for k in 0..RUNS {
        let r = run(k);
        assert_eq!(r.bts.len(), 8);
        for b in &r.bts {
            assert_ne!(b.prior, "surveyed", "{}: every tower is unsurveyed", b.tx);
            let err = b
                .mapped_position_error_m
                .unwrap_or_else(|| panic!("run {k}: {} never mapped", b.tx));
            worst_final = worst_final.max(err);
            within += usize::from(err <= MAX_FINAL_ERROR_M);
            if err > MAX_FINAL_ERROR_M {
                eprintln!(
                    "run {k}: {} mapped {err:.2} m off, sigma {:.2} m",
                    b.tx,
                    b.mapped_position_sigma_m.unwrap_or(f64::NAN)
                );
            }
            assert!(
                err <= 2.0 * MAX_FINAL_ERROR_M,
                "run {k}: {} mapped {err:.2} m off",
                b.tx
            );
            cases += 1;
            inside += usize::from(b.inside_95_ellipse.expect("an estimate has an ellipse"));
            // The track starts with the prior only and ends mapped.
            assert!(
                b.mapping_track
                    .first()
                    .is_some_and(|p| p.error_2d_m.is_none())
            );
            assert!(
                b.mapping_track
                    .last()
                    .is_some_and(|p| p.error_2d_m.is_some())
            );
        }
        let from = r.map_complete_s.expect("every tower mapped during the run");
        for (vehicle, [mapped, surveyed]) in &r.wnls_rmse_after_map_complete_m {
            let ratio = mapped / surveyed;
            worst_ratio = worst_ratio.max(ratio);
            let whole = r
                .navigators
                .iter()
                .find(|n| &n.vehicle == vehicle)
                .and_then(|n| n.methods.iter().find(|m| m.method == "wnls"))
                .map(|m| m.rmse_2d_m)
                .expect("wnls ran");
            eprintln!(
                "run {k} {vehicle}: WNLS RMSE from {from:.0} s {mapped:.2} m vs surveyed \
                 {surveyed:.2} m ({ratio:.2}x); whole run {whole:.2} m vs {:.2} m",
                r.surveyed_wnls_rmse_2d_m[vehicle]
            );
            assert!(
                ratio <= MAX_RMSE_RATIO,
                "run {k} {vehicle}: {ratio:.2}x the surveyed run's RMSE"
            );
        }
        assert_eq!(r.wnls_rmse_after_map_complete_m.len(), 2);
    }
    let fraction = inside as f64 / cases as f64;
    let within_fraction = within as f64 / cases as f64;
    eprintln!(
        "{cases} (BTS, run) cases: truth inside the 95 % ellipse in {:.1} %; within \
         {MAX_FINAL_ERROR_M} m in {:.1} %; worst final error {worst_final:.2} m; worst WNLS \
         ratio after mapping {worst_ratio:.2}",
        100.0 * fraction,
        100.0 * within_fraction
    );
    assert!(
        within_fraction >= MIN_WITHIN_FRACTION,
        "only {:.1} % of {cases} cases within {MAX_FINAL_ERROR_M} m",
        100.0 * within_fraction
    );
    assert!(
        fraction >= MIN_INSIDE_FRACTION,
        "the 95 % ellipses hold the truth in only {:.1} % of {cases} cases",
        100.0 * fraction
    );
}
