//! Runs the built `cellnav` binary.

mod common;

use common::{TempDir, cellnav, stderr, stdout};

use std::path::PathBuf;

#[test]
fn unreadable_scenario_names_the_file() {
    let tmp = TempDir::new("missing");
    let path = tmp.path().join("no_such_scenario.toml");
    let path_s = path.to_str().expect("utf-8 temp path");
    let out = cellnav(&["sim", "run", path_s, "--quiet"]);
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains(path_s), "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn bad_field_names_the_file_and_field() {
    let tmp = TempDir::new("badfield");
    let path = tmp.path().join("bad.toml");
    std::fs::write(
        &path,
        "name = \"bad\"\nduration_s = -5\nseed = 1\norigin = { lat_deg = 33.9, lon_deg = -117.3 }\n",
    )
    .expect("write scenario");
    let path_s = path.to_str().expect("utf-8 temp path");
    let out = cellnav(&["sim", "run", path_s, "--quiet"]);
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains(path_s) && err.contains("duration_s"), "{err}");

    std::fs::write(&path, "name = \"bad\"\nduration_s = \"ten\"\n").expect("write scenario");
    let out = cellnav(&["sim", "run", path_s, "--quiet"]);
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains(path_s) && err.contains("duration_s"), "{err}");
}

#[test]
fn demo_offline_serve_is_refused() {
    let out = cellnav(&["demo", "--offline", "--serve"]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("--serve needs the networked demo"),
        "{}",
        stderr(&out)
    );
}

/// The networked demo (Zenoh router, mapper on SQLite, navigator, four agents, all real
/// sessions on loopback) reads its navigator solutions back over REST; their accuracy must
/// be within 1.2x of the offline pipeline's on the same scenario and seed (the services see
/// the map through rate-limited BTS state messages, so they cannot be identical).
#[test]
fn networked_demo_matches_the_offline_pipeline() {
    let tmp = TempDir::new("demo");
    let out_s = tmp.path().to_str().expect("utf-8 temp path");
    let offline = cellnav(&["demo", "--offline", "--json", "--no-plot", "--out", out_s]);
    assert!(offline.status.success(), "{}", stderr(&offline));
    let offline: serde_json::Value = serde_json::from_slice(&offline.stdout).expect("JSON");
    let net = cellnav(&[
        "demo",
        "--json",
        "--speed",
        "10",
        "--out",
        out_s,
        "--mapper-http",
        "127.0.0.1:0",
        "--navigator-http",
        "127.0.0.1:0",
    ]);
    assert!(net.status.success(), "{}", stderr(&net));
    let net: serde_json::Value = serde_json::from_slice(&net.stdout).expect("JSON");
    // 18 surveyed sectors and the two unknown towers, mapped during the run.
    assert_eq!(net["bts"], 20, "{net}");
    assert_eq!(net["bts_by_source"]["surveyed"], 18, "{net}");
    assert_eq!(net["bts_by_source"]["mapped"], 2, "{net}");
    let rows = net["accuracy"].as_array().expect("accuracy rows");
    assert_eq!(rows.len(), 4, "{net}");
    for row in rows {
        let (vehicle, method) = (
            row["vehicle"].as_str().expect("vehicle"),
            row["method"].as_str().expect("method"),
        );
        let solutions = row["solutions"].as_u64().expect("count");
        assert!(
            solutions >= 1650,
            "{vehicle} {method}: {solutions} solutions of 1800"
        );
        let reference = offline["navigators"]
            .as_array()
            .and_then(|ns| ns.iter().find(|n| n["vehicle"] == vehicle))
            .and_then(|n| n["methods"].as_array())
            .and_then(|ms| ms.iter().find(|m| m["method"] == method))
            .and_then(|m| m["rmse_2d_m"].as_f64())
            .expect("offline result");
        let rmse = row["rmse_2d_m"].as_f64().expect("rmse");
        assert!(
            rmse <= 1.2 * reference,
            "{vehicle} {method}: {rmse:.2} m vs offline {reference:.2} m"
        );
    }
    assert!(tmp.path().join("cellnav-demo.sqlite").exists());
}

#[test]
fn sim_run_json_writes_the_three_files() {
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/cdma_ground_5_4_2.toml"
    );
    let tmp = TempDir::new("run");
    let out_dir = tmp.path().join("out");
    let out_s = out_dir.to_str().expect("utf-8 temp path");
    let out = cellnav(&["sim", "run", scenario, "--json", "--out", out_s]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("stdout is one JSON document");
    assert!(v["navigators"].is_array() && v["bts"].is_array(), "{v}");
    assert_eq!(
        v["outputs"]["csv"],
        out_dir.join("tracks.csv").to_str().unwrap_or_default()
    );
    let csv = std::fs::read_to_string(out_dir.join("tracks.csv")).expect("tracks.csv");
    assert!(csv.starts_with("vehicle,method,t_s,"), "{csv}");
    let geo: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out_dir.join("tracks.geojson")).expect("tracks.geojson"),
    )
    .expect("valid GeoJSON");
    assert_eq!(geo["type"], "FeatureCollection");
    let png = std::fs::read(out_dir.join("tracks.png")).expect("tracks.png");
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
}

/// `cellnav dop` on the shared day of ephemeris with the chapter's Figure 61 setting (the
/// defaults): every tower lowers VDOP, HDOP and GDOP below GPS alone at all 2880 epochs.
#[test]
fn dop_reproduces_the_figure_61_claims() {
    let ephemeris =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/gnss/brdc2800.15n");
    if !ephemeris.exists() {
        eprintln!("skipping: {} is absent", ephemeris.display());
        return;
    }
    let dir = TempDir::new("dop");
    let out = cellnav(&[
        "dop",
        ephemeris.to_str().expect("utf-8"),
        "--out",
        dir.path().to_str().expect("utf-8"),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    for k in 1..=3 {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("GPS + {k} tower")))
            .unwrap_or_else(|| panic!("no line for {k} towers in\n{text}"));
        assert!(line.ends_with("2880 of 2880"), "{line}");
    }
    let csv = std::fs::read_to_string(dir.path().join("dop.csv")).expect("dop.csv");
    assert_eq!(csv.lines().count(), 2881, "header + one row per epoch");
    assert!(dir.path().join("vdop.png").exists());
}

#[test]
fn dop_bad_tower_names_the_flag() {
    let out = cellnav(&["dop", "/nonexistent.15n"]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("/nonexistent.15n"),
        "{}",
        stderr(&out)
    );
    let ephemeris =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/gnss/brdc2800.15n");
    if !ephemeris.exists() {
        eprintln!("skipping the flag check: {} is absent", ephemeris.display());
        return;
    }
    let out = cellnav(&["dop", ephemeris.to_str().expect("utf-8"), "--tower", "42.4"]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("--tower \"42.4\""),
        "{}",
        stderr(&out)
    );
}

/// `cellnav sim run` on the Section 9.3-like INS scenario: the Table 7 rows in JSON, the
/// cellular-aided INS far ahead of the unaided INS, and the three output files.
#[test]
fn sim_run_ins_scenario_reports_table_7() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let ephemeris = root.join("../shared/data/gnss/brdc2800.15n");
    if !ephemeris.exists() {
        eprintln!("skipping: {} is absent", ephemeris.display());
        return;
    }
    let dir = TempDir::new("ins");
    let scenario = root.join("scenarios/ins_uav_9_3.toml");
    let out = cellnav(&[
        "sim",
        "run",
        scenario.to_str().expect("utf-8"),
        "--runs",
        "1",
        "--json",
        "--out",
        dir.path().to_str().expect("utf-8"),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value = serde_json::from_str(&stdout(&out)).expect("JSON");
    let sol = doc["solutions"].as_array().expect("solutions");
    let names: Vec<&str> = sol.iter().filter_map(|s| s["name"].as_str()).collect();
    assert_eq!(names, ["INS only", "GPS-aided INS", "Cellular-aided INS"]);
    let final_m = |i: usize| sol[i]["metrics"]["final_3d_m"].as_f64().expect("number");
    assert!(final_m(0) > 100.0 && final_m(2) < 10.0, "{doc}");
    for f in ["ins_tracks.csv", "ins_towers.csv", "ins_tracks.png"] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    // --runs is refused for a regular scenario.
    let plain = root.join("scenarios/cdma_ground_5_4_2.toml");
    let out = cellnav(&["sim", "run", plain.to_str().expect("utf-8"), "--runs", "2"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("--runs"), "{}", stderr(&out));
}
