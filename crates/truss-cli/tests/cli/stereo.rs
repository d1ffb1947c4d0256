//! `truss calib` and `truss stereo` as a user runs them, on the shared reference data.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use crate::common::{data, json_number, truss};
use std::process::Command;

#[test]
fn calib_then_stereo_on_the_opencv_samples() {
    let Some(dir) = data("opencv-chessboard") else {
        return;
    };
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("truss-stereo-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    let cam = out.join("camera.yaml");
    let o = Command::new(env!("CARGO_BIN_EXE_truss"))
        .args([
            "calib",
            "--board",
            "9x6",
            "--square-m",
            "0.025",
            "--json",
            "--out",
        ])
        .arg(&cam)
        .arg("--left")
        .arg(dir.join("left*.jpg"))
        .arg("--right")
        .arg(dir.join("right*.jpg"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("\"views\": 13"), "{stdout}");
    let stereo_rms = json_number(&stdout, "stereo_rms_px");
    // OpenCV's stereoCalibrate on the same views: 0.447 px (tests/data/opencv_golden.json).
    assert!((stereo_rms - 0.447).abs() < 0.05, "{stdout}");
    // A detection on the board of view 03: disparities 140..185 px with f = 539 px and an 84 mm baseline put
    // the board 0.24..0.32 m away.
    let dets = out.join("dets.csv");
    // The outputs in a folder of their own (`out` holds the camera and detections files).
    let stereo_out = out.join("stereo");
    std::fs::write(
        &dets,
        "frame,class,score,x1,y1,x2,y2\n0,fruit_mature,0.9,240,80,300,140\n",
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_truss"))
        .arg("stereo")
        .arg(dir.join("left03.jpg"))
        .arg(dir.join("right03.jpg"))
        .arg("--camera")
        .arg(&cam)
        .arg("--out")
        .arg(&stereo_out)
        .arg("--detections")
        .arg(&dets)
        .args([
            "--min-disparity",
            "96",
            "--num-disparities",
            "112",
            "--mode",
            "sgbm",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let located = std::fs::read_to_string(stereo_out.join("detections_3d.csv")).unwrap();
    let mut lines = located.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| row[header.iter().position(|&h| h == name).unwrap()];
    // No right detections: located from the disparity, one radius (half the box's size at that depth,
    // 16 mm here) behind the board's surface.
    assert_eq!(column("method"), "disparity", "{located}");
    let z: f64 = column("z_m").parse().unwrap();
    assert!((0.24..0.34).contains(&z), "{located}");
    for f in [
        "disparity.png",
        "disparity_preview.png",
        "points.csv",
        "points.ply",
    ] {
        assert!(stereo_out.join(f).is_file(), "{f} missing");
    }
    let png = image::open(stereo_out.join("disparity.png")).unwrap();
    assert!(matches!(png, image::DynamicImage::ImageLuma16(_)));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn wrong_board_size_and_missing_files_are_clear_errors() {
    // The error of a calibration that must fail: it names what is wrong.
    let refused = |board: &str| {
        let o = Command::new(env!("CARGO_BIN_EXE_truss"))
            .args([
                "calib",
                "--board",
                board,
                "--left",
                "/nonexistent/x*.jpg",
                "--out",
                "/tmp/never.yaml",
            ])
            .output()
            .unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    assert!(refused("9by6").contains("9by6"));
    assert!(refused("9x6").contains("/nonexistent"));
}

#[test]
fn matcher_settings_outside_their_domain_are_refused_by_field() {
    // Refused before any image is read: each error names the field and what it may be.
    for (flags, field) in [
        (["--num-disparities", "50"], "num_disparities"),
        (["--block-size", "4"], "block_size"),
        (["--uniqueness-ratio", "101"], "uniqueness_ratio"),
        (["--min-disparity", "-2000"], "min_disparity"),
        (["--mode", "4way"], "mode"),
    ] {
        let mut args = vec![
            "stereo",
            "/nonexistent/l.png",
            "/nonexistent/r.png",
            "--out",
            "/tmp/never",
        ];
        args.extend_from_slice(&flags);
        let o = truss(&args);
        assert!(!o.status.success(), "{flags:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(field) && !err.contains("/nonexistent"),
            "{flags:?}: {err}"
        );
    }
    let o = truss(&[
        "calib", "--board", "9x6", "--left", "x*.jpg", "--out", "x.yaml", "--format", "xml",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("truss, opencv or ros"));
}

#[test]
fn a_ros_calibration_of_a_pair_is_two_rectified_files() {
    let Some(dir) = data("opencv-chessboard") else {
        return;
    };
    let out = crate::common::temp_dir("calib-ros");
    std::fs::create_dir_all(&out).unwrap();
    let left = out.join("pair.yaml");
    let o = truss(&[
        "calib",
        "--board",
        "9x6",
        "--format",
        "ros",
        "--left",
        dir.join("left0*.jpg").to_str().unwrap(),
        "--right",
        dir.join("right0*.jpg").to_str().unwrap(),
        "--out",
        left.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let right = out.join("pair_right.yaml");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains(&format!("wrote {}, {}", left.display(), right.display())),
        "{stdout}"
    );
    let (l, r) = (
        truss_io::read_camera_info(&left).unwrap(),
        truss_io::read_camera_info(&right).unwrap(),
    );
    // Rectified: one focal length, the right projection carrying -fx * baseline (about 84 mm here).
    assert_eq!(l.projection[0][0], r.projection[0][0]);
    let baseline = -r.projection[0][3] / r.projection[0][0];
    assert!((0.07..0.1).contains(&baseline), "{baseline}");
    let _ = std::fs::remove_dir_all(&out);
}
