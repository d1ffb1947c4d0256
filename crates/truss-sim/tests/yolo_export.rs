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

/// The pick preset's simulation (640x480, overview and close-ups).
fn pick_sim() -> Simulation {
    Simulation::new(SimConfig::preset(Preset::Pick, 11)).unwrap()
}

#[test]
fn pose_labels_carry_the_truth_keypoints_of_the_labelled_fruit() {
    use truss_sim::yolo_pick::{PoseLabel, Task};
    let dir = temp_dir("yolo-pose");
    let s = pick_sim();
    let summary = s.export_yolo_task(&dir, Task::Pose, 1, 1, |_| {}).unwrap();
    assert_eq!(summary.images, s.plan().len() as u64);
    assert!(summary.labels[0] > 0 && summary.labels[1] > 0, "{summary:?}");
    let yaml = std::fs::read_to_string(dir.join(yolo::DATA_YAML)).unwrap();
    assert!(
        yaml.contains("kpt_shape: [5, 3]") && yaml.contains("flip_idx: [1, 0, 2, 4, 3]"),
        "{yaml}"
    );
    assert!(
        yaml.contains("0: fruit_mature") && yaml.contains("1: fruit_immature"),
        "{yaml}"
    );
    let k = s.camera().intrinsics;
    let (w, h) = (f64::from(k.width), f64::from(k.height));
    let mut checked = 0;
    for p in s.plan() {
        let text = std::fs::read_to_string(
            dir.join(yolo::LABELS_DIR)
                .join(format!("{}.txt", s.export_stem(p.index))),
        )
        .unwrap();
        let f = s.render(p);
        let truth = truss_sim::pick::pick_frame(s.scene(), &f.rendered, &k, p.camera_m(), p.index);
        for line in text.lines() {
            let l = PoseLabel::parse(line).unwrap();
            // The fruit is the one whose ground-truth box the label's is.
            let b = l.bbox.to_bbox(k.width, k.height);
            let o = f
                .objects
                .iter()
                .find(|o| {
                    o.class.is_fruit() && (o.bbox.x1 - b.x1).abs() < 0.01 && (o.bbox.y1 - b.y1).abs() < 0.01
                })
                .unwrap();
            assert_eq!(l.bbox.class_id, usize::from(o.class != Class::FruitMature));
            let row = truth.keypoints.iter().find(|r| r.fruit_id == o.id).unwrap();
            for (kp, t) in l.keypoints.iter().zip(&row.keypoints) {
                assert_eq!(kp.2, t.visibility);
                if t.visibility > 0 {
                    // Shares of the image to 6 decimals: within 0.001 px at 640x480.
                    assert!((f64::from(kp.0) * w - 0.5 - t.u).abs() < 1e-3, "{kp:?} vs {t:?}");
                    assert!((f64::from(kp.1) * h - 0.5 - t.v).abs() < 1e-3, "{kp:?} vs {t:?}");
                } else {
                    assert_eq!((kp.0, kp.1), (0.0, 0.0));
                }
            }
            checked += 1;
        }
    }
    assert_eq!(checked as u64, summary.labels[0] + summary.labels[1]);
}

#[test]
fn seg_labels_outline_each_fruits_pedicel_pixels() {
    use truss_sim::yolo_pick::Task;
    let dir = temp_dir("yolo-seg");
    let s = pick_sim();
    let summary = s.export_yolo_task(&dir, Task::Seg, 1, 1, |_| {}).unwrap();
    assert!(summary.labels[0] > 10, "{summary:?}");
    let yaml = std::fs::read_to_string(dir.join(yolo::DATA_YAML)).unwrap();
    assert!(yaml.contains("names:\n  0: pedicel"), "{yaml}");
    let k = s.camera().intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let (mut polygons, mut matched) = (0, 0);
    for p in s.plan() {
        let text = std::fs::read_to_string(
            dir.join(yolo::LABELS_DIR)
                .join(format!("{}.txt", s.export_stem(p.index))),
        )
        .unwrap();
        let f = s.render(p);
        let pedicels = f.pick.unwrap().pedicels;
        for line in text.lines() {
            let v: Vec<f64> = line
                .split_whitespace()
                .skip(1)
                .map(|x| x.parse().unwrap())
                .collect();
            assert!(
                line.starts_with("0 ") && v.len() >= 6 && v.len().is_multiple_of(2),
                "{line}"
            );
            let poly: Vec<(f64, f64)> = v
                .chunks(2)
                .map(|c| (c[0] * w as f64 - 0.5, c[1] * h as f64 - 0.5))
                .collect();
            // Pixels inside the polygon (even-odd rule at pixel centres) are mostly one fruit's pedicel.
            let inside = |x: f64, y: f64| {
                let mut c = false;
                for i in 0..poly.len() {
                    let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                    if (a.1 > y) != (b.1 > y) && x < a.0 + (y - a.1) / (b.1 - a.1) * (b.0 - a.0) {
                        c = !c;
                    }
                }
                c
            };
            let mut ids = std::collections::BTreeMap::<u16, usize>::new();
            let mut n = 0;
            for (i, &id) in pedicels.iter().enumerate() {
                if inside((i % w) as f64, (i / w) as f64) {
                    n += 1;
                    *ids.entry(id).or_default() += 1;
                }
            }
            let (&id, &most) = ids.iter().max_by_key(|e| e.1).unwrap();
            polygons += 1;
            matched += usize::from(id > 0 && most * 100 >= n * 85);
        }
    }
    assert_eq!(polygons as u64, summary.labels[0]);
    assert!(
        matched * 100 >= polygons * 95,
        "{matched} of {polygons} polygons cover one pedicel"
    );
}
