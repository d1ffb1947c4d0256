//! Every message of the rosbag2 fixtures (`../shared/data/ros2-bags/`, written by ROS 2's own rosbag2)
//! decoded by truss-ros and compared field by field with the Python `rosbags` package's reading of the
//! same files (`tests/fixtures/ros2_bags_golden.json`, from `tools/golden/ros2_bags.py`).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests fail loudly on broken fixtures

use std::path::PathBuf;

use serde_json::Value as J;
use truss_ros::Recording;

const GOLDEN: &str = include_str!("fixtures/ros2_bags_golden.json");

fn data_dir() -> Option<PathBuf> {
    let root = std::env::var_os("TRUSS_DATA").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        PathBuf::from,
    );
    let dir = root.join("ros2-bags");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("skipping: {} not found (set TRUSS_DATA)", dir.display());
        None
    }
}

/// JSON equality, numbers by value. rosbags reads ROS 2 `byte` as int8, the ROS 2 spec (and truss) as an
/// octet: a negative golden value `g` matches `g + 256`. Returns how many such byte values matched.
fn same(ours: &J, golden: &J, path: &str) -> Result<usize, String> {
    match (ours, golden) {
        (J::Number(a), J::Number(b)) => {
            if a.as_f64() == b.as_f64() && a.as_i64() == b.as_i64() && a.as_u64() == b.as_u64() {
                return Ok(0);
            }
            match (a.as_u64(), b.as_i64()) {
                (Some(u), Some(g)) if (-128..0).contains(&g) && i64::try_from(u) == Ok(g + 256) => Ok(1),
                _ => Err(format!("{path}: {a} != {b}")),
            }
        }
        (J::Array(a), J::Array(b)) => {
            if a.len() != b.len() {
                return Err(format!("{path}: {} elements != {}", a.len(), b.len()));
            }
            a.iter()
                .zip(b)
                .enumerate()
                .try_fold(0, |n, (i, (x, y))| Ok(n + same(x, y, &format!("{path}[{i}]"))?))
        }
        (J::Object(a), J::Object(b)) => {
            let mut ka: Vec<_> = a.keys().collect();
            let mut kb: Vec<_> = b.keys().collect();
            ka.sort();
            kb.sort();
            if ka != kb {
                return Err(format!("{path}: fields {ka:?} != {kb:?}"));
            }
            a.iter()
                .try_fold(0, |n, (k, v)| Ok(n + same(v, &b[k], &format!("{path}.{k}"))?))
        }
        _ if ours == golden => Ok(0),
        _ => Err(format!("{path}: {ours} != {golden}")),
    }
}

fn mcap_twin_definitions(dir: &std::path::Path, bag: &str) -> Vec<(String, String)> {
    let twin = dir.join(bag.replace("sqlite3-", "mcap-"));
    let rec = Recording::open(&twin).unwrap();
    rec.connections()
        .iter()
        .map(|c| {
            (
                c.msgtype.clone(),
                rec.definition(c.id).unwrap_or_default().to_owned(),
            )
        })
        .collect()
}

#[test]
fn every_rosbag2_fixture_message_decodes_as_rosbags_reads_it() {
    let Some(dir) = data_dir() else { return };
    let golden: J = serde_json::from_str(GOLDEN).unwrap();
    let mut total = 0;
    let mut bytes_as_octets = 0;
    for (bag, expected) in golden.as_object().unwrap() {
        let expected = expected.as_array().unwrap();
        let mut rec = Recording::open(dir.join(bag)).unwrap();
        if bag.starts_with("sqlite3-") {
            for (ty, text) in mcap_twin_definitions(&dir, bag) {
                rec.use_definition(&ty, &text).unwrap();
            }
        }
        let mut seen = 0;
        while let Some((m, index)) = rec.next_message().unwrap() {
            let c = rec.connections()[m.connection].clone();
            let want = expected
                .iter()
                .find(|e| e["topic"] == c.topic.as_str() && e["index"] == index)
                .unwrap_or_else(|| panic!("{bag}: {} message {index} is not in the golden file", c.topic));
            assert_eq!(want["type"], c.msgtype.as_str(), "{bag} {}", c.topic);
            assert_eq!(want["log_time_ns"], m.log_time_ns, "{bag} {} {index}", c.topic);
            let value = rec.decode(&m, index).unwrap().to_json();
            bytes_as_octets += same(&value, &want["value"], &format!("{bag}{}[{index}]", c.topic))
                .unwrap_or_else(|e| panic!("{e}"));
            seen += 1;
        }
        assert_eq!(seen, expected.len(), "{bag}: messages read");
        total += seen;
    }
    assert_eq!(
        total,
        golden
            .as_object()
            .unwrap()
            .values()
            .map(|v| v.as_array().unwrap().len())
            .sum::<usize>()
    );
    eprintln!("{total} messages equal to rosbags' reading ({bytes_as_octets} `byte` values read as octets)");
}

/// sqlite3-talker's own `message_definitions` table holds one line per type (`uint8 level` for
/// rcl_interfaces/msg/Log): its messages do not fit, and decoding says so with topic and index.
#[test]
fn a_stored_definition_that_does_not_fit_is_an_error_naming_topic_and_index() {
    let Some(dir) = data_dir() else { return };
    let mut rec = Recording::open(dir.join("sqlite3-talker")).unwrap();
    let mut errors = Vec::new();
    while let Some((m, index)) = rec.next_message().unwrap() {
        if let Err(e) = rec.decode(&m, index) {
            errors.push(e.to_string());
        }
    }
    assert_eq!(errors.len(), 10, "{errors:?}");
    assert!(
        errors[0].starts_with("topic /rosout message 0: "),
        "{}",
        errors[0]
    );
    assert!(
        errors[9].starts_with("topic /rosout message 9: "),
        "{}",
        errors[9]
    );
}
