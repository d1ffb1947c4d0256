//! `truss detect` and `--detector yolo` as a user runs them, on the decoder's committed fixture models
//! (crates/truss-detect/tests/fixtures/yolo) and the bundled model.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use crate::common::{temp_dir, truss, yolo_fixture};

use std::path::Path;
use std::process::Output;

/// `--detector yolo:FIXTURE`.
fn yolo(name: &str) -> String {
    format!("yolo:{}", yolo_fixture(name))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn rows(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(str::to_owned)
        .collect()
}

#[test]
fn detect_writes_detections_objects_and_annotations() {
    let out = temp_dir("image");
    let o = truss(&[
        "detect",
        &yolo_fixture("wide.png"),
        "--detector",
        &yolo("detect.onnx"),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The golden file's decoding of this model on this image has 14 objects, all of truss classes.
    let objects = rows(&out.join("objects.csv"));
    let detections = rows(&out.join("detections.csv"));
    assert_eq!(objects.len(), 14, "{objects:?}");
    assert_eq!(detections.len(), 14);
    for d in &detections {
        let class = d.split(',').nth(1).unwrap();
        assert!(
            ["truss", "fruit_mature", "fruit_immature"].contains(&class),
            "{d}"
        );
    }
    assert!(out.join("annotated/000000.png").is_file());
    // The detections are the file `truss count --detector file:` reads.
    let header = std::fs::read_to_string(out.join("detections.csv")).unwrap();
    assert!(header.starts_with("frame,class,score,x1,y1,x2,y2\n"));
}

#[test]
fn detect_on_a_folder_with_the_bundled_model_lists_its_images() {
    let dir = temp_dir("folder-in");
    std::fs::create_dir_all(&dir).unwrap();
    for name in ["wide.png", "tall.png"] {
        std::fs::copy(yolo_fixture(name), dir.join(name)).unwrap();
    }
    let out = temp_dir("folder-out");
    let o = truss(&["detect", dir.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let images = rows(&out.join("images.csv"));
    assert_eq!(images.len(), 2);
    assert!(
        images[0].starts_with("0,") && images[0].ends_with("tall.png"),
        "{images:?}"
    );
    assert!(out.join("annotated/000001.png").is_file());
}

#[test]
fn detect_refuses_bad_models_in_one_line() {
    let out = temp_dir("detect-bad");
    // The model sits outside the output folder (a folder holding it is not truss detect's to write into).
    let models = temp_dir("detect-bad-models");
    std::fs::create_dir_all(&models).unwrap();
    let text_file = models.join("model.onnx");
    std::fs::write(&text_file, "not a model at all, just some text\n").unwrap();
    for (model, says) in [
        (text_file.to_str().unwrap().to_owned(), "is not an ONNX model"),
        (yolo_fixture("unsupported.onnx"), "truss decodes"),
    ] {
        let o = truss(&[
            "detect",
            &yolo_fixture("wide.png"),
            "--detector",
            &format!("yolo:{model}"),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = stderr(&o);
        assert!(!o.status.success() && err.contains(says), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    let o = truss(&[
        "detect",
        "no/such/input.png",
        "--detector",
        &yolo("detect.onnx"),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("neither an image"),
        "{}",
        stderr(&o)
    );
    #[cfg(not(feature = "ort"))]
    {
        let o = truss(&["detect", &yolo_fixture("wide.png"), "--detector", "yolo-ort"]);
        assert!(
            !o.status.success() && stderr(&o).contains("--features ort"),
            "{}",
            stderr(&o)
        );
    }
    // Only YOLO models run here; an unknown detector is refused listing the grammar.
    for (spec, says) in [
        ("color", "truss detect runs YOLO models"),
        (
            "oracle:seed=2",
            "--detector oracle: truss detect runs YOLO models",
        ),
        (
            "magic",
            "expected color[:KEY=VALUE,...], oracle[:KEY=VALUE,...], file:PATH",
        ),
    ] {
        let o = truss(&["detect", &yolo_fixture("wide.png"), "--detector", spec]);
        assert!(
            !o.status.success() && stderr(&o).contains(says),
            "{spec}: {}",
            stderr(&o)
        );
    }
}

#[test]
fn model_and_runtime_are_hidden_aliases_of_detector() {
    let image = yolo_fixture("wide.png");
    let run = |name: &str, flags: &[&str]| {
        let out = temp_dir(name);
        let mut args = vec!["detect", &image, "--out", out.to_str().unwrap()];
        args.extend_from_slice(flags);
        let o = truss(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read_to_string(out.join("objects.csv")).unwrap()
    };
    let model = yolo_fixture("detect.onnx");
    let spec = yolo("detect.onnx");
    assert_eq!(
        run("alias-model", &["--model", &model, "--runtime", "tract"]),
        run("alias-spec", &["--detector", &spec])
    );
    let o = truss(&[
        "detect",
        &yolo_fixture("wide.png"),
        "--detector",
        &spec,
        "--model",
        &model,
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("cannot be used with"),
        "{}",
        stderr(&o)
    );
    let help = String::from_utf8_lossy(&truss(&["detect", "--help"]).stdout).into_owned();
    assert!(help.contains("--detector") && !help.contains("--model"), "{help}");
    assert!(!help.contains("what `truss count` decodes with"), "{help}");
}

#[test]
fn count_runs_a_yolo_model_on_a_simulated_row() {
    let run = temp_dir("run");
    let o = truss(&[
        "sim",
        "--seed",
        "5",
        "--length-m",
        "1.0",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = temp_dir("count");
    let o = truss(&[
        "count",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--detector",
        "yolo",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"detector\": \"yolo\""), "{summary}");
    // A metre of row holds trusses; the bundled model must find some of them.
    let tuples = rows(&out.join("tuples.csv"));
    assert!(!tuples.is_empty(), "no truss counted on a simulated metre");
}

/// Objects per class in a detections.csv.
fn per_class(path: &Path) -> std::collections::BTreeMap<String, usize> {
    let mut n = std::collections::BTreeMap::new();
    for r in rows(path) {
        *n.entry(r.split(',').nth(1).unwrap().to_owned()).or_default() += 1;
    }
    n
}

/// Detections per class of the fixture model on `wide.png`, with `extra` flags, written under `name`.
fn detections_per_class(name: &str, extra: &[&str]) -> std::collections::BTreeMap<String, usize> {
    let (image, model) = (yolo_fixture("wide.png"), yolo("detect.onnx"));
    let out = temp_dir(name);
    let mut args = vec!["detect", &image, "--detector", &model];
    args.extend_from_slice(extra);
    let o = truss(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    per_class(&out.join("detections.csv"))
}

#[test]
fn class_iou_sets_one_classes_nms_and_refuses_unknown_names() {
    let (image, model) = (yolo_fixture("wide.png"), yolo("detect.onnx"));
    let default = detections_per_class("iou-default", &[]);
    // No NMS for any class but trusses, which keep the default IoU.
    let open = detections_per_class("iou-open", &["--iou", "1", "--class-iou", "truss=0.45"]);
    assert_eq!(open.get("truss"), default.get("truss"), "{open:?} vs {default:?}");
    let fruit = |m: &std::collections::BTreeMap<String, usize>| {
        m.iter()
            .filter(|(k, _)| k.as_str() != "truss")
            .map(|(_, v)| v)
            .sum::<usize>()
    };
    assert!(fruit(&open) > fruit(&default), "{open:?} vs {default:?}");
    let o = truss(&[
        "detect",
        &image,
        "--detector",
        &model,
        "--class-iou",
        "stem=0.5",
        "--out",
        temp_dir("iou-bad").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("no class \"stem\"") && stderr(&o).contains("truss"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn confident_iou_loosens_nms_for_high_scores_only() {
    let (image, model) = (yolo_fixture("wide.png"), yolo("detect.onnx"));
    let default = detections_per_class("confident-default", &[]);
    // Every truss box confident with IoU 1: no truss NMS at all; no box confident: plain NMS.
    let all = detections_per_class("confident-all", &["--confident-iou", "truss=0:1"]);
    let none = detections_per_class("confident-none", &["--confident-iou", "truss=1:1"]);
    let open = detections_per_class("confident-open", &["--class-iou", "truss=1"]);
    assert_eq!(all, open, "{all:?} vs {open:?}");
    assert_eq!(none, default, "{none:?} vs {default:?}");
    assert!(all.get("truss") > default.get("truss"), "{all:?} vs {default:?}");
    for (spec, message) in [
        ("truss=0.65", "NAME=SCORE:IOU"),
        ("stem=0.6:0.6", "no class \"stem\""),
        ("truss=0.6:1.5", "must lie in [0, 1]"),
    ] {
        let out = temp_dir("confident-bad");
        let o = truss(&[
            "detect",
            &image,
            "--detector",
            &model,
            "--confident-iou",
            spec,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!o.status.success(), "{spec}");
        assert!(stderr(&o).contains(message), "{spec}: {}", stderr(&o));
    }
}
