//! The run summary on stdout: aligned text tables, or one JSON document.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use cellnav_sim::report::{BtsReport, MethodReport, NavigatorReport, RunReport};
use serde::Serialize;

/// The files a run wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WrittenFiles {
    /// The tracks as CSV.
    pub csv: PathBuf,
    /// The tracks and transmitters as GeoJSON.
    pub geojson: PathBuf,
    /// The track plot, unless plotting was switched off.
    pub png: Option<PathBuf>,
}

/// Column alignment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    /// Text columns.
    Left,
    /// Number columns.
    Right,
}

/// A plain-text table: a header row, a rule and the rows, columns padded to their widest cell.
#[derive(Debug, Clone, Default)]
pub struct Table {
    headers: Vec<(String, Align)>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with these column headers.
    pub fn new(headers: &[(&str, Align)]) -> Self {
        Self {
            headers: headers.iter().map(|(h, a)| ((*h).to_owned(), *a)).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row; missing cells are blank, extra cells are dropped.
    pub fn row(&mut self, cells: Vec<String>) {
        let mut cells = cells;
        cells.resize(self.headers.len(), String::new());
        self.rows.push(cells);
    }

    /// The table as lines of text, each ending in `\n`.
    pub fn render(&self) -> String {
        let widths: Vec<usize> = self
            .headers
            .iter()
            .enumerate()
            .map(|(i, (h, _))| {
                self.rows
                    .iter()
                    .map(|r| r[i].chars().count())
                    .chain(std::iter::once(h.chars().count()))
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        let mut out = String::new();
        let header: Vec<String> = self.headers.iter().map(|(h, _)| h.clone()).collect();
        self.push_line(&mut out, &header, &widths);
        let rule: Vec<String> = widths.iter().map(|w| "-".repeat(*w)).collect();
        self.push_line(&mut out, &rule, &widths);
        for r in &self.rows {
            self.push_line(&mut out, r, &widths);
        }
        out
    }

    fn push_line(&self, out: &mut String, cells: &[String], widths: &[usize]) {
        let mut line = String::new();
        for (i, cell) in cells.iter().enumerate() {
            if i > 0 {
                line.push_str("  ");
            }
            let pad = widths[i].saturating_sub(cell.chars().count());
            match self.headers[i].1 {
                Align::Left => {
                    line.push_str(cell);
                    line.push_str(&" ".repeat(pad));
                }
                Align::Right => {
                    line.push_str(&" ".repeat(pad));
                    line.push_str(cell);
                }
            }
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
}

/// A length in metres with two decimals; `-` when not finite.
pub fn metres(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2}")
    } else {
        "-".to_owned()
    }
}

/// The accuracy table of one navigator: one row per method.
pub fn navigator_table(nav: &NavigatorReport) -> Table {
    use Align::{Left, Right};
    let mut t = Table::new(&[
        ("method", Left),
        ("epochs solved/failed", Right),
        ("2-D RMSE (m)", Right),
        ("3-D RMSE (m)", Right),
        ("max 2-D (m)", Right),
        ("max 3-D (m)", Right),
        ("mean NEES 2-D", Right),
    ]);
    for m in &nav.methods {
        let solved = m.solved_epochs > 0;
        let stat = |v: f64| if solved { metres(v) } else { "-".to_owned() };
        t.row(vec![
            m.method.clone(),
            format!("{}/{}", m.solved_epochs, m.failed_epochs),
            stat(m.rmse_2d_m),
            stat(m.rmse_3d_m),
            stat(m.max_2d_m),
            stat(m.max_3d_m),
            match m.mean_nees_2d {
                Some(v) if v.is_finite() => format!("{v:.2}"),
                _ => "n/a".to_owned(),
            },
        ]);
    }
    t
}

/// The mapping table: one row per transmitter.
pub fn bts_table(bts: &[BtsReport]) -> Table {
    use Align::{Left, Right};
    let mut t = Table::new(&[
        ("tx", Left),
        ("system", Left),
        ("clock bias RMSE (m)", Right),
        ("clock epochs", Right),
        ("prior", Left),
        ("mapped position error (m)", Right),
        ("mapped sigma (m)", Right),
        ("in 95% ellipse", Right),
    ]);
    for b in bts {
        t.row(vec![
            b.tx.clone(),
            b.system.clone(),
            b.clock_bias_rmse_m.map_or_else(|| "n/a".to_owned(), metres),
            b.clock_epochs.to_string(),
            b.prior.clone(),
            b.mapped_position_error_m
                .map_or_else(|| "not observable".to_owned(), metres),
            b.mapped_position_sigma_m.map_or_else(String::new, metres),
            b.inside_95_ellipse
                .map_or_else(String::new, |v| if v { "yes" } else { "no" }.to_owned()),
        ]);
    }
    t
}

/// Interval of the rows of [`mapping_table`] (s).
pub const MAPPING_TABLE_INTERVAL_S: f64 = 60.0;

/// Mapped-position error (m, horizontal) against time of every unsurveyed BTS: one row per
/// minute, one column per BTS; `-` while only the prior is known. `None` when every BTS is
/// surveyed.
pub fn mapping_table(bts: &[BtsReport]) -> Option<Table> {
    use Align::Right;
    let mapped: Vec<&BtsReport> = bts.iter().filter(|b| !b.mapping_track.is_empty()).collect();
    if mapped.is_empty() {
        return None;
    }
    let names: Vec<String> = mapped.iter().map(|b| b.tx.clone()).collect();
    let mut cols: Vec<(&str, Align)> = vec![("t (s)", Right)];
    cols.extend(names.iter().map(|n| (n.as_str(), Right)));
    let mut t = Table::new(&cols);
    let times: Vec<f64> = mapped[0].mapping_track.iter().map(|p| p.t_s).collect();
    let mut next = 0.0;
    for (i, &ts) in times.iter().enumerate() {
        let last = i + 1 == times.len();
        if ts + 1e-9 < next && !last {
            continue;
        }
        next = ts + MAPPING_TABLE_INTERVAL_S;
        let mut row = vec![format!("{ts:.0}")];
        for b in &mapped {
            row.push(
                b.mapping_track
                    .get(i)
                    .and_then(|p| p.error_2d_m)
                    .map_or_else(|| "-".to_owned(), metres),
            );
        }
        t.row(row);
    }
    Some(t)
}

/// The human-readable summary: a table per navigator, the BTS table and the files written.
pub fn text_summary(report: &RunReport, files: &WrittenFiles) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Scenario {}: {} epochs over {} s",
        report.scenario, report.epochs, report.duration_s
    );
    if !report.description.trim().is_empty() {
        let _ = writeln!(out, "{}", report.description.trim());
    }
    for nav in &report.navigators {
        let _ = writeln!(out, "\nNavigator {}", nav.vehicle);
        if nav.methods.is_empty() {
            out.push_str("(no solution method ran)\n");
        } else {
            out.push_str(&navigator_table(nav).render());
        }
    }
    if report.navigators.is_empty() {
        out.push_str("\n(no navigator vehicles in this scenario)\n");
    }
    out.push_str("\nTransmitters\n");
    if report.bts.is_empty() {
        out.push_str("(none)\n");
    } else {
        out.push_str(&bts_table(&report.bts).render());
    }
    for b in report.bts.iter() {
        if let Some(why) = &b.unmapped_reason {
            let _ = writeln!(out, "{} not mapped: {why}", b.tx);
        }
    }
    if let Some(t) = mapping_table(&report.bts) {
        out.push_str(
            "\nMapped position error (m, 2-D) against time; - while only the prior is known\n",
        );
        out.push_str(&t.render());
    }
    if !report.surveyed_wnls_rmse_2d_m.is_empty() {
        out.push_str("\nNavigator WNLS 2-D RMSE with the mapped towers against the same run with surveyed towers\n");
        let after = report.map_complete_s.map_or_else(
            || "after every tower is mapped (never)".to_owned(),
            |t| format!("from {t:.0} s (every tower mapped)"),
        );
        let mut t = Table::new(&[
            ("vehicle", Align::Left),
            ("whole run: mapped (m)", Align::Right),
            ("surveyed (m)", Align::Right),
            ("ratio", Align::Right),
            (after.as_str(), Align::Right),
            ("ratio ", Align::Right),
        ]);
        for nav in &report.navigators {
            let mapped = nav
                .methods
                .iter()
                .find(|m| m.method == "wnls")
                .map(|m| m.rmse_2d_m);
            if let (Some(a), Some(b)) = (mapped, report.surveyed_wnls_rmse_2d_m.get(&nav.vehicle)) {
                let (late, late_ratio) = report
                    .wnls_rmse_after_map_complete_m
                    .get(&nav.vehicle)
                    .map_or((String::new(), String::new()), |[x, y]| {
                        (
                            format!("{} vs {}", metres(*x), metres(*y)),
                            format!("{:.2}", x / y),
                        )
                    });
                t.row(vec![
                    nav.vehicle.clone(),
                    metres(a),
                    metres(*b),
                    format!("{:.2}", a / b),
                    late,
                    late_ratio,
                ]);
            }
        }
        out.push_str(&t.render());
    }
    out.push_str("\nWrote:\n");
    for p in [Some(&files.csv), Some(&files.geojson), files.png.as_ref()]
        .into_iter()
        .flatten()
    {
        let _ = writeln!(out, "  {}", p.display());
    }
    out
}

/// The JSON summary: the [`RunReport`] in its own field order without the per-epoch tracks,
/// plus the files written.
#[derive(Debug, Serialize)]
pub struct JsonSummary<'a> {
    scenario: &'a str,
    description: &'a str,
    duration_s: f64,
    epochs: usize,
    origin_lat_lon_h: [f64; 3],
    navigators: Vec<NavigatorSummary<'a>>,
    bts: &'a [BtsReport],
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    surveyed_wnls_rmse_2d_m: &'a std::collections::BTreeMap<String, f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    map_complete_s: Option<f64>,
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    wnls_rmse_after_map_complete_m: &'a std::collections::BTreeMap<String, [f64; 2]>,
    outputs: &'a WrittenFiles,
}

/// A [`NavigatorReport`] without tracks.
#[derive(Debug, Serialize)]
struct NavigatorSummary<'a> {
    vehicle: &'a str,
    methods: Vec<MethodSummary<'a>>,
}

/// A [`MethodReport`] without its track.
#[derive(Debug, Serialize)]
struct MethodSummary<'a> {
    method: &'a str,
    solved_epochs: usize,
    failed_epochs: usize,
    rmse_2d_m: f64,
    rmse_3d_m: f64,
    max_2d_m: f64,
    max_3d_m: f64,
    mean_nees_2d: Option<f64>,
}

impl<'a> JsonSummary<'a> {
    /// The summary of `report`. The destructuring is exhaustive, so a field added to the
    /// report is a compile error here until it is carried over (or deliberately dropped).
    pub fn new(report: &'a RunReport, outputs: &'a WrittenFiles) -> Self {
        let RunReport {
            scenario,
            description,
            duration_s,
            epochs,
            origin_lat_lon_h,
            navigators,
            bts,
            surveyed_wnls_rmse_2d_m,
            map_complete_s,
            wnls_rmse_after_map_complete_m,
        } = report;
        let navigators = navigators
            .iter()
            .map(|n| {
                let NavigatorReport { vehicle, methods } = n;
                let methods = methods
                    .iter()
                    .map(|m| {
                        let MethodReport {
                            method,
                            solved_epochs,
                            failed_epochs,
                            rmse_2d_m,
                            rmse_3d_m,
                            max_2d_m,
                            max_3d_m,
                            mean_nees_2d,
                            track: _,
                        } = m;
                        MethodSummary {
                            method,
                            solved_epochs: *solved_epochs,
                            failed_epochs: *failed_epochs,
                            rmse_2d_m: *rmse_2d_m,
                            rmse_3d_m: *rmse_3d_m,
                            max_2d_m: *max_2d_m,
                            max_3d_m: *max_3d_m,
                            mean_nees_2d: *mean_nees_2d,
                        }
                    })
                    .collect();
                NavigatorSummary { vehicle, methods }
            })
            .collect();
        Self {
            scenario,
            description,
            duration_s: *duration_s,
            epochs: *epochs,
            origin_lat_lon_h: *origin_lat_lon_h,
            navigators,
            bts,
            surveyed_wnls_rmse_2d_m,
            map_complete_s: *map_complete_s,
            wnls_rmse_after_map_complete_m,
            outputs,
        }
    }
}

/// The run summary as pretty-printed JSON (see [`JsonSummary`]).
pub fn json_summary(report: &RunReport, files: &WrittenFiles) -> Result<String> {
    serde_json::to_string_pretty(&JsonSummary::new(report, files))
        .context("serialising the run summary")
}

/// Writes `text` to stdout. A closed pipe (`cellnav ... | head`) is not an error.
pub fn print_stdout(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to stdout"),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testdata::sample_report;
    use serde_json::Value;

    fn files() -> WrittenFiles {
        WrittenFiles {
            csv: "d/tracks.csv".into(),
            geojson: "d/tracks.geojson".into(),
            png: None,
        }
    }

    #[test]
    fn table_pads_and_aligns_columns() {
        let mut t = Table::new(&[("a", Align::Left), ("number", Align::Right)]);
        t.row(vec!["long name".into(), "1.5".into()]);
        t.row(vec!["x".into()]);
        assert_eq!(
            t.render(),
            "a          number\n---------  ------\nlong name     1.5\nx\n"
        );
    }

    #[test]
    fn navigator_table_has_the_method_statistics() {
        let r = sample_report();
        let text = navigator_table(&r.navigators[0]).render();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4, "{text}");
        assert!(
            lines[0].starts_with("method  epochs solved/failed  2-D RMSE (m)"),
            "{text}"
        );
        // errors 5 and 1 m: RMSE sqrt(13) = 3.61, max 5.00; NEES given for wnls only.
        let wnls: Vec<&str> = lines[2].split_whitespace().collect();
        assert_eq!(
            wnls,
            ["wnls", "2/1", "3.61", "3.61", "5.00", "5.00", "2.04"]
        );
        let ekf: Vec<&str> = lines[3].split_whitespace().collect();
        assert_eq!(ekf, ["ekf", "2/0", "3.61", "3.61", "5.00", "5.00", "n/a"]);
    }

    #[test]
    fn bts_table_says_when_position_is_not_observable() {
        let r = sample_report();
        let text = bts_table(&r.bts).render();
        let first: Vec<&str> = text
            .lines()
            .nth(2)
            .unwrap_or_default()
            .split_whitespace()
            .collect();
        assert_eq!(
            first,
            [
                "s1/0", "cdma", "1.23", "20", "surveyed", "1.00", "0.80", "yes"
            ],
            "{text}"
        );
        let last = text.lines().nth(3).unwrap_or_default();
        assert!(last.starts_with("s2/1  lte "), "{text}");
        assert!(
            last.contains("n/a") && last.trim_end().ends_with("not observable"),
            "{text}"
        );
    }

    #[test]
    fn mapping_table_lists_unsurveyed_towers_against_time() {
        let r = sample_report();
        let t = mapping_table(&r.bts)
            .expect("one unsurveyed tower")
            .render();
        let row: Vec<&str> = t
            .lines()
            .nth(2)
            .unwrap_or_default()
            .split_whitespace()
            .collect();
        assert_eq!(row, ["0", "-"], "{t}");
        assert!(t.lines().next().is_some_and(|h| h.contains("s2/1")), "{t}");
        assert!(mapping_table(&r.bts[..1]).is_none());
    }

    #[test]
    fn text_summary_lists_tables_and_paths() {
        let text = text_summary(&sample_report(), &files());
        assert!(text.contains("Navigator car\n"), "{text}");
        assert!(text.contains("Transmitters\n"), "{text}");
        assert!(
            text.ends_with("Wrote:\n  d/tracks.csv\n  d/tracks.geojson\n"),
            "{text}"
        );
    }

    #[test]
    fn json_summary_drops_tracks_and_adds_outputs() {
        let text = json_summary(&sample_report(), &files()).expect("serialisable");
        let v: Value = serde_json::from_str(&text).expect("valid JSON");
        assert_eq!(v["scenario"], "unit");
        let m = &v["navigators"][0]["methods"][0];
        assert_eq!(m["method"], "wnls");
        assert_eq!(m["solved_epochs"], 2);
        assert!(m.get("track").is_none(), "{m}");
        assert_eq!(v["outputs"]["csv"], "d/tracks.csv");
        assert!(v["outputs"]["png"].is_null());
        assert_eq!(v["bts"][1]["mapped_position_error_m"], Value::Null);
    }
}
