//! truss-metrics against py-motmetrics on a committed fixture (tools/golden/mot_golden.py).

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use std::collections::BTreeMap;
use std::path::PathBuf;

use truss_metrics::{GtObject, Hypothesis, MotEvaluator};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/mot")
        .join(name)
}

fn golden(key: &str) -> f64 {
    let text = std::fs::read_to_string(fixture("golden.json")).unwrap();
    let at = text
        .find(&format!("\"{key}\":"))
        .unwrap_or_else(|| panic!("{key} missing from golden.json"));
    let rest = &text[at + key.len() + 3..];
    rest[..rest.find([',', '\n', '}']).unwrap()]
        .trim()
        .parse()
        .unwrap()
}

#[test]
fn clear_mot_and_idf1_equal_py_motmetrics() {
    let mut frames: BTreeMap<u64, (Vec<GtObject>, Vec<Hypothesis>)> = BTreeMap::new();
    for (file, is_gt) in [("gt.txt", true), ("hyp.txt", false)] {
        for r in truss_io::read_mot(&fixture(file)).unwrap() {
            let e = frames.entry(r.frame).or_default();
            if is_gt {
                e.0.push(GtObject {
                    id: r.id,
                    bbox: r.bbox,
                    consider: true,
                });
            } else {
                e.1.push(Hypothesis {
                    id: r.id,
                    bbox: r.bbox,
                });
            }
        }
    }
    let mut ev = MotEvaluator::new(truss_metrics::CLEAR_MOT_MIN_IOU);
    for (gt, hyp) in frames.values() {
        ev.update(gt, hyp);
    }
    let m = ev.result();
    let counts = [
        (m.frames as f64, "num_frames"),
        (m.gt as f64, "num_objects"),
        (m.matches as f64, "num_matches"),
        (m.fp as f64, "num_false_positives"),
        (m.fn_ as f64, "num_misses"),
        (m.idsw as f64, "num_switches"),
    ];
    for (ours, key) in counts {
        assert_eq!(ours, golden(key), "{key}");
    }
    for (ours, key) in [(m.mota, "mota"), (m.motp, "motp"), (m.idf1, "idf1")] {
        assert!(
            (ours - golden(key)).abs() < 1e-6,
            "{key}: ours {ours}, py-motmetrics {}",
            golden(key)
        );
    }
}
