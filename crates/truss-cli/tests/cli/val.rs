//! `truss val` as a user runs it: on a tiny dataset `truss sim --export-yolo` writes (its `data.yaml`
//! names the classes), scored with the colour detector and with detections made here from the labels
//! themselves (so the figures are known exactly); broken inputs give one-line errors. On the real
//! photos of `../shared/data` (skipped when absent) the bundled model's figures stay where they were
//! measured.

#![allow(clippy::unwrap_used, clippy::panic)] // tests fail loudly on broken fixtures

use std::fmt::Write as _;
use std::path::Path;

use serde_json::Value;

use crate::common::{temp_dir, truss};

/// A two-image dataset exported by the simulator: `DIR/images`, `DIR/labels`, `DIR/data.yaml`.
fn dataset(name: &str) -> std::path::PathBuf {
    let dir = temp_dir(name);
    let o = truss(&[
        "sim",
        "--length-m",
        "0.2",
        "--width",
        "320",
        "--height",
        "180",
        "--export-yolo",
        dir.to_str().unwrap(),
        "--export-every",
        "5",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir
}

/// A detections file (`truss detect`'s columns) holding every label of `labels` as a detection scoring
/// 0.9 (frame = the image's position in name order), except the labels `drop` names as (frame, line).
fn detections_from_labels(dir: &Path, drop: Option<(usize, usize)>) -> (String, usize) {
    let names = ["truss", "fruit_mature", "fruit_immature"];
    let (w, h) = (320.0, 180.0);
    let mut stems: Vec<_> = std::fs::read_dir(dir.join("images"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    stems.sort();
    let mut csv = String::from("frame,class,score,x1,y1,x2,y2\n");
    let mut kept = 0;
    for (frame, image) in stems.iter().enumerate() {
        let label = dir
            .join("labels")
            .join(image.file_stem().unwrap())
            .with_extension("txt");
        for (line, text) in std::fs::read_to_string(label).unwrap().lines().enumerate() {
            let f: Vec<f64> = text.split_whitespace().map(|v| v.parse().unwrap()).collect();
            if f.is_empty() || drop == Some((frame, line)) {
                continue;
            }
            let (cx, cy, bw, bh) = (f[1] * w - 0.5, f[2] * h - 0.5, f[3] * w, f[4] * h);
            writeln!(
                csv,
                "{frame},{},0.9,{:.4},{:.4},{:.4},{:.4}",
                names[f[0] as usize],
                cx - bw / 2.0,
                cy - bh / 2.0,
                cx + bw / 2.0,
                cy + bh / 2.0
            )
            .unwrap();
            kept += 1;
        }
    }
    (csv, kept)
}

/// The labels of `dir` as a COCO ground-truth file, its images listed in reverse name order (so `truss
/// val` must find each image's frame by name); every label is kept.
fn coco_from_labels(dir: &Path) -> String {
    let names = ["truss", "fruit_mature", "fruit_immature"];
    let (w, h) = (320.0, 180.0);
    let mut stems: Vec<_> = std::fs::read_dir(dir.join("images"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    stems.sort();
    let (mut images, mut annotations) = (Vec::new(), Vec::new());
    for (id, image) in stems.iter().enumerate().rev() {
        images.push(
            serde_json::json!({"id": id + 10, "file_name": image.file_name().unwrap().to_str(),
            "width": 320, "height": 180}),
        );
        let label = dir
            .join("labels")
            .join(image.file_stem().unwrap())
            .with_extension("txt");
        for text in std::fs::read_to_string(label).unwrap().lines() {
            let f: Vec<f64> = text.split_whitespace().map(|v| v.parse().unwrap()).collect();
            if f.is_empty() {
                continue;
            }
            let (bw, bh) = (f[3] * w, f[4] * h);
            annotations.push(
                serde_json::json!({"id": annotations.len() + 1, "image_id": id + 10,
                "category_id": f[0] as usize + 1, "bbox": [f[1] * w - bw / 2.0, f[2] * h - bh / 2.0, bw, bh],
                "iscrowd": 0}),
            );
        }
    }
    let categories: Vec<Value> = names
        .iter()
        .enumerate()
        .map(|(i, n)| serde_json::json!({"id": i + 1, "name": n}))
        .collect();
    serde_json::json!({"images": images, "annotations": annotations, "categories": categories}).to_string()
}

fn val(args: &[&str]) -> (bool, String, String) {
    let o = truss(&[&["val"][..], args].concat());
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (o.status.success(), text(&o.stdout), text(&o.stderr))
}

#[test]
fn val_scores_a_simulated_export_with_exact_figures() {
    let dir = dataset("val");
    let (images, labels) = (dir.join("images"), dir.join("labels"));
    let (images, labels) = (images.to_str().unwrap(), labels.to_str().unwrap());

    // The colour detector: the JSON has the keys users script against.
    let (ok, out, err) = val(&[images, "--labels", labels, "--detector", "color", "--json"]);
    assert!(ok, "{err}");
    let j: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["images"], 2);
    for key in ["ap50", "ap50_95", "precision", "recall"] {
        assert!(j["agnostic"][key].is_number(), "agnostic {key}: {out}");
        for class in ["truss", "fruit_mature", "fruit_immature"] {
            assert!(!j["classes"][class][key].is_null(), "{class} {key}: {out}");
        }
    }

    // The labels themselves as detections: everything found, AP 1.
    let (csv, n) = detections_from_labels(&dir, None);
    assert!(n > 5, "too few labels to test with: {n}");
    let all = dir.join("all.csv");
    std::fs::write(&all, csv).unwrap();
    let spec = format!("file:{}", all.display());
    let (ok, out, err) = val(&[images, "--labels", labels, "--detector", &spec, "--json"]);
    assert!(ok, "{err}");
    let j: Value = serde_json::from_str(&out).unwrap();
    for key in ["ap50", "ap50_95", "precision", "recall"] {
        let v = j["agnostic"][key].as_f64().unwrap();
        assert!((v - 1.0).abs() < 1e-9, "agnostic {key} {v}");
    }

    // One label left out: recall (n - 1) / n over all classes, and a miss image written.
    let (csv, kept) = detections_from_labels(&dir, Some((0, 0)));
    assert_eq!(kept, n - 1);
    let some = dir.join("some.csv");
    std::fs::write(&some, csv).unwrap();
    let spec = format!("file:{}", some.display());
    let out_dir = dir.join("val-out");
    let o = out_dir.to_str().unwrap();
    let (ok, out, err) = val(&[
        images,
        "--labels",
        labels,
        "--detector",
        &spec,
        "--json",
        "--out",
        o,
    ]);
    assert!(ok, "{err}");
    let j: Value = serde_json::from_str(&out).unwrap();
    let recall = j["agnostic"]["recall"].as_f64().unwrap();
    assert!(
        (recall - (n - 1) as f64 / n as f64).abs() < 1e-9,
        "recall {recall}, n {n}"
    );
    assert_eq!(j["agnostic"]["precision"].as_f64(), Some(1.0));
    assert_eq!(j["miss_images"], 1);
    assert_eq!(std::fs::read_dir(out_dir.join("misses")).unwrap().count(), 1);
    assert!(out_dir.join("val.json").is_file());

    // The same labels as a COCO file give the same figures.
    let coco = dir.join("gt.json");
    std::fs::write(&coco, coco_from_labels(&dir)).unwrap();
    let (ok, out, err) = val(&[
        images,
        "--labels",
        coco.to_str().unwrap(),
        "--detector",
        &spec,
        "--json",
    ]);
    assert!(ok, "{err}");
    let c: Value = serde_json::from_str(&out).unwrap();
    let recall = c["agnostic"]["recall"].as_f64().unwrap();
    assert!(
        (recall - (n - 1) as f64 / n as f64).abs() < 1e-9,
        "COCO recall {recall}, n {n}"
    );
    assert_eq!(c["classes"], j["classes"], "COCO and YOLO labels disagree");

    // The table names the classes.
    let (ok, out, err) = val(&[images, "--labels", labels, "--detector", &spec]);
    assert!(
        ok && out.contains("fruit_immature") && out.contains("AP50-95"),
        "{out}{err}"
    );
}

#[test]
fn val_refuses_broken_inputs_in_one_line() {
    let dir = dataset("val-bad");
    let (images, labels) = (dir.join("images"), dir.join("labels"));
    let (images, labels) = (images.to_str().unwrap(), labels.to_str().unwrap());
    let missing = dir.join("nope");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let bad_line = dir.join("bad-line");
    let bad_class = dir.join("bad-class");
    for (d, extra) in [
        (&bad_line, "1 0.5 0.5 0.1\n"),
        (&bad_class, "7 0.5 0.5 0.1 0.1\n"),
    ] {
        std::fs::create_dir_all(d).unwrap();
        for e in std::fs::read_dir(labels).unwrap() {
            let p = e.unwrap().path();
            let text = std::fs::read_to_string(&p).unwrap() + extra;
            std::fs::write(d.join(p.file_name().unwrap()), text).unwrap();
        }
    }
    let names = "--label-names=truss,fruit_mature,fruit_immature";
    let cases: [(&[&str], &str); 6] = [
        (&[images, "--labels", missing.to_str().unwrap()], "no such folder"),
        (
            &[images, "--labels", bad_line.to_str().unwrap(), names],
            "expected 5 fields",
        ),
        (
            &[images, "--labels", bad_class.to_str().unwrap(), names],
            "class 7 is outside the 3 label names",
        ),
        (
            &[images, "--labels", labels, "--map", "fruit_ripe=fruit_mature"],
            "no class \"fruit_ripe\"",
        ),
        (
            &[images, "--labels", labels, "--map", "fruit_mature=red"],
            "the labels have no class \"red\"",
        ),
        (
            &[empty.to_str().unwrap(), "--labels", labels],
            "no images to score",
        ),
    ];
    for (args, says) in cases {
        let (ok, _, err) = val(&[args, &["--detector", "color"][..]].concat());
        assert!(!ok, "{args:?} was accepted");
        assert!(err.contains(says), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    }
}

/// The real photos' figures (docs/detect.md), at `--conf 0.01` with fruit_immature = green and
/// fruit_mature = red: (detector, agnostic AP50, red AP50, green AP50). The bundled model was trained on
/// these 48 photos, so its figures are no held-out estimate (that is the cross-validation in
/// models/MODEL_CARD.md); they pin the bundled bytes and the scoring.
const REAL_FIGURES: [(&str, f64, f64, f64); 2] =
    [("yolo", 0.935, 0.929, 0.913), ("color", 0.068, 0.087, 0.004)];

/// How far a figure may move before the test calls it a change: the third decimal's rounding.
const REAL_TOLERANCE: f64 = 0.001;

#[test]
fn val_on_the_real_photos_gives_the_documented_figures() {
    let Some(d) = crate::common::data("tomato-plant-factory") else {
        return;
    };
    let (images, labels) = (d.join("images"), d.join("labels_yolo"));
    for (detector, any, red, green) in REAL_FIGURES {
        let (ok, out, err) = val(&[
            images.to_str().unwrap(),
            "--labels",
            labels.to_str().unwrap(),
            "--label-names",
            "green,red",
            "--map",
            "fruit_immature=green,fruit_mature=red",
            "--conf",
            "0.01",
            "--detector",
            detector,
            "--json",
        ]);
        assert!(ok, "{err}");
        assert!(err.contains("ignored: truss"), "{err}");
        let j: Value = serde_json::from_str(&out).unwrap();
        assert_eq!(j["images"], 48);
        for (what, v, expected) in [
            ("any", &j["agnostic"], any),
            ("red", &j["classes"]["red"], red),
            ("green", &j["classes"]["green"], green),
        ] {
            let ap = v["ap50"].as_f64().unwrap();
            assert!(
                (ap - expected).abs() <= REAL_TOLERANCE,
                "{detector} {what} AP50 {ap}, documented {expected}"
            );
        }
    }
}
