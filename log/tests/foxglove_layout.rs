//! The Foxglove layout of the repository (`docs/foxglove/adrc-loop.json`) against the layout
//! format Foxglove imports (`configById` keyed `Type!id`, a `layout` tree of splits with
//! `direction`, `first`, `second`, `splitPercentage`, Tab panels holding such trees) and
//! against `run.mcap`: every plotted message path names a topic the export writes, a field of
//! that topic's schema and, for an array, an index within it.

use std::collections::BTreeSet;
use std::path::PathBuf;

use serde_json::Value;

fn layout() -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/foxglove/adrc-loop.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("the layout is JSON")
}

/// The panel ids of a layout tree (a panel id, or a split of two trees).
fn panels(node: &Value, out: &mut Vec<String>) {
    match node {
        Value::String(id) => out.push(id.clone()),
        Value::Object(o) => {
            let dir = o["direction"].as_str().expect("a split's direction");
            assert!(dir == "row" || dir == "column", "{node}");
            let pct = o["splitPercentage"].as_f64().expect("a split's percentage");
            assert!(pct > 0.0 && pct < 100.0, "{node}");
            panels(&o["first"], out);
            panels(&o["second"], out);
        }
        _ => panic!("not a layout tree: {node}"),
    }
}

/// `/topic.field[3]` → (`/topic`, `field`, Some(3)).
fn parse_path(path: &str) -> (String, String, Option<usize>) {
    let (topic, rest) = path
        .split_once('.')
        .unwrap_or_else(|| panic!("{path}: no field"));
    let (field, index) = match rest.split_once('[') {
        Some((f, i)) => (
            f.to_string(),
            Some(i.trim_end_matches(']').parse().expect("an index")),
        ),
        None => (rest.to_string(), None),
    };
    (topic.to_string(), field, index)
}

#[test]
fn the_layout_is_an_importable_tree_of_known_panels() {
    let l = layout();
    for key in [
        "configById",
        "globalVariables",
        "userNodes",
        "playbackConfig",
        "layout",
    ] {
        assert!(l.get(key).is_some(), "no {key}");
    }
    let config = l["configById"].as_object().unwrap();
    let mut placed = Vec::new();
    panels(&l["layout"], &mut placed);
    let mut i = 0;
    while i < placed.len() {
        let id = placed[i].clone();
        if id.starts_with("Tab!") {
            for tab in config[id.as_str()]["tabs"].as_array().expect("tabs") {
                assert!(tab["title"].is_string(), "{tab}");
                panels(&tab["layout"], &mut placed);
            }
        }
        i += 1;
    }
    let unique: BTreeSet<&String> = placed.iter().collect();
    assert_eq!(
        unique.len(),
        placed.len(),
        "a panel placed twice: {placed:?}"
    );
    let configured: BTreeSet<&String> = config.keys().collect();
    assert_eq!(unique, configured, "placed panels = configured panels");
    for id in configured {
        let kind = id.split('!').next().unwrap();
        assert!(
            ["Plot", "3D", "RawMessages", "Tab"].contains(&kind) && id.contains('!'),
            "{id}"
        );
    }
}

#[test]
fn every_plotted_path_is_a_field_of_the_mcap_export() {
    let l = layout();
    let channels = adrc_log::mcap::channels();
    let schema_of = |topic: &str| {
        channels
            .iter()
            .find(|(t, _)| *t == topic)
            .map(|(_, (_, s))| s.clone())
            .unwrap_or_else(|| panic!("{topic}: not a topic of run.mcap"))
    };
    let mut plotted = BTreeSet::new();
    for (id, panel) in l["configById"].as_object().unwrap() {
        if id.starts_with("RawMessages!") {
            schema_of(panel["topicPath"].as_str().unwrap());
        }
        if !id.starts_with("Plot!") {
            continue;
        }
        assert_eq!(panel["xAxisVal"], "timestamp", "{id}");
        for p in panel["paths"].as_array().expect("paths") {
            assert_eq!(p["enabled"], true, "{id}");
            assert!(p["timestampMethod"].is_string(), "{id}");
            let value = p["value"].as_str().unwrap();
            let (topic, field, index) = parse_path(value);
            let schema = schema_of(&topic);
            let prop = &schema["properties"][field.as_str()];
            assert!(
                prop.is_object(),
                "{id}: {value}: no field {field} in {topic}"
            );
            match index {
                Some(i) => {
                    assert_eq!(prop["type"], "array", "{value}");
                    assert!((i as u64) < prop["maxItems"].as_u64().unwrap(), "{value}");
                }
                None => {
                    let t = prop["type"].to_string();
                    assert!(
                        t.contains("number") || t.contains("integer"),
                        "{value}: {t}"
                    );
                }
            }
            plotted.insert(value.to_string());
        }
    }
    // The paper's figures: q0 and q_d0, the error, omega, the disturbances and their
    // estimate, each axis's torque between its bounds; and the latency.
    for want in [
        "/state.q[0]",
        "/reference.q_d[0]",
        "/error.q_err[3]",
        "/state.omega_rad_s[0]",
        "/error.omega_e_rad_s[2]",
        "/disturbance.zeta_nm[2]",
        "/estimate.zeta_hat_nm[2]",
        "/disturbance.disturbance_nm[1]",
        "/torque.torque_nm[2]",
        "/torque.bound_nm[2]",
        "/torque.neg_bound_nm[2]",
        "/timing.loop_latency_ns",
        "/timing.tick_lateness_ns",
    ] {
        assert!(plotted.contains(want), "{want} is not plotted");
    }
}
