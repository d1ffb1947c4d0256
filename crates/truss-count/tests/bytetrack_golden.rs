//! truss-count's ByteTrack against `supervision` 0.26.1's on committed detections
//! (`tools/golden/bytetrack_golden.py` wrote `tests/data/bytetrack/golden_mot.txt`): both scored against the
//! fixture's ground truth, MOTA and IDF1 must agree within 0.005.

#![allow(clippy::unwrap_used, clippy::panic)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use truss_core::{BBox, RgbImage};
use truss_count::baselines::{BoxTracker, ByteTrackConfig, ByteTracker, ScoredBox, TrackerStep};
use truss_metrics::{GtObject, Hypothesis, MotEvaluator, MotMetrics};

/// The agreement the issue asks for.
const TOLERANCE: f64 = 0.005;
/// Two boxes are the same box at this IoU (the golden file rounds to 1/1000 px).
const SAME_BOX_IOU: f32 = 0.999;
/// Frames in the fixture.
const FRAMES: u64 = 300;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/bytetrack")
        .join(name)
}

/// frame (1-based) -> boxes with scores.
fn detections() -> BTreeMap<u64, Vec<ScoredBox>> {
    let text = std::fs::read_to_string(fixture("detections.txt")).unwrap();
    let mut out: BTreeMap<u64, Vec<ScoredBox>> = BTreeMap::new();
    for line in text.lines().skip(1) {
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        out.entry(f[0] as u64).or_default().push(ScoredBox {
            bbox: BBox::new(f[1] as f32, f[2] as f32, f[3] as f32, f[4] as f32),
            score: f[5] as f32,
        });
    }
    out
}

fn score(hyp: &BTreeMap<u64, Vec<Hypothesis>>) -> MotMetrics {
    let mut gt: BTreeMap<u64, Vec<GtObject>> = BTreeMap::new();
    for r in truss_io::read_mot(&fixture("gt.txt")).unwrap() {
        gt.entry(r.frame).or_default().push(GtObject {
            id: r.id,
            bbox: r.bbox,
            consider: r.mark > 0.0,
        });
    }
    let mut ev = MotEvaluator::new(truss_metrics::CLEAR_MOT_MIN_IOU);
    for frame in 1..=FRAMES {
        ev.update(
            gt.get(&frame).map_or(&[][..], Vec::as_slice),
            hyp.get(&frame).map_or(&[][..], Vec::as_slice),
        );
    }
    ev.result()
}

#[test]
fn bytetrack_matches_supervision_on_the_fixture() {
    // Ours, with the settings of the golden script.
    let mut tracker = ByteTracker::new(ByteTrackConfig {
        track_thresh: 0.5,
        track_buffer: 30,
        match_thresh: 0.8,
        ..ByteTrackConfig::default()
    });
    let dets = detections();
    let rgb = RgbImage::black(1, 1);
    let mut step = TrackerStep::default();
    let mut ours: BTreeMap<u64, Vec<Hypothesis>> = BTreeMap::new();
    for frame in 1..=FRAMES {
        step.clear();
        tracker.step(&rgb, dets.get(&frame).map_or(&[][..], Vec::as_slice), &mut step);
        ours.entry(frame)
            .or_default()
            .extend(step.reported.iter().map(|&(id, bbox)| Hypothesis { id, bbox }));
    }
    let mut golden: BTreeMap<u64, Vec<Hypothesis>> = BTreeMap::new();
    for r in truss_io::read_mot(&fixture("golden_mot.txt")).unwrap() {
        golden.entry(r.frame).or_default().push(Hypothesis {
            id: r.id,
            bbox: r.bbox,
        });
    }
    let (a, b) = (score(&ours), score(&golden));
    let boxes = |h: &BTreeMap<u64, Vec<Hypothesis>>| h.values().map(Vec::len).sum::<usize>();
    eprintln!(
        "ours: MOTA {:.4} IDF1 {:.4} ({} boxes, IDSW {}); supervision: MOTA {:.4} IDF1 {:.4} ({} boxes, IDSW {})",
        a.mota,
        a.idf1,
        boxes(&ours),
        a.idsw,
        b.mota,
        b.idf1,
        boxes(&golden),
        b.idsw
    );
    // The fixture must exercise the tracker: far from perfect and far from empty.
    assert!(b.gt > 400 && b.mota > 0.3 && b.mota < 0.99, "{b:?}");
    let (na, nb) = (boxes(&ours) as f64, boxes(&golden) as f64);
    assert!((na - nb).abs() <= 0.01 * nb, "boxes: ours {na}, supervision {nb}");
    // Box for box: the same Kalman boxes in the same frames (MOTA and IDF1 alone can hide a changed step).
    let same = golden
        .iter()
        .map(|(f, g)| {
            let o = ours.get(f).map_or(&[][..], Vec::as_slice);
            g.iter()
                .filter(|h| o.iter().any(|x| x.bbox.iou(&h.bbox) >= SAME_BOX_IOU))
                .count()
        })
        .sum::<usize>() as f64;
    assert!(same >= 0.99 * nb, "{same} of {nb} golden boxes reproduced");
    assert!(
        (a.mota - b.mota).abs() <= TOLERANCE,
        "MOTA: ours {}, supervision {}",
        a.mota,
        b.mota
    );
    assert!(
        (a.idf1 - b.idf1).abs() <= TOLERANCE,
        "IDF1: ours {}, supervision {}",
        a.idf1,
        b.idf1
    );
}
