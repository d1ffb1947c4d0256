//! The YOLO decoder against golden values from Python onnxruntime and a numpy reference
//! (`tools/golden/yolo.py`): the letterboxed input, the raw outputs, and the decoded objects of each
//! layout (detect, v5, pose, seg) on two fixture images, on tract and (feature `ort`) ONNX Runtime.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use std::path::{Path, PathBuf};

use serde_json::Value;
use truss_core::RgbImage;
use truss_detect::yolo::{DecodeConfig, RuntimeKind, YoloConfig, YoloModel, YoloObject};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/yolo")
}

fn golden() -> Value {
    let text = std::fs::read_to_string(fixtures().join("golden.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn image(name: &str) -> RgbImage {
    let img = image::open(fixtures().join(name)).unwrap().to_rgb8();
    RgbImage::new(img.width(), img.height(), img.into_raw()).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn config(golden: &Value, runtime: RuntimeKind) -> YoloConfig {
    YoloConfig {
        runtime,
        threads: 1,
        decode: DecodeConfig {
            conf: f(&golden["conf"]) as f32,
            iou: f(&golden["iou"]) as f32,
            max_det: golden["max_det"].as_u64().unwrap() as usize,
            class_iou: Vec::new(),
            class_confident: Vec::new(),
            agnostic: false,
        },
        names: None,
    }
}

/// `a` within `rel` of `b`, relative to `max(1, |b|)`.
fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1.0)
}

fn check_object(case: &str, got: &YoloObject, want: &Value) {
    assert_eq!(
        got.class_id as u64,
        want["class"].as_u64().unwrap(),
        "{case}: class"
    );
    assert!(
        close(f64::from(got.score), f(&want["score"]), 1e-4),
        "{case}: score {} vs {}",
        got.score,
        want["score"]
    );
    // The reference works in the pixel-corner frame (image spans [0, w]); truss' boxes in the centre frame.
    let b = &want["box"];
    for (g, w) in [got.bbox.x1, got.bbox.y1, got.bbox.x2, got.bbox.y2]
        .into_iter()
        .zip(0..4)
    {
        assert!(
            (f64::from(g) + 0.5 - f(&b[w])).abs() < 2e-3,
            "{case}: box {:?} vs {b}",
            got.bbox
        );
    }
    if let Some(kpts) = want.get("keypoints") {
        let kpts = kpts.as_array().unwrap();
        assert_eq!(got.keypoints.len(), kpts.len(), "{case}: keypoints");
        for (k, w) in got.keypoints.iter().zip(kpts) {
            assert!(
                (f64::from(k.x) + 0.5 - f(&w[0])).abs() < 2e-3,
                "{case}: keypoint {k:?} vs {w}"
            );
            assert!(
                (f64::from(k.y) + 0.5 - f(&w[1])).abs() < 2e-3,
                "{case}: keypoint {k:?} vs {w}"
            );
            assert!(
                (f64::from(k.visibility) - f(&w[2])).abs() < 1e-4,
                "{case}: visibility {k:?} vs {w}"
            );
        }
    }
    if let Some(m) = want.get("mask") {
        let got = got.mask.as_ref().unwrap();
        assert_eq!(
            (got.x, got.y),
            (m["x"].as_i64().unwrap(), m["y"].as_i64().unwrap()),
            "{case}: mask origin"
        );
        assert_eq!(
            (got.width as u64, got.height as u64),
            (m["width"].as_u64().unwrap(), m["height"].as_u64().unwrap())
        );
        let want_bits: Vec<bool> = m["rows"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r.as_str().unwrap().chars().map(|c| c == '1').collect::<Vec<_>>())
            .collect();
        let differ = got.bits.iter().zip(&want_bits).filter(|(a, b)| a != b).count();
        // Logits within float rounding of 0 may fall either side: allow 1% of the pixels.
        assert!(
            differ * 100 <= want_bits.len().max(1),
            "{case}: {differ} of {} mask pixels differ",
            want_bits.len()
        );
        assert!(
            want_bits.iter().any(|&b| b) == (got.area() > 0),
            "{case}: an empty mask where the reference has one"
        );
    }
}

fn check_runtime(runtime: RuntimeKind) {
    let golden = golden();
    let cfg = config(&golden, runtime);
    let mut objects_seen = 0;
    for case in golden["cases"].as_array().unwrap() {
        let name = format!("{} on {} ({})", case["model"], case["image"], runtime.name());
        let mut model = YoloModel::load(&fixtures().join(case["model"].as_str().unwrap()), &cfg).unwrap();
        let rgb = image(case["image"].as_str().unwrap());
        // 1. The letterboxed input.
        let (input, _) = model.preprocess(&rgb);
        let sum: f64 = input.iter().map(|&v| f64::from(v)).sum();
        assert!(
            close(sum, f(&case["input_checksum"]), 1e-5),
            "{name}: input sum {sum} vs {}",
            case["input_checksum"]
        );
        for (i, want) in case["input_samples"].as_array().unwrap().iter().enumerate() {
            assert!(
                (f64::from(input[i * 97]) - f(want)).abs() < 1e-5,
                "{name}: input[{}]",
                i * 97
            );
        }
        // 2. The raw outputs (the bar: within 1e-4 relative of onnxruntime).
        let outputs = model.raw_outputs(&rgb).unwrap();
        for (got, want) in outputs.iter().zip(case["outputs"].as_array().unwrap()) {
            let shape: Vec<usize> = want["shape"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| d.as_u64().unwrap() as usize)
                .collect();
            assert_eq!(got.shape, shape, "{name}: output shape");
            for (i, w) in want["samples"].as_array().unwrap().iter().enumerate() {
                let g = f64::from(got.data[i * 7]);
                assert!(close(g, f(w), 1e-4), "{name}: output[{}] {g} vs {w}", i * 7);
            }
        }
        // 3. The decoded objects.
        let mut objects = Vec::new();
        model.detect(&rgb, &mut objects).unwrap();
        let want = case["detections"].as_array().unwrap();
        assert_eq!(objects.len(), want.len(), "{name}: number of objects");
        for (got, want) in objects.iter().zip(want) {
            check_object(&name, got, want);
        }
        objects_seen += objects.len();
    }
    assert!(
        objects_seen > 40,
        "the fixtures exercise the decoder ({objects_seen} objects)"
    );
}

#[test]
#[cfg(feature = "tract")]
fn tract_matches_onnxruntime_and_the_numpy_reference() {
    check_runtime(RuntimeKind::Tract);
}

#[test]
#[cfg(feature = "ort")]
fn ort_matches_onnxruntime_and_the_numpy_reference() {
    if std::env::var_os("ORT_DYLIB_PATH").is_none() {
        eprintln!("skipped: ORT_DYLIB_PATH is not set (see docs/detect.md: ONNX Runtime)");
        return;
    }
    if std::env::var("ORT_DISABLE_TELEMETRY").as_deref() != Ok("1") {
        // Without the variable the library must refuse to load ONNX Runtime rather than let it phone home.
        let err = ort_load_error();
        assert!(err.contains("ORT_DISABLE_TELEMETRY=1 must be set"), "{err}");
        eprintln!(
            "ONNX Runtime refused without ORT_DISABLE_TELEMETRY=1; set it to compare against the golden values"
        );
        return;
    }
    check_runtime(RuntimeKind::Ort);
}

#[test]
#[cfg(feature = "tract")]
fn a_model_of_another_layout_is_refused_naming_the_supported_ones() {
    let err = YoloModel::load(&fixtures().join("unsupported.onnx"), &YoloConfig::default()).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("unsupported.onnx") && text.contains("[1, 7, 8, 12]") && text.contains("truss decodes"),
        "{text}"
    );
    assert_eq!(text.lines().count(), 1, "one line: {text}");
}

#[test]
#[cfg(feature = "tract")]
fn names_given_by_the_user_override_the_metadata_and_must_fit() {
    let mut cfg = YoloConfig {
        names: Some(vec!["a".into(), "b".into(), "c".into()]),
        ..YoloConfig::default()
    };
    let model = YoloModel::load(&fixtures().join("detect.onnx"), &cfg).unwrap();
    assert_eq!(model.names(), ["a", "b", "c"]);
    cfg.names = Some(vec!["a".into()]);
    let err = YoloModel::load(&fixtures().join("detect.onnx"), &cfg)
        .unwrap_err()
        .to_string();
    assert!(err.contains("do not fit"), "{err}");
}

#[test]
fn a_text_file_or_a_missing_file_is_refused_with_what_to_do() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("yolo-not-onnx");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("model.onnx");
    std::fs::write(&path, "frame,class,score\n0,truss,0.9\n").unwrap();
    let err = YoloModel::load(&path, &YoloConfig::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("is not an ONNX model") && err.contains("yolo export"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    let missing = YoloModel::load(&dir.join("absent.onnx"), &YoloConfig::default())
        .unwrap_err()
        .to_string();
    assert!(
        missing.contains("absent.onnx") && missing.contains("cannot read"),
        "{missing}"
    );
}

/// The error of loading the detect fixture on ONNX Runtime where that must fail.
fn ort_load_error() -> String {
    let cfg = YoloConfig {
        runtime: RuntimeKind::Ort,
        ..YoloConfig::default()
    };
    YoloModel::load(&fixtures().join("detect.onnx"), &cfg)
        .unwrap_err()
        .to_string()
}

#[test]
#[cfg(not(feature = "ort"))]
fn ort_without_the_feature_says_how_to_build_it() {
    let err = ort_load_error();
    assert!(err.contains("--features ort"), "{err}");
}

#[test]
#[cfg(feature = "tract")]
fn the_detector_drops_classes_below_their_own_score() {
    use truss_core::{Class, Frame};
    use truss_detect::{Detector, YoloDetector};
    let frame = Frame {
        index: 0,
        timestamp_s: 0.0,
        rgb: image("wide.png"),
        depth: None,
        odometry: None,
    };
    let run = |min: [f32; 3]| {
        let model = YoloModel::load(&fixtures().join("detect.onnx"), &YoloConfig::default()).unwrap();
        let mut det = YoloDetector::new(model).unwrap().with_min_scores(min);
        let mut out = Vec::new();
        det.detect(&frame, &mut out).unwrap();
        out
    };
    let all = run([0.0; 3]);
    let no_truss = run([1.1, 0.0, 0.0]);
    let trusses = all.iter().filter(|d| d.class == Class::Truss).count();
    assert!(
        trusses > 0 && all.len() > trusses,
        "the fixture has trusses and fruit"
    );
    assert_eq!(no_truss.len(), all.len() - trusses);
    assert!(no_truss.iter().all(|d| d.class != Class::Truss));
}
