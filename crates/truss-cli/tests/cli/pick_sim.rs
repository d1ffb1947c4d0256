//! `truss sim --preset pick`: seed 001's two-stage capture with its picking truth, and the pose / seg
//! training exports of `truss sim --export-yolo --task`.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use crate::common::{temp_dir, truss};

#[test]
fn the_pick_preset_writes_close_ups_with_picking_truth() {
    let run = temp_dir("pick-preset");
    let o = truss(&[
        "sim",
        "--preset",
        "pick",
        "--seed",
        "3",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let camera = std::fs::read_to_string(run.join("camera.yaml")).unwrap();
    assert!(
        camera.contains("width: 640") && camera.contains("height: 480"),
        "{camera}"
    );
    let gt = run.join("gt");
    let cameras = truss_io::pick_truth::read_pick_cameras(&gt.join("pick_cameras.csv")).unwrap();
    // An overview at the ridge distance, then close-ups nearer the ridge.
    let overview = cameras.iter().filter(|c| c.1[2] == 0.0).count();
    assert!(overview >= 2 && cameras.len() > overview, "{cameras:?}");
    let rows = truss_io::pick_truth::read_keypoints(&gt.join("keypoints.csv")).unwrap();
    let fruits = truss_io::pick_truth::read_pick_fruits(&gt.join("pick_fruits.csv")).unwrap();
    assert!(!rows.is_empty() && !fruits.is_empty());
    for (frame, _) in &cameras {
        let (w, h, _) =
            truss_io::pick_truth::read_pedicel_image(&truss_io::pick_truth::pedicel_image_path(&gt, *frame))
                .unwrap();
        assert_eq!((w, h), (640, 480));
    }
    // The pick preset has no stereo camera.
    let bad = truss(&[
        "sim",
        "--preset",
        "pick",
        "--stereo-baseline-m",
        "0.06",
        "--out",
        temp_dir("pick-stereo").to_str().unwrap(),
    ]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("pick preset"));
}

#[test]
fn export_yolo_tasks_write_pose_and_seg_datasets() {
    let read = |dir: &std::path::Path, sub: &str| -> Vec<String> {
        let mut lines = Vec::new();
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            lines.extend(
                std::fs::read_to_string(e.unwrap().path())
                    .unwrap()
                    .lines()
                    .map(str::to_owned),
            );
        }
        lines
    };
    let export = |task: &str| {
        let dir = temp_dir(&format!("export-{task}"));
        let o = truss(&[
            "sim",
            "--preset",
            "pick",
            "--seed",
            "3",
            "--export-yolo",
            dir.to_str().unwrap(),
            "--task",
            task,
            "--export-every",
            "2",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (dir, String::from_utf8_lossy(&o.stdout).into_owned())
    };
    let (pose, out) = export("pose");
    assert!(out.contains("labels with 5 keypoints"), "{out}");
    let yaml = std::fs::read_to_string(pose.join("data.yaml")).unwrap();
    assert!(
        yaml.contains("kpt_shape: [5, 3]\nflip_idx: [1, 0, 2, 4, 3]"),
        "{yaml}"
    );
    let lines = read(&pose, "labels");
    assert!(!lines.is_empty());
    for l in &lines {
        let p = truss_sim::yolo_pick::PoseLabel::parse(l).unwrap();
        assert_eq!(p.to_line(), *l);
    }
    let (seg, out) = export("seg");
    assert!(out.contains("pedicel polygons"), "{out}");
    assert!(
        read(&seg, "labels")
            .iter()
            .all(|l| l.starts_with("0 ") && l.split_whitespace().count() >= 7)
    );
    // The default task is detect, unchanged; an unknown task and --task without --export-yolo are errors.
    let (detect, _) = export("detect");
    let yaml = std::fs::read_to_string(detect.join("data.yaml")).unwrap();
    assert!(yaml.starts_with("# written by `truss sim --export-yolo`\n") && !yaml.contains("kpt_shape"));
    let bad = truss(&[
        "sim",
        "--export-yolo",
        temp_dir("export-bad").to_str().unwrap(),
        "--task",
        "keypoints",
    ]);
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown export task"));
    let bad = truss(&[
        "sim",
        "--task",
        "pose",
        "--out",
        temp_dir("export-bad2").to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&bad.stderr).contains("only apply with --export-yolo"));
}
