//! `Simulation::export_yolo` against the simulator's own ground truth: the written labels decode back to the
//! boxes of `render` (the same objects the oracle detector sees), frames are the chosen ones, and exports of
//! several lightings share one folder.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use std::path::PathBuf;

use truss_core::Class;
use truss_sim::yolo::{self, YoloLabel};
use truss_sim::{LightingPreset, Preset, SimConfig, Simulation};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("truss-sim-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn sim(lighting: LightingPreset) -> Simulation {
    let mut c = SimConfig::preset(Preset::RowShort, 21).with_size(640, 360);
    c.lighting = lighting;
    c.length_m = 0.3;
    Simulation::new(c).unwrap()
}

fn read_labels(path: &std::path::Path) -> Vec<YoloLabel> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| YoloLabel::parse(l).unwrap())
        .collect()
}

#[test]
fn labels_decode_to_the_ground_truth_boxes_of_the_exported_frames() {
    let dir = temp_dir("yolo");
    let (every, shrink) = (4, 2);
    let s = sim(LightingPreset::Noon);
    let summary = s.export_yolo(&dir, every, shrink, |_| {}).unwrap();
    let chosen: Vec<_> = s.plan().iter().step_by(every).collect();
    assert_eq!(summary.images, chosen.len() as u64);
    assert!(summary.labels.iter().all(|&n| n > 0), "{summary:?}");
    let (w, h) = (640 / shrink, 360 / shrink);
    let mut checked = 0;
    for p in &chosen {
        let stem = s.export_stem(p.index);
        let img = dir.join(yolo::IMAGES_DIR).join(format!("{stem}.png"));
        let (iw, ih) = image_size(&img);
        assert_eq!((iw, ih), (w, h), "{}", img.display());
        let labels = read_labels(&dir.join(yolo::LABELS_DIR).join(format!("{stem}.txt")));
        let ignored = read_labels(&dir.join(yolo::IGNORE_DIR).join(format!("{stem}.txt")));
        let objects = s.render(p).objects;
        assert_eq!(labels.len() + ignored.len(), objects.len());
        // Every demanded object is in the labels, at its ground-truth box (to the file's 6 decimals).
        let demanded: Vec<_> = objects
            .iter()
            .filter(|o| {
                let vis = if o.class.is_fruit() {
                    yolo::MIN_FRUIT_VISIBILITY
                } else {
                    yolo::MIN_TRUSS_VISIBILITY
                };
                let min = yolo::MIN_BOX_PX * 2.0;
                o.visibility >= vis && o.bbox.x2 - o.bbox.x1 >= min && o.bbox.y2 - o.bbox.y1 >= min
            })
            .collect();
        assert_eq!(labels.len(), demanded.len());
        for (o, l) in demanded.iter().zip(&labels) {
            assert_eq!(l.class(), Some(o.class));
            let b = l.to_bbox(640, 360);
            for (a, e) in [
                (b.x1, o.bbox.x1),
                (b.y1, o.bbox.y1),
                (b.x2, o.bbox.x2),
                (b.y2, o.bbox.y2),
            ] {
                assert!((a - e).abs() < 0.01, "frame {}: {a} vs {e}", p.index);
            }
            checked += 1;
        }
    }
    assert!(checked > 20, "only {checked} boxes checked");
    // A second lighting appends under other names.
    let before = std::fs::read_dir(dir.join(yolo::IMAGES_DIR)).unwrap().count();
    sim(LightingPreset::Evening)
        .export_yolo(&dir, every, shrink, |_| {})
        .unwrap();
    let after = std::fs::read_dir(dir.join(yolo::IMAGES_DIR)).unwrap().count();
    assert_eq!(after, 2 * before);
    let yaml = std::fs::read_to_string(dir.join(yolo::DATA_YAML)).unwrap();
    for (i, c) in Class::ALL.iter().enumerate() {
        assert!(yaml.contains(&format!("{i}: {}", c.name())), "{yaml}");
    }
    assert!(s.export_yolo(&dir, 0, 1, |_| {}).is_err());
}

/// Width and height from a PNG's IHDR chunk.
fn image_size(path: &std::path::Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}
