//! `truss sim --preset pick`: seed 001's two-stage capture with its picking truth.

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
