//! `truss pick` and `truss eval-pick` (seed 001) on a simulated pick run: the oracle's picks scored against
//! the exact truth, a scoring that notices broken keypoints, the committed tiny ONNX pose / seg models
//! plugged in, and bad input refused in one line.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use std::path::{Path, PathBuf};

use crate::common::{json_number, temp_dir, truss, yolo_fixture};

/// A `truss sim --preset pick` run (8 frames at 640x480: an overview pass and four close-ups).
fn pick_run(name: &str, seed: &str) -> PathBuf {
    let run = temp_dir(name);
    let o = truss(&[
        "sim",
        "--preset",
        "pick",
        "--seed",
        seed,
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    run
}

fn eval_json(run: &Path, out: &Path) -> String {
    let o = truss(&[
        "eval-pick",
        run.to_str().unwrap(),
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `truss pick INPUT --out OUT FLAGS.. --json`, which must succeed: its summary.
fn pick_json(input: &Path, out: &Path, flags: &[&str]) -> String {
    let mut args = vec!["pick", input.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend(flags);
    args.push("--json");
    let o = truss(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The error line of a command that must fail: one line, containing `needle`.
fn one_line_error(args: &[&str], needle: &str) {
    let o = truss(args);
    assert!(!o.status.success(), "{args:?} succeeded");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: {err}");
}

/// `picks.csv` text with `by` added to every value of `column` (empty fields stay empty).
fn shifted(picks: &str, column: &str, by: f64) -> String {
    let mut lines = picks.lines();
    let header = lines.next().unwrap();
    let col = header.split(',').position(|h| h == column).unwrap();
    let mut out = header.to_owned() + "\n";
    for l in lines {
        let mut f: Vec<String> = l.split(',').map(str::to_owned).collect();
        if let Ok(x) = f[col].parse::<f64>() {
            f[col] = (x + by).to_string();
        }
        out.push_str(&(f.join(",") + "\n"));
    }
    out
}

#[test]
fn oracle_picks_meet_the_truth_and_broken_keypoints_do_not() {
    let run = pick_run("pick-oracle", "5");
    let out = temp_dir("pick-oracle-out");
    let summary = pick_json(&run, &out, &["--pose-model", "oracle", "--seg-model", "oracle"]);
    assert_eq!(json_number(&summary, "frames"), 8.0, "{summary}");
    assert!(summary.contains("\"fruit_source\":\"oracle\""), "{summary}");
    assert!(out.join("annotated/000007.png").is_file());
    // Scored against the exact truth.
    let json = eval_json(&run, &out);
    let n = |k: &str| json_number(&json, k);
    assert!(n("fruits") >= 40.0, "{json}");
    assert!(n("keypoint_ap50") >= 0.95 && n("pck05") >= 0.95, "{json}");
    assert!(n("detected_share") >= 0.95, "{json}");
    assert!(n("cut_median_mm") <= 4.0 && n("cut_p90_mm") <= 12.0, "{json}");
    assert!(n("success_rate") >= 0.8, "{json}");
    // Of the fruit truss calls pickable, nearly all are cut on their pedicel (measured 96.7% of 92).
    assert!(
        n("pickable_precision") >= 0.85 && n("pickable_claims") >= 20.0,
        "{json}"
    );
    // truss's cut point beats the seed's P read straight from the depth map.
    assert!(n("success_rate") > n("seed_success_rate") + 0.2, "{json}");
    // truss's growth vector (the outline's tilt out of the image, the calyx's side told by the pedicel)
    // beats the seed's bottom -> P3: median 8.2 against 19.7 degrees measured, p90 20.7.
    assert!(n("angle_median_deg") + 8.0 < n("seed_angle_median_deg"), "{json}");
    assert!(n("angle_p90_deg") < 30.0, "{json}");
    // The close-ups' fruit alone: fewer, and still within the bar.
    let o = truss(&[
        "eval-pick",
        run.to_str().unwrap(),
        out.to_str().unwrap(),
        "--json",
        "--max-distance-m",
        "0.35",
    ]);
    let near = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(json_number(&near, "fruits") < n("fruits"), "{near}");
    assert!(
        json_number(&near, "fruits") >= 10.0 && json_number(&near, "cut_median_mm") <= 4.0,
        "{near}"
    );
    // The same picks with P1 moved 12 px right: keypoint AP over OKS 0.50:0.95 and PCK fall.
    let picks = std::fs::read_to_string(out.join("picks.csv")).unwrap();
    std::fs::write(out.join("picks.csv"), shifted(&picks, "p1_x", 12.0)).unwrap();
    let broken = eval_json(&run, &out);
    // One keypoint in five off leaves OKS above 0.5 (AP50 holds) but not above the stricter thresholds.
    assert!(
        json_number(&broken, "keypoint_ap50_95") < n("keypoint_ap50_95") - 0.2,
        "{json}\n{broken}"
    );
    assert!(json_number(&broken, "pck05") < 0.9, "{broken}");
    // The original picks with every cut point 30 mm to the side: the claims stand, none is right.
    std::fs::write(out.join("picks.csv"), shifted(&picks, "cam_cut_x_m", 0.03)).unwrap();
    let off = eval_json(&run, &out);
    assert_eq!(
        json_number(&off, "pickable_claims"),
        n("pickable_claims"),
        "{off}"
    );
    assert!(
        json_number(&off, "pickable_precision") < 0.1 && json_number(&off, "success_rate") < 0.1,
        "{off}"
    );
}

#[test]
fn the_bundled_pose_and_seg_models_pick_a_held_out_run() {
    // Seed 5 is none of the training seeds (1000-1199, tools/train/train_pick.py, models/MODEL_CARD.md).
    let run = pick_run("pick-bundled", "5");
    let out = temp_dir("pick-bundled-out");
    let summary = pick_json(&run, &out, &[]);
    assert!(
        summary.contains("\"fruit_source\":\"bundled\"")
            && summary.contains("\"pedicel_source\":\"bundled\""),
        "{summary}"
    );
    assert!(summary.contains("\"keypoint_refiner\":\"bundled\""), "{summary}");
    let json = eval_json(&run, &out);
    let n = |k: &str| json_number(&json, k);
    // Measured with the bundled models and truss-kpt: AP50 0.90, 92% detected, cut median 1.7 mm, success
    // 79% (the seed's P 35%); random weights score none of it.
    assert!(n("keypoint_ap50") >= 0.6 && n("detected_share") >= 0.7, "{json}");
    assert!(n("cut_median_mm") <= 4.0, "{json}");
    assert!(
        n("success_rate") >= 0.4 && n("success_rate") > n("seed_success_rate"),
        "{json}"
    );
    // The same frames without the keypoint refiner (PCK@0.05 measured 0.52 against 0.78): its crops place
    // the keypoints closer to the truth.
    let plain = temp_dir("pick-bundled-plain");
    let plain_summary = pick_json(&run, &plain, &["--refine-model", "none"]);
    assert!(
        plain_summary.contains("\"keypoint_refiner\":\"none\""),
        "{plain_summary}"
    );
    let unrefined = eval_json(&run, &plain);
    assert!(
        n("pck05") > json_number(&unrefined, "pck05") + 0.05,
        "refined {json}\nunrefined {unrefined}"
    );
    // truss-seg at the fruit's threshold, 0.25, against its own default, 0.1: it misses more pedicels
    // (measured: 199 detections no_pedicel against 158, success 75% against 79%).
    let strict = temp_dir("pick-bundled-seg-strict");
    pick_json(&run, &strict, &["--seg-conf", "0.25"]);
    let strict = eval_json(&run, &strict);
    let statuses = |j: &str| serde_json::from_str::<serde_json::Value>(j).unwrap()["statuses"].clone();
    let no_pedicel = |j: &str| statuses(j)["no_pedicel"].as_u64().unwrap_or(0);
    assert!(
        no_pedicel(&json) + 20 < no_pedicel(&strict),
        "default {json}\n--seg-conf 0.25 {strict}"
    );
}

#[test]
fn tiny_onnx_pose_and_seg_models_plug_in_and_bad_input_is_one_line() {
    let run = pick_run("pick-models", "6");
    let r = run.to_str().unwrap();
    let out = temp_dir("pick-models-out");
    let o = out.to_str().unwrap();
    let (pose, seg, detect) = (
        yolo_fixture("pose.onnx"),
        yolo_fixture("seg.onnx"),
        yolo_fixture("detect.onnx"),
    );
    // Random-weight models of our own: the pipeline runs them end to end (their picks mean nothing).
    let s = pick_json(&run, &out, &["--pose-model", &pose, "--seg-model", &seg]);
    assert!(s.contains("\"fruit_source\":\"pose model\"") && s.contains("\"pedicel_source\":\"seg model\""));
    // The simulator-trained refiner leaves a user's keypoints alone unless asked.
    assert!(s.contains("\"keypoint_refiner\":\"none\""), "{s}");
    let header = std::fs::read_to_string(out.join("picks.csv")).unwrap();
    assert!(
        header.starts_with("frame,fruit,class_id,class,score,p1_x,"),
        "{header}"
    );
    // Models that do not fit.
    let bad = temp_dir("pick-bad-out");
    let b = bad.to_str().unwrap();
    one_line_error(
        &["pick", r, "--out", b, "--pose-model", &detect],
        "gives no keypoints",
    );
    one_line_error(
        &[
            "pick",
            r,
            "--out",
            b,
            "--pose-model",
            &pose,
            "--pose-names",
            "a,b,c,d",
        ],
        "pose model gives 4 keypoints; truss needs 5 (p1, p2, bottom, left, right)",
    );
    one_line_error(
        &[
            "pick",
            r,
            "--out",
            b,
            "--seg-model",
            &seg,
            "--seg-names",
            "leaf,fruit",
        ],
        "no class named like pedicel",
    );
    one_line_error(&["pick", r, "--out", b, "--seg-model", &pose], "gives no masks");
    one_line_error(
        &["pick", r, "--out", b, "--seg-conf", "1.5"],
        "--seg-conf 1.5 must lie in [0, 1]",
    );
    one_line_error(
        &["pick", r, "--out", b, "--refine-model", &pose],
        "not a keypoint refiner",
    );
    // An image without depth or camera; a run without picking truth and no model.
    let image = run.join("rgb/000000.png");
    let im = image.to_str().unwrap();
    one_line_error(&["pick", im, "--out", b], "needs --depth");
    let depth = run.join("depth/000000.png");
    one_line_error(
        &["pick", im, "--out", b, "--depth", depth.to_str().unwrap()],
        "needs --camera",
    );
    std::fs::remove_file(run.join("gt/keypoints.csv")).unwrap();
    one_line_error(
        &["pick", r, "--out", b, "--pose-model", "oracle"],
        "--pose-model oracle needs a simulated run with picking truth",
    );
    one_line_error(
        &["pick", r, "--out", b, "--pose-model", "none"],
        "--pose-model none",
    );
    one_line_error(&["eval-pick", r, o], "no picking truth");
    // Nothing was written for the refusals.
    assert!(!bad.join("picks.csv").exists());
}

#[test]
fn an_image_and_depth_pair_picks_one_frame() {
    let run = pick_run("pick-pair", "7");
    let out = temp_dir("pick-pair-out");
    let (depth, camera) = (run.join("depth/000005.png"), run.join("camera.yaml"));
    let flags = [
        "--depth",
        depth.to_str().unwrap(),
        "--camera",
        camera.to_str().unwrap(),
        "--pose-model",
        &yolo_fixture("pose.onnx"),
        "--seg-model",
        "none",
    ];
    let s = pick_json(&run.join("rgb/000005.png"), &out, &flags);
    assert_eq!(json_number(&s, "frames"), 1.0, "{s}");
    assert!(s.contains("\"pedicel_source\":\"none\""), "{s}");
    assert!(out.join("annotated/000000.png").is_file());
}

#[test]
fn bench_pick_times_the_oracle_run() {
    let run = pick_run("pick-bench", "8");
    let o = truss(&[
        "bench",
        "pick",
        run.to_str().unwrap(),
        "--pose-model",
        "oracle",
        "--seg-model",
        "oracle",
        "--repeat",
        "1",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(json_number(&s, "frames"), 8.0, "{s}");
    assert!(json_number(&s, "fruits") > 0.0, "{s}");
    // Rates are measured, not asserted (a shared machine's timings are noise): each is a positive number.
    for key in ["pick_frame_fps", "whole_fps", "read", "models", "pick", "write"] {
        let v = json_number(&s, key);
        assert!(v.is_finite() && v >= 0.0, "{key}: {s}");
    }
    assert!(json_number(&s, "pick_frame_fps") > 0.0, "{s}");
}
