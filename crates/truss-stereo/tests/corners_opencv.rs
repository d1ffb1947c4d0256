//! Chessboard corners against OpenCV's findChessboardCorners + cornerSubPix on its own sample views.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

mod common;

use truss_stereo::{BoardSize, CornerParams, find_chessboard};

#[test]
fn corners_found_in_all_views_and_match_opencv() {
    let Some(dir) = common::data_dir("opencv-chessboard") else {
        return;
    };
    let g = common::golden();
    let board = BoardSize { cols: 9, rows: 6 };
    /// Corners further than this from OpenCV's are listed.
    const FAR_PX: f64 = 0.5;
    let mut dists = Vec::new();
    let mut worst = 0.0f64;
    let mut sum = 0.0;
    let mut n = 0usize;
    for side in ["left", "right"] {
        let files = g["chessboard"][side]["files"].as_array().unwrap();
        assert_eq!(files.len(), 13);
        for (k, f) in files.iter().enumerate() {
            let img = common::load_gray(&dir.join(f.as_str().unwrap()));
            let ours =
                find_chessboard(&img, board, &CornerParams::default()).unwrap_or_else(|e| panic!("{f}: {e}"));
            let cv = common::mat(&g["chessboard"][side]["corners"][k]);
            assert_eq!(ours.len(), cv.len());
            for (idx, (p, q)) in ours.iter().zip(&cv).enumerate() {
                let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                if d > FAR_PX {
                    eprintln!("{f} corner {idx}: ours {p:?}, OpenCV {q:?}");
                }
                dists.push(d);
                worst = worst.max(d);
                sum += d;
                n += 1;
            }
        }
    }
    let mean = sum / n as f64;
    eprintln!("corners vs OpenCV: mean {mean:.4} px, worst {worst:.4} px over {n}");
    dists.sort_by(f64::total_cmp);
    let median = dists[dists.len() / 2];
    let p99 = dists[dists.len() * 99 / 100];
    eprintln!("median {median:.4} px, 99th percentile {p99:.4} px");
    // Same order as OpenCV (a wrong order puts corners a square or more away) and nearly the same sub-pixel
    // optimum; the worst ones sit on strongly foreshortened squares smaller than the 11x11 window, where
    // cornerSubPix has no single optimum.
    assert!(worst < 8.0, "worst corner {worst} px from OpenCV's: wrong order?");
    assert!(median < 0.01, "median {median} px");
    assert!(p99 < 0.05, "99th percentile {p99} px");
}

#[test]
fn a_wrong_board_size_is_an_error() {
    let Some(dir) = common::data_dir("opencv-chessboard") else {
        return;
    };
    let img = common::load_gray(&dir.join("left01.jpg"));
    for board in [
        BoardSize { cols: 8, rows: 6 },
        BoardSize { cols: 9, rows: 5 },
        BoardSize { cols: 10, rows: 7 },
    ] {
        let r = find_chessboard(&img, board, &CornerParams::default());
        assert!(
            matches!(r, Err(truss_stereo::StereoError::BoardNotFound { .. })),
            "{board:?}: {r:?}"
        );
    }
}
