//! Rectification against OpenCV's stereoRectify and initUndistortRectifyMap on the sample calibration.

#![allow(clippy::unwrap_used, clippy::panic, clippy::needless_range_loop)] // test helpers fail loudly on broken fixtures

mod common;

use truss_core::{Distortion, Intrinsics};
use truss_stereo::{Rectification, RectifyMap, rectify_stereo};

fn camera(g: &serde_json::Value, side: &str) -> (Intrinsics, Distortion) {
    let k = common::mat(&g["chessboard"][side]["camera_matrix"]);
    let d: Vec<f64> = g["chessboard"][side]["distortion"]
        .as_array()
        .unwrap()
        .iter()
        .map(common::num)
        .collect();
    (
        Intrinsics::new(640, 480, k[0][0], k[1][1], k[0][2], k[1][2]),
        Distortion {
            coefficients: [d[0], d[1], d[2], d[3], d[4]],
        },
    )
}

#[test]
fn rectification_equals_opencv() {
    let g = common::golden();
    let (k1, d1) = camera(&g, "left");
    let (k2, d2) = camera(&g, "right");
    let r = common::mat(&g["chessboard"]["stereo"]["R"]);
    let t: Vec<f64> = g["chessboard"]["stereo"]["T"]
        .as_array()
        .unwrap()
        .iter()
        .map(common::num)
        .collect();
    let rot = [
        [r[0][0], r[0][1], r[0][2]],
        [r[1][0], r[1][1], r[1][2]],
        [r[2][0], r[2][1], r[2][2]],
    ];
    let rect = rectify_stereo(&k1, &d1, &k2, &d2, &rot, &[t[0], t[1], t[2]]).unwrap();
    let cv = &g["chessboard"]["rectify"];
    for (ours, name) in [(rect.r1, "R1"), (rect.r2, "R2")] {
        let m = common::mat(&cv[name]);
        for i in 0..3 {
            for j in 0..3 {
                assert!(
                    (ours[i][j] - m[i][j]).abs() < 1e-9,
                    "{name}[{i}][{j}] {} vs {}",
                    ours[i][j],
                    m[i][j]
                );
            }
        }
    }
    for (ours, name) in [(rect.p1, "P1"), (rect.p2, "P2")] {
        let m = common::mat(&cv[name]);
        eprintln!("{name}: ours {ours:?}\n     OpenCV {m:?}");
        for i in 0..3 {
            for j in 0..4 {
                // OpenCV undistorts the image corners with a few fixed iterations: principal points agree to
                // a small fraction of a pixel.
                assert!(
                    (ours[i][j] - m[i][j]).abs() < 0.05,
                    "{name}[{i}][{j}] {} vs {}",
                    ours[i][j],
                    m[i][j]
                );
            }
        }
    }
    let map = RectifyMap::new(&k1, &d1, &rect.r1, &rect.p1);
    for s in cv["left_map_samples"].as_array().unwrap() {
        let s: Vec<f64> = s.as_array().unwrap().iter().map(common::num).collect();
        let [x, y] = map.source(s[0] as u32, s[1] as u32).unwrap();
        eprintln!(
            "map ({}, {}): ours ({x:.3}, {y:.3}) OpenCV ({:.3}, {:.3})",
            s[0], s[1], s[2], s[3]
        );
        assert!((f64::from(x) - s[2]).abs() < 0.1 && (f64::from(y) - s[3]).abs() < 0.1);
    }
}

/// OpenCV's R1, R2, P1, P2 as ROS camera_info files hold them give back OpenCV's Q; projections that are not
/// one rectified pair are refused.
#[test]
fn rectification_from_opencv_projections_rebuilds_q() {
    let g = common::golden();
    let cv = &g["chessboard"]["rectify"];
    let r3 = |name: &str| {
        let m = common::mat(&cv[name]);
        [
            [m[0][0], m[0][1], m[0][2]],
            [m[1][0], m[1][1], m[1][2]],
            [m[2][0], m[2][1], m[2][2]],
        ]
    };
    let p34 = |name: &str| {
        let m = common::mat(&cv[name]);
        std::array::from_fn(|i| [m[i][0], m[i][1], m[i][2], m[i][3]])
    };
    let rect = Rectification::from_projections(r3("R1"), r3("R2"), p34("P1"), p34("P2")).unwrap();
    let q = common::mat(&cv["Q"]);
    for i in 0..4 {
        for j in 0..4 {
            assert!(
                (rect.q[i][j] - q[i][j]).abs() < 1e-9,
                "Q[{i}][{j}] {} vs {}",
                rect.q[i][j],
                q[i][j]
            );
        }
    }
    let mut shifted = p34("P2");
    shifted[0][2] += 5.0;
    assert!(Rectification::from_projections(r3("R1"), r3("R2"), p34("P1"), shifted).is_err());
    let mut no_baseline = p34("P2");
    no_baseline[0][3] = 0.0;
    assert!(Rectification::from_projections(r3("R1"), r3("R2"), p34("P1"), no_baseline).is_err());
}
