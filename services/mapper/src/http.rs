//! The HTTP API, built with [`Api`] so every route is in `/openapi.json`: current states
//! (each says surveyed / mapped / prior_only, with its covariance and 95 % ellipse), the
//! clock history and, for a BTS being mapped, its position history. Current states come
//! from memory, the clock history from the database. Every error is the [`ApiError`]
//! envelope; a bad parameter is a 400 that names it.

use std::collections::BTreeMap;
use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, RawQuery, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use cellnav_proto::ids::TransmitterId;
use cellnav_proto::messages::BtsState;
use cellnav_service_common::http::ApiError;
use cellnav_service_common::openapi::{Api, Param, RouteDoc};
use serde_json::json;

use crate::Shared;
use crate::store::{self, HistoryRow, PositionRow};

/// Largest page of `GET /v1/bts`.
pub const MAX_LIMIT: usize = 1000;
/// Default page of `GET /v1/bts`.
pub const DEFAULT_LIMIT: usize = 100;
/// Largest (and default) number of rows of `GET /v1/bts/{id}/clock`.
pub const MAX_CLOCK_ROWS: i64 = 100_000;

/// The router (with `/openapi.json` and the 404 envelope).
pub fn router(shared: Arc<Shared>) -> axum::Router {
    api()
        .into_router("cellnav mapper", env!("CARGO_PKG_VERSION"))
        .with_state(shared)
}

/// The documented routes.
pub fn api() -> Api<Arc<Shared>> {
    Api::new()
        .route(
            RouteDoc::get(
                "/v1/bts",
                "Current BTS states, by key, filtered and paginated: {items, total, limit, offset}.",
                vec![
                    Param::query("system", "string", "cdma or lte."),
                    Param::query("bbox", "string", "min_lat,min_lon,max_lat,max_lon (deg)."),
                    Param::query("updated_since", "integer", "Only states whose epoch is at or after this GPS time (ns)."),
                    Param::query("limit", "integer", "Page size, 1..=1000 (default 100)."),
                    Param::query("offset", "integer", "Items to skip (default 0)."),
                ],
            ),
            get(list_bts),
        )
        .route(
            RouteDoc::get(
                "/v1/bts/{id}",
                "One BTS state.",
                vec![Param::path("id", "Transmitter key, e.g. cdma-882750000-pn12 or lte-1955000000-pci216.")],
            ),
            get(get_bts),
        )
        .route(
            RouteDoc::get(
                "/v1/bts/{id}/clock",
                "Clock history of one BTS (from the database, up to one flush interval behind).",
                vec![
                    Param::path("id", "Transmitter key."),
                    Param::query("from", "integer", "Earliest epoch, GPS ns (inclusive)."),
                    Param::query("to", "integer", "Latest epoch, GPS ns (inclusive)."),
                    Param::query("limit", "integer", "Most rows, 1..=100000 (default 100000)."),
                ],
            ),
            get(clock_history),
        )
        .route(
            RouteDoc::get(
                "/v1/bts/{id}/position",
                "Position history of one BTS being mapped (from the database): source (prior_only, mapped), ECEF position and covariance, 95 % horizontal ellipse, observations and mappers behind it.",
                vec![
                    Param::path("id", "Transmitter key."),
                    Param::query("from", "integer", "Earliest epoch, GPS ns (inclusive)."),
                    Param::query("to", "integer", "Latest epoch, GPS ns (inclusive)."),
                    Param::query("limit", "integer", "Most rows, 1..=100000 (default 100000)."),
                ],
            ),
            get(position_history),
        )
        .route(RouteDoc::get("/healthz", "Database reachable and Zenoh session open (200), else 503.", vec![]), get(healthz))
        .route(
            RouteDoc::get("/metrics", "Prometheus metrics.", vec![]).with_content_type("text/plain; version=0.0.4"),
            get(metrics),
        )
}

fn hex(b: u8) -> Option<u8> {
    (b as char).to_digit(16).map(|d| d as u8)
}

fn percent_decode(name: &str, s: &str) -> Result<String, ApiError> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'+' => out.push(b' '),
            b'%' => {
                let v = bytes
                    .get(i + 1)
                    .copied()
                    .and_then(hex)
                    .zip(bytes.get(i + 2).copied().and_then(hex));
                let (hi, lo) =
                    v.ok_or_else(|| ApiError::bad_parameter(name, "bad percent-encoding"))?;
                out.push(hi * 16 + lo);
                i += 2;
            }
            b => out.push(b),
        }
        i += 1;
    }
    String::from_utf8(out).map_err(|_| ApiError::bad_parameter(name, "not UTF-8"))
}

/// Parses a query string, refusing parameters other than `allowed` and repeated ones.
fn parse_query(raw: Option<&str>, allowed: &[&str]) -> Result<BTreeMap<String, String>, ApiError> {
    let mut out = BTreeMap::new();
    for pair in raw.unwrap_or_default().split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
        let k = percent_decode("query", k)?;
        let v = percent_decode(&k, v)?;
        if !allowed.contains(&k.as_str()) {
            return Err(ApiError::bad_parameter(
                &k,
                format!("unknown parameter; expected one of {}", allowed.join(", ")),
            ));
        }
        if out.insert(k.clone(), v).is_some() {
            return Err(ApiError::bad_parameter(&k, "given more than once"));
        }
    }
    Ok(out)
}

fn int_param<T: std::str::FromStr>(
    q: &BTreeMap<String, String>,
    name: &str,
) -> Result<Option<T>, ApiError> {
    q.get(name)
        .map(|v| {
            v.trim().parse::<T>().map_err(|_| {
                ApiError::bad_parameter(name, format!("{v:?} is not an integer in range"))
            })
        })
        .transpose()
}

/// `min_lat,min_lon,max_lat,max_lon`.
fn parse_bbox(v: &str) -> Result<[f64; 4], ApiError> {
    let bad = |why: &str| {
        ApiError::bad_parameter(
            "bbox",
            format!("{v:?}: {why}; expected min_lat,min_lon,max_lat,max_lon (deg)"),
        )
    };
    let parts: Vec<f64> = v
        .split(',')
        .map(|p| p.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect::<Option<Vec<f64>>>()
        .ok_or_else(|| bad("not four numbers"))?;
    let [a, b, c, d]: [f64; 4] = parts.try_into().map_err(|_| bad("not four numbers"))?;
    if a > c || b > d {
        return Err(bad("min above max"));
    }
    if a < -90.0 || c > 90.0 || b < -180.0 || d > 180.0 {
        return Err(bad("outside [-90, 90] x [-180, 180]"));
    }
    Ok([a, b, c, d])
}

async fn list_bts(
    State(shared): State<Arc<Shared>>,
    RawQuery(raw): RawQuery,
) -> Result<Json<serde_json::Value>, ApiError> {
    let q = parse_query(
        raw.as_deref(),
        &["system", "bbox", "updated_since", "limit", "offset"],
    )?;
    let system = match q.get("system").map(String::as_str) {
        None => None,
        Some(s @ ("cdma" | "lte")) => Some(s.to_string()),
        Some(s) => {
            return Err(ApiError::bad_parameter(
                "system",
                format!("{s:?}: expected cdma or lte"),
            ));
        }
    };
    let bbox = q.get("bbox").map(|v| parse_bbox(v)).transpose()?;
    let updated_since: Option<i64> = int_param(&q, "updated_since")?;
    let limit: usize = int_param(&q, "limit")?.unwrap_or(DEFAULT_LIMIT);
    if !(1..=MAX_LIMIT).contains(&limit) {
        return Err(ApiError::bad_parameter(
            "limit",
            format!("{limit}: expected 1..={MAX_LIMIT}"),
        ));
    }
    let offset: usize = int_param(&q, "offset")?.unwrap_or(0);
    let matching: Vec<BtsState> = shared
        .records()
        .into_iter()
        .filter(|r| system.as_deref().is_none_or(|s| r.system() == s))
        .filter(|r| {
            bbox.is_none_or(|[a, b, c, d]| {
                (a..=c).contains(&r.lat_deg) && (b..=d).contains(&r.lon_deg)
            })
        })
        .filter(|r| updated_since.is_none_or(|t| r.state.time_ns >= t))
        .map(|r| r.state)
        .collect();
    let total = matching.len();
    let items: Vec<BtsState> = matching.into_iter().skip(offset).take(limit).collect();
    Ok(Json(
        json!({ "items": items, "total": total, "limit": limit, "offset": offset }),
    ))
}

fn bts_key(id: &str) -> Result<String, ApiError> {
    TransmitterId::from_key(id)
        .map(|t| t.key())
        .map_err(|e| ApiError::bad_parameter("id", e.to_string()))
}

async fn get_bts(
    State(shared): State<Arc<Shared>>,
    Path(id): Path<String>,
) -> Result<Json<BtsState>, ApiError> {
    let key = bts_key(&id)?;
    shared
        .record(&key)
        .map(|r| Json(r.state))
        .ok_or_else(|| ApiError::not_found(format!("no BTS {key}")))
}

async fn clock_history(
    State(shared): State<Arc<Shared>>,
    Path(id): Path<String>,
    RawQuery(raw): RawQuery,
) -> Result<Json<serde_json::Value>, ApiError> {
    let key = bts_key(&id)?;
    let (from, to, limit) = history_range(raw.as_deref())?;
    if shared.record(&key).is_none() {
        return Err(ApiError::not_found(format!("no BTS {key}")));
    }
    let rows: Vec<HistoryRow> =
        store::clock_history(&shared.db, &shared.fleet, &key, from, to, limit)
            .await
            .map_err(|e| {
                tracing::warn!(error = %e, "clock history query failed");
                ApiError::unavailable(format!("database: {e}"))
            })?;
    let items: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            json!({
                "time_ns": r.time_ns,
                "clock_bias_m": r.clock_bias_m,
                "clock_drift_mps": r.clock_drift_mps,
                "var_m2": r.var_m2,
            })
        })
        .collect();
    Ok(Json(
        json!({ "bts": key, "items": items, "truncated": rows.len() as i64 == limit }),
    ))
}

/// `from`, `to` and `limit` of a history query.
fn history_range(raw: Option<&str>) -> Result<(i64, i64, i64), ApiError> {
    let q = parse_query(raw, &["from", "to", "limit"])?;
    let from: i64 = int_param(&q, "from")?.unwrap_or(i64::MIN);
    let to: i64 = int_param(&q, "to")?.unwrap_or(i64::MAX);
    if from > to {
        return Err(ApiError::bad_parameter(
            "from",
            format!("from = {from} is after to = {to}"),
        ));
    }
    let limit: i64 = int_param(&q, "limit")?.unwrap_or(MAX_CLOCK_ROWS);
    if !(1..=MAX_CLOCK_ROWS).contains(&limit) {
        return Err(ApiError::bad_parameter(
            "limit",
            format!("{limit}: expected 1..={MAX_CLOCK_ROWS}"),
        ));
    }
    Ok((from, to, limit))
}

async fn position_history(
    State(shared): State<Arc<Shared>>,
    Path(id): Path<String>,
    RawQuery(raw): RawQuery,
) -> Result<Json<serde_json::Value>, ApiError> {
    let key = bts_key(&id)?;
    let (from, to, limit) = history_range(raw.as_deref())?;
    if shared.record(&key).is_none() {
        return Err(ApiError::not_found(format!("no BTS {key}")));
    }
    let rows: Vec<PositionRow> =
        store::position_history(&shared.db, &shared.fleet, &key, from, to, limit)
            .await
            .map_err(|e| {
                tracing::warn!(error = %e, "position history query failed");
                ApiError::unavailable(format!("database: {e}"))
            })?;
    let items: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            json!({
                "time_ns": r.time_ns,
                "source": r.source,
                "position_ecef_m": r.position_ecef_m,
                "position_cov_m2": r.position_cov_m2,
                "ellipse_95": r.ellipse_95.map(|e| json!({
                    "semi_major_m": e[0], "semi_minor_m": e[1], "orientation_deg": e[2]
                })),
                "observations": r.observations,
                "mappers": r.mappers,
            })
        })
        .collect();
    Ok(Json(
        json!({ "bts": key, "items": items, "truncated": rows.len() as i64 == limit }),
    ))
}

async fn healthz(State(shared): State<Arc<Shared>>) -> Response {
    let database = shared.db.ping().await;
    let zenoh = !shared.session.is_closed();
    let ok = database && zenoh;
    let status = if ok {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    };
    let body = json!({
        "status": if ok { "ok" } else { "unavailable" },
        "database": database,
        "zenoh": zenoh,
        "bts": shared.records_len(),
    });
    (status, Json(body)).into_response()
}

async fn metrics(State(shared): State<Arc<Shared>>) -> Response {
    (
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        shared.metrics.render(),
    )
        .into_response()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn query_strings_are_parsed_strictly() {
        let q = parse_query(Some("bbox=1%2C2,3,4&limit=5"), &["bbox", "limit"]).expect("valid");
        assert_eq!(q["bbox"], "1,2,3,4");
        assert_eq!(int_param::<usize>(&q, "limit").expect("int"), Some(5));
        let e = parse_query(Some("nope=1"), &["bbox"]).expect_err("unknown");
        assert_eq!(e.parameter.as_deref(), Some("nope"));
        let e = parse_query(Some("limit=1&limit=2"), &["limit"]).expect_err("repeated");
        assert_eq!(e.parameter.as_deref(), Some("limit"));
        let e = parse_query(Some("limit=%zz"), &["limit"]).expect_err("bad escape");
        assert_eq!(e.parameter.as_deref(), Some("limit"));
        let q = parse_query(Some("limit=x"), &["limit"]).expect("parses");
        assert_eq!(
            int_param::<usize>(&q, "limit")
                .expect_err("not int")
                .parameter
                .as_deref(),
            Some("limit")
        );
        assert_eq!(
            parse_bbox("33,-118,34,-117").expect("valid"),
            [33.0, -118.0, 34.0, -117.0]
        );
        assert!(parse_bbox("34,-118,33,-117").is_err());
        assert!(parse_bbox("1,2,3").is_err());
        assert!(parse_bbox("1,2,3,nan").is_err());
        assert!(bts_key("cdma-882750000-pn12").is_ok());
        assert_eq!(
            bts_key("gsm-1").expect_err("bad").parameter.as_deref(),
            Some("id")
        );
    }
}
