//! Calibration against OpenCV's calibrateCamera / stereoCalibrate on its 13 sample pairs.

#![allow(clippy::unwrap_used, clippy::panic, clippy::needless_range_loop)] // test helpers fail loudly on broken fixtures

mod common;

use truss_stereo::{
    BoardSize, CalibParams, CameraCalibration, CornerParams, calibrate_camera, calibrate_stereo,
    find_chessboard,
};

const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };
const SQUARE_M: f64 = 0.025;

fn opencv_corners(g: &serde_json::Value, side: &str) -> Vec<Vec<[f64; 2]>> {
    g["chessboard"][side]["corners"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| common::mat(v).iter().map(|p| [p[0], p[1]]).collect())
        .collect()
}

fn check(ours: &CameraCalibration, g: &serde_json::Value, side: &str, rms_tol: f64, rel_tol: f64) {
    let cv = &g["chessboard"][side];
    let k = common::mat(&cv["camera_matrix"]);
    let rms = common::num(&cv["rms_px"]);
    let i = ours.intrinsics;
    eprintln!(
        "{side}: rms {:.4} (OpenCV {rms:.4}), fx {:.3} ({:.3}) fy {:.3} ({:.3}) cx {:.3} ({:.3}) cy {:.3} ({:.3})",
        ours.rms_px, i.fx, k[0][0], i.fy, k[1][1], i.cx, k[0][2], i.cy, k[1][2]
    );
    assert!(
        (ours.rms_px - rms).abs() < rms_tol,
        "{side} rms {} vs {rms}",
        ours.rms_px
    );
    for (a, b, name) in [
        (i.fx, k[0][0], "fx"),
        (i.fy, k[1][1], "fy"),
        (i.cx, k[0][2], "cx"),
        (i.cy, k[1][2], "cy"),
    ] {
        assert!((a - b).abs() / b < rel_tol, "{side} {name} {a} vs OpenCV {b}");
    }
}

#[test]
fn calibration_from_opencv_corners_equals_opencv() {
    let g = common::golden();
    let object = BOARD.object_points(SQUARE_M);
    let mut cams = Vec::new();
    for side in ["left", "right"] {
        let views = opencv_corners(&g, side);
        let c = calibrate_camera(&object, &views, 640, 480, &CalibParams::default()).unwrap();
        // Same data, same model: the same optimum.
        check(&c, &g, side, 1e-3, 1e-3);
        let per_view: Vec<f64> = g["chessboard"][side]["per_view_rms_px"]
            .as_array()
            .unwrap()
            .iter()
            .map(common::num)
            .collect();
        for (a, b) in c.per_view_rms_px.iter().zip(&per_view) {
            assert!((a - b).abs() < 5e-3, "{side} per-view rms {a} vs {b}");
        }
        cams.push((views, c));
    }
    let s = calibrate_stereo(
        &object,
        &cams[0].0,
        &cams[1].0,
        &cams[0].1,
        &cams[1].1,
        &CalibParams::default(),
    )
    .unwrap();
    let st = &g["chessboard"]["stereo"];
    let t: Vec<f64> = st["T"].as_array().unwrap().iter().map(common::num).collect();
    let r = common::mat(&st["R"]);
    eprintln!(
        "stereo rms {:.4} (OpenCV {:.4}) T {:?} ({t:?})",
        s.rms_px,
        common::num(&st["rms_px"]),
        s.translation
    );
    assert!((s.rms_px - common::num(&st["rms_px"])).abs() < 1e-3);
    for i in 0..3 {
        assert!((s.translation[i] - t[i]).abs() < 1e-4, "T[{i}]");
        for j in 0..3 {
            assert!((s.rotation[i][j] - r[i][j]).abs() < 1e-4, "R[{i}][{j}]");
        }
    }
}

#[test]
fn calibration_from_our_corners_meets_the_bar() {
    let Some(dir) = common::data_dir("opencv-chessboard") else {
        return;
    };
    let g = common::golden();
    let object = BOARD.object_points(SQUARE_M);
    let mut cams = Vec::new();
    for side in ["left", "right"] {
        let views: Vec<Vec<[f64; 2]>> = g["chessboard"][side]["files"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| {
                let img = common::load_gray(&dir.join(f.as_str().unwrap()));
                find_chessboard(&img, BOARD, &CornerParams::default()).unwrap()
            })
            .collect();
        assert_eq!(views.len(), 13, "corners in all 13 views");
        let c = calibrate_camera(&object, &views, 640, 480, &CalibParams::default()).unwrap();
        // Issue 6's bar: RMS within 0.05 px of OpenCV's, fx, fy, cx, cy within 0.5%.
        check(&c, &g, side, 0.05, 0.005);
        cams.push((views, c));
    }
    let s = calibrate_stereo(
        &object,
        &cams[0].0,
        &cams[1].0,
        &cams[0].1,
        &cams[1].1,
        &CalibParams::default(),
    )
    .unwrap();
    let cv = common::num(&g["chessboard"]["stereo"]["rms_px"]);
    eprintln!(
        "stereo rms {:.4} (OpenCV {cv:.4}), T {:?}",
        s.rms_px, s.translation
    );
    assert!((s.rms_px - cv).abs() < 0.05);
}
