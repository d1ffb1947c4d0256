//! Semi-global matching on Middlebury Motorcycle against OpenCV StereoSGBM with the same settings.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

mod common;

use truss_stereo::{SgmMode, SgmParams, compute_disparity};

/// Middlebury calibration of the downsampled pair (SOURCE.txt): focal length, px.
const FOCAL_PX: f64 = 994.978;
/// Disparity offset between the two principal points, px.
const DOFFS_PX: f64 = 31.086;
/// Baseline, mm.
const BASELINE_MM: f64 = 193.001;

#[test]
fn bad_2_no_worse_than_opencv_sgbm() {
    let Some(dir) = common::data_dir("stereo-motorcycle") else {
        return;
    };
    let g = common::golden();
    let m = &g["motorcycle"];
    let left = common::load_gray(&dir.join("motorcycle_left.png"));
    let right = common::load_gray(&dir.join("motorcycle_right.png"));
    let (h, w, gt) = common::read_npz_f32(&dir.join("motorcycle_disp.npz"));
    assert_eq!((w, h), (left.width() as usize, left.height() as usize));
    let threshold = common::num(&m["bad_threshold_px"]);
    let nonocc = common::nonocc_mask(w, h, &gt, common::num(&m["occlusion_margin_px"]));
    assert_eq!(
        nonocc.iter().filter(|&&b| b).count() as f64,
        common::num(&m["nonocc_px"])
    );
    let p = &m["params"];
    let int = |k: &str| p[k].as_i64().unwrap();
    println!(
        "| mode (pixels) | bad-2.0 all: truss | OpenCV | non-occluded: truss | OpenCV | depth error median (mm): truss | OpenCV |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for (name, mode) in [("sgbm", SgmMode::Sgbm), ("hh", SgmMode::Hh)] {
        let params = SgmParams {
            min_disparity: int("minDisparity") as i32,
            num_disparities: int("numDisparities") as usize,
            block_size: int("blockSize") as usize,
            p1: int("P1") as u16,
            p2: int("P2") as u16,
            disp12_max_diff: int("disp12MaxDiff") as i32,
            pre_filter_cap: int("preFilterCap") as u8,
            uniqueness_ratio: int("uniquenessRatio") as u32,
            speckle_window_size: int("speckleWindowSize") as usize,
            speckle_range: int("speckleRange") as i32,
            mode,
        };
        let d = compute_disparity(&left, &right, &params).unwrap();
        let (mut bad_all, mut n_all, mut bad_no, mut n_no) = (0usize, 0usize, 0usize, 0usize);
        // The same counts right of the strip StereoSGBM leaves empty (x < min_disparity + num_disparities).
        let strip = usize::try_from(params.min_disparity).unwrap_or(0) + params.num_disparities;
        let (mut bad_rs, mut n_rs, mut bad_rs_no, mut n_rs_no) = (0usize, 0usize, 0usize, 0usize);
        let mut depth_err = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let t = f64::from(gt[y * w + x]);
                if !t.is_finite() {
                    continue;
                }
                let est = d.get(x as u32, y as u32).map(f64::from);
                let bad = est.is_none_or(|e| (e - t).abs() > threshold);
                n_all += 1;
                bad_all += usize::from(bad);
                if nonocc[y * w + x] {
                    n_no += 1;
                    bad_no += usize::from(bad);
                }
                if x >= strip {
                    n_rs += 1;
                    bad_rs += usize::from(bad);
                    if nonocc[y * w + x] {
                        n_rs_no += 1;
                        bad_rs_no += usize::from(bad);
                    }
                }
                if let Some(e) = est {
                    let z = |d: f64| BASELINE_MM * FOCAL_PX / (d + DOFFS_PX);
                    depth_err.push((z(e) - z(t)).abs());
                }
            }
        }
        depth_err.sort_by(f64::total_cmp);
        let ours_all = bad_all as f64 / n_all as f64;
        let ours_no = bad_no as f64 / n_no as f64;
        let cv_all = common::num(&m[name]["bad2_all"]);
        let cv_no = common::num(&m[name]["bad2_nonocc"]);
        println!(
            "| {name} | {:.2}% | {:.2}% | {:.2}% | {:.2}% | {:.1} | {:.1} |",
            100.0 * ours_all,
            100.0 * cv_all,
            100.0 * ours_no,
            100.0 * cv_no,
            depth_err[depth_err.len() / 2],
            common::num(&m[name]["depth_err_median_mm"])
        );
        let (rs, rs_no) = (bad_rs as f64 / n_rs as f64, bad_rs_no as f64 / n_rs_no as f64);
        let (cv_rs, cv_rs_no) = (
            common::num(&m[name]["bad2_all_right_of_strip"]),
            common::num(&m[name]["bad2_nonocc_right_of_strip"]),
        );
        println!(
            "| {name} (x >= {strip}) | {:.2}% | {:.2}% | {:.2}% | {:.2}% | | |",
            100.0 * rs,
            100.0 * cv_rs,
            100.0 * rs_no,
            100.0 * cv_rs_no
        );
        assert!(
            rs <= cv_rs && rs_no <= cv_rs_no,
            "{name}: bad-2.0 right of the strip {rs} / {rs_no} vs OpenCV {cv_rs} / {cv_rs_no}"
        );
        assert!(
            ours_all <= cv_all,
            "{name}: bad-2.0 (all) {ours_all} vs OpenCV {cv_all}"
        );
        assert!(
            ours_no <= cv_no,
            "{name}: bad-2.0 (non-occluded) {ours_no} vs OpenCV {cv_no}"
        );
    }
}
