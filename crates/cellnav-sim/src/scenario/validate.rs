//! Scenario validation: every rule a [`Scenario`] must satisfy, and the resolved values the
//! simulator is built from.
//!
//! Rules (each violation is an error naming the file, the field path and the value):
//! - every floating-point field is finite (NaN and infinities are rejected);
//! - `start_utc` is `YYYY-MM-DDTHH:MM:SSZ` and a valid UTC instant; `0 < duration_s <= 1e7`;
//!   `1e-3 <= measurement_rate_hz, gnss_rate_hz <= 1000`; the origin is a valid geodetic point;
//! - receiver: `0 <= noise_figure_db <= 30`, the DLL parameters give a finite variance
//!   (`2 B_n T_sub < 1`, a usable spacing), finite thresholds;
//! - propagation: `0 < exponent <= 10`, `0 <= excess_loss_db <= 200`,
//!   `0 <= shadowing_sigma_db <= 30`, decorrelation distance `> 0`;
//! - sector bias: `alpha_hz > 0`, `lambda_s >= 0`, `reference_period_s > 0`, stationary
//!   standard deviation of `eps` at most 1 ms;
//! - multipath: probability in `[0, 1]`, biases and sigmas in `[0, 1e5]` m, correlation `> 0`;
//! - estimators: EKF acceleration PSD in `[1e-12, 1e4]`, drift sigma in `[1e-9, 1e6]`, sigma floor
//!   in `[0, 1e4]` m, clock gate in `[1, 1e12]`, FDE false-alarm probability in `[0, 0.5]`;
//! - BTS and sector rules in [`bts`];
//! - clocks: a known preset, or coefficients in `[0, 1e-12]` ([`MAX_CLOCK_COEFFICIENT`]);
//! - vehicles (in `vehicles.rs`): unique identifiers ([`check_id`]), clocks, `|initial_bias_s| <= 1`,
//!   `|initial_drift| <= 1e-4`, GNSS sigmas in `[0, 1e4]` m, `|antenna_gain_db| <= 50`,
//!   `0 <= multipath_scale <= 100`, `gnss_available_until_s >= 0`, valid trajectories
//!   ([`crate::trajectory`]: coordinates within 1e7 m, `0 < speed_mps <= 1e4`, waypoint
//!   `corner_radius_m` in `[0, 1e5]`).

pub mod bts;
mod vehicles;

use cellnav_estimation::clock::ClockModel;
use cellnav_estimation::ranging::LTE_SSS_BANDWIDTH_HZ;
use cellnav_geo::{EnuFrame, Geodetic, GpsTime, NANOS_PER_SECOND};

pub(crate) use self::bts::ResolvedTx;
pub(crate) use self::vehicles::ResolvedVehicle;
use super::Scenario;
use crate::SimError;
use crate::error::ErrCtx;

/// Largest accepted `duration_s` (s): about 116 days.
pub const MAX_DURATION_S: f64 = 1.0e7;

/// What the simulator needs, computed once from a valid scenario.
#[derive(Debug, Clone)]
pub(crate) struct Resolved {
    pub(crate) frame: EnuFrame,
    pub(crate) start: GpsTime,
    pub(crate) period_ns: i64,
    pub(crate) gnss_period_ns: i64,
    pub(crate) epoch_count: u64,
    pub(crate) site_clocks: Vec<ClockModel>,
    pub(crate) transmitters: Vec<ResolvedTx>,
    pub(crate) vehicles: Vec<ResolvedVehicle>,
}

/// Identifiers are non-empty, at most 64 characters of `A-Z a-z 0-9 _ - .`, so they can
/// name a transmitter as `site/sector` and appear in key expressions.
pub fn check_id(id: &str) -> Result<(), &'static str> {
    let ok = !id.is_empty()
        && id.len() <= 64
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'));
    if ok {
        Ok(())
    } else {
        Err("must be 1-64 characters of A-Z, a-z, 0-9, '_', '-', '.'")
    }
}

/// A period of `1 / rate_hz` seconds in integer nanoseconds (rounded, at least 1).
fn period_ns(rate_hz: f64) -> i64 {
    ((NANOS_PER_SECOND as f64 / rate_hz).round() as i64).max(1)
}

/// Checks `scenario` and computes what the simulator is built from.
pub(crate) fn resolve(scenario: &Scenario) -> Result<Resolved, SimError> {
    let label = scenario.label();
    let ctx = ErrCtx::new(&label);

    let start = GpsTime::parse_utc(&scenario.start_utc).map_err(|e| {
        ctx.value(
            "start_utc",
            format!("\"{}\"", scenario.start_utc),
            &e.to_string(),
        )
    })?;

    let duration_s = ctx.positive("duration_s", scenario.duration_s)?;
    ctx.in_range("duration_s", duration_s, 0.0, MAX_DURATION_S)?;
    ctx.in_range(
        "measurement_rate_hz",
        scenario.measurement_rate_hz,
        1e-3,
        1000.0,
    )?;
    ctx.in_range("gnss_rate_hz", scenario.gnss_rate_hz, 1e-3, 1000.0)?;
    let period = period_ns(scenario.measurement_rate_hz);
    let duration_ns = (duration_s * NANOS_PER_SECOND as f64).round() as i64;
    let epoch_count = u64::try_from((duration_ns + period - 1) / period)
        .unwrap_or(0)
        .max(1);

    let o = &scenario.origin;
    ctx.in_range("origin.lat_deg", o.lat_deg, -90.0, 90.0)?;
    ctx.in_range("origin.lon_deg", o.lon_deg, -180.0, 180.0)?;
    ctx.in_range("origin.height_m", o.height_m, -1.0e4, 1.0e5)?;
    let origin = Geodetic::from_degrees(o.lat_deg, o.lon_deg, o.height_m)
        .map_err(|e| ctx.invalid("origin", e.to_string()))?;

    check_models(scenario, &ctx)?;
    let (site_clocks, transmitters) = bts::resolve_bts(scenario, &ctx)?;
    let vehicles = vehicles::resolve_vehicles(scenario, &ctx)?;

    Ok(Resolved {
        frame: EnuFrame::new(origin),
        start,
        period_ns: period,
        gnss_period_ns: period_ns(scenario.gnss_rate_hz),
        epoch_count,
        site_clocks,
        transmitters,
        vehicles,
    })
}

fn check_models(s: &Scenario, ctx: &ErrCtx<'_>) -> Result<(), SimError> {
    let r = &s.receiver;
    ctx.in_range("receiver.noise_figure_db", r.noise_figure_db, 0.0, 30.0)?;
    for (name, t) in [
        (
            "cdma",
            (
                r.cdma.b_n_hz,
                r.cdma.t_eml_chips,
                r.cdma.t_sub_s,
                r.cdma.cn0_min_db_hz,
            ),
        ),
        (
            "lte",
            (
                r.lte.b_n_hz,
                r.lte.t_eml_chips,
                r.lte.t_sub_s,
                r.lte.cn0_min_db_hz,
            ),
        ),
    ] {
        ctx.positive(&format!("receiver.{name}.b_n_hz"), t.0)?;
        ctx.positive(&format!("receiver.{name}.t_eml_chips"), t.1)?;
        ctx.positive(&format!("receiver.{name}.t_sub_s"), t.2)?;
        ctx.in_range(&format!("receiver.{name}.cn0_min_db_hz"), t.3, -50.0, 150.0)?;
    }
    let dll_check = |name: &str, v: Result<f64, cellnav_estimation::EstimationError>| match v {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(()),
        Ok(v) => Err(ctx.invalid(
            &format!("receiver.{name}"),
            format!("DLL variance {v} is not usable"),
        )),
        Err(e) => Err(ctx.invalid(&format!("receiver.{name}"), e.to_string())),
    };
    dll_check("cdma", r.cdma.dll().pseudorange_variance_m2(50.0))?;
    dll_check(
        "lte",
        r.lte
            .dll(LTE_SSS_BANDWIDTH_HZ)
            .pseudorange_variance_m2(50.0),
    )?;

    let p = &s.propagation;
    ctx.positive("propagation.exponent", p.exponent)?;
    ctx.in_range("propagation.exponent", p.exponent, 0.0, 10.0)?;
    ctx.in_range("propagation.excess_loss_db", p.excess_loss_db, 0.0, 200.0)?;
    ctx.in_range(
        "propagation.shadowing_sigma_db",
        p.shadowing_sigma_db,
        0.0,
        30.0,
    )?;
    ctx.positive(
        "propagation.shadowing_decorrelation_m",
        p.shadowing_decorrelation_m,
    )?;

    let b = &s.sector_bias;
    ctx.positive("sector_bias.alpha_hz", b.alpha_hz)?;
    ctx.non_negative("sector_bias.lambda_s", b.lambda_s)?;
    ctx.positive("sector_bias.reference_period_s", b.reference_period_s)?;
    let one_minus_phi2 = -(-2.0 * b.alpha_hz * b.reference_period_s).exp_m1();
    let var = 2.0 * b.lambda_s * b.lambda_s / one_minus_phi2;
    if !(var.is_finite() && var.sqrt() <= 1e-3) {
        return Err(ctx.value(
            "sector_bias.lambda_s",
            b.lambda_s,
            "the stationary discrepancy 2 lambda^2 / (1 - exp(-2 alpha T)) must have a std <= 1 ms",
        ));
    }

    let m = &s.multipath;
    ctx.in_range("multipath.probability", m.probability, 0.0, 1.0)?;
    ctx.in_range("multipath.bias_mean_m", m.bias_mean_m, 0.0, 1e5)?;
    ctx.in_range("multipath.bias_sigma_m", m.bias_sigma_m, 0.0, 1e5)?;
    ctx.in_range(
        "multipath.persistent_sigma_m",
        m.persistent_sigma_m,
        0.0,
        1e5,
    )?;
    ctx.positive(
        "multipath.persistent_correlation_s",
        m.persistent_correlation_s,
    )?;

    let e = &s.estimators;
    ctx.in_range(
        "estimators.ekf_accel_psd_m2_s3",
        e.ekf_accel_psd_m2_s3,
        1e-12,
        1e4,
    )?;
    ctx.in_range(
        "estimators.ekf_initial_drift_sigma_mps",
        e.ekf_initial_drift_sigma_mps,
        1e-9,
        1e6,
    )?;
    ctx.in_range(
        "estimators.pseudorange_sigma_floor_m",
        e.pseudorange_sigma_floor_m,
        0.0,
        1e4,
    )?;
    ctx.in_range("estimators.clock_gate_nis", e.clock_gate_nis, 1.0, 1e12)?;
    ctx.in_range(
        "estimators.wnls_fde_false_alarm",
        e.wnls_fde_false_alarm,
        0.0,
        0.5,
    )?;
    Ok(())
}

/// Largest accepted power-law coefficient (`h0` in s, `h_-2` in 1/s): nine orders of
/// magnitude above a TCXO's, and small enough for `c^2 Q` to stay finite.
pub const MAX_CLOCK_COEFFICIENT: f64 = 1.0e-12;

/// The clock model of a spec, or an error naming `field`.
pub(crate) fn clock_model(
    spec: &super::ClockSpec,
    ctx: &ErrCtx<'_>,
    field: &str,
) -> Result<ClockModel, SimError> {
    let model = spec.model().map_err(|reason| ctx.invalid(field, reason))?;
    ctx.in_range(&format!("{field}.h0"), model.h0, 0.0, MAX_CLOCK_COEFFICIENT)?;
    ctx.in_range(
        &format!("{field}.h_minus2"),
        model.h_minus2,
        0.0,
        MAX_CLOCK_COEFFICIENT,
    )?;
    Ok(model)
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
        name = "v"
        duration_s = 1
        seed = 1
        origin = { lat_deg = 33.9, lon_deg = -117.3 }
    "#;

    fn err(extra: &str) -> String {
        Scenario::from_toml_str(&format!("{BASE}\n{extra}"), "t.toml")
            .expect_err("invalid")
            .to_string()
    }

    #[test]
    fn utc_parsing() {
        // The parser is `GpsTime::parse_utc` (cellnav-geo, tested there); a bad start_utc is
        // reported under its field.
        let msg = Scenario::from_toml_str(
            &BASE.replace(
                "duration_s = 1",
                "duration_s = 1\nstart_utc = \"2016-13-01T00:00:00Z\"",
            ),
            "t.toml",
        )
        .expect_err("month 13")
        .to_string();
        assert!(
            msg.starts_with("t.toml: start_utc = \"2016-13-01T00:00:00Z\": "),
            "{msg}"
        );
    }

    #[test]
    fn top_level_and_model_errors_name_their_fields() {
        let msg =
            Scenario::from_toml_str(&BASE.replace("duration_s = 1", "duration_s = -3"), "t.toml")
                .expect_err("negative")
                .to_string();
        assert_eq!(msg, "t.toml: duration_s = -3: must be > 0");
        assert!(err("[propagation]\nexponent = nan").contains("propagation.exponent = NaN"));
        assert!(err("[multipath]\nprobability = 1.5").contains("multipath.probability = 1.5"));
        assert!(err("[receiver.cdma]\nb_n_hz = 30").contains("receiver.cdma"));
        assert!(err("[sector_bias]\nlambda_s = 1.0").contains("sector_bias.lambda_s"));
        assert!(
            err("[receiver]\nnoise_figure_db = inf").contains("receiver.noise_figure_db = inf")
        );
    }

    #[test]
    fn corner_radius_errors_name_the_trajectory_field() {
        let car = |r: &str| {
            format!(
                "[[vehicles]]\nid = \"c\"\nrole = \"navigator\"\ntrajectory = {{ type = \"waypoints\", points_m = [[0, 0, 0], [100, 0, 0], [100, 100, 0]], speed_mps = 10, corner_radius_m = {r} }}\n"
            )
        };
        assert_eq!(
            err(&car("-1")),
            "t.toml: vehicles[0].trajectory.corner_radius_m = -1: must be in [0, 100000]"
        );
        assert!(err(&car("nan")).contains("vehicles[0].trajectory.corner_radius_m = NaN"));
        assert!(err(&car("1e6")).contains("vehicles[0].trajectory.corner_radius_m = 1000000"));
        let s = Scenario::from_toml_str(&format!("{BASE}\n{}", car("15")), "t.toml");
        assert!(s.is_ok(), "{s:?}");
    }

    #[test]
    fn resolution_counts_epochs_and_gnss_defaults() {
        let text = format!(
            "{}\nmeasurement_rate_hz = 4\n[[vehicles]]\nid = \"m\"\nrole = \"mapper\"\ntrajectory = {{ type = \"static\", position_m = [0, 0, 0] }}\n[[vehicles]]\nid = \"n\"\nrole = \"navigator\"\ntrajectory = {{ type = \"static\", position_m = [0, 0, 0] }}\n",
            BASE.replace("duration_s = 1", "duration_s = 2.1")
        );
        let s = Scenario::from_toml_str(&text, "t.toml").expect("valid");
        let r = resolve(&s).expect("valid");
        // t = 0, 0.25, ..., 2.0: nine epochs before 2.1 s.
        assert_eq!(r.epoch_count, 9);
        assert_eq!(r.period_ns, 250_000_000);
        assert_eq!(r.gnss_period_ns, 1_000_000_000);
        assert_eq!(r.vehicles[0].gnss_until_s, f64::INFINITY);
        assert_eq!(r.vehicles[1].gnss_until_s, 0.0);
        assert!(check_id("bts_1.a-2").is_ok() && check_id("").is_err());
    }
}
