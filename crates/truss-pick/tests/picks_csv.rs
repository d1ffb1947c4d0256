//! `picks.csv` round trips exactly and refuses what it cannot read with the line and column.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests fail loudly

use truss_core::{TOMATO_KEYPOINT_NAMES, TOMATO_KEYPOINTS};
use truss_pick::{
    FruitPick, Geometry, Keypoint, PickError, PickStatus, picks_header, read_picks, write_picks,
};

fn picks() -> Vec<FruitPick> {
    let kp = |i: usize| Keypoint {
        x: 10.25 + i as f64,
        y: 0.1 + 1.0 / 3.0 * i as f64,
        confidence: 0.9 - 0.1 * i as f64,
    };
    let full = Geometry {
        q1: Some([0.0, -1.0, 0.0]),
        q1_seed: Some([0.0, -0.6, 0.8]),
        centre_m: None,
        p3_m: Some([0.001, -0.0125, 0.4]),
        p4_m: Some([1e-5, -0.03, 0.4012345678901234]),
        p_seed_m: None,
        cut_m: Some([-0.0, -0.0225, 0.41]),
        pedicel_dir: Some([0.6, -0.8, 0.0]),
        approach: Some([0.0, 0.0, 1.0]),
    };
    vec![
        FruitPick {
            frame: 3,
            fruit: 0,
            class_id: 2,
            class: "ripe".into(),
            score: 0.8765,
            keypoints: std::array::from_fn(kp),
            p3_px: [100.0, 80.5],
            p4_px: Some([101.0, 64.25]),
            p_px: Some([100.5, 72.375]),
            pedicel: Some(4),
            camera: full,
            track: Geometry {
                cut_m: Some([1.5, -0.0225, 0.41]),
                ..full
            },
            status: PickStatus::Crowded,
        },
        FruitPick {
            frame: 3,
            fruit: 1,
            class_id: 0,
            class: "raw".into(),
            score: 0.3,
            keypoints: [Keypoint::default(); TOMATO_KEYPOINTS],
            p3_px: [0.0, 0.0],
            p4_px: None,
            p_px: None,
            pedicel: None,
            camera: Geometry::default(),
            track: Geometry::default(),
            status: PickStatus::KeypointsNotConfident,
        },
    ]
}

#[test]
fn picks_round_trip_exactly() {
    let mut out = Vec::new();
    write_picks(&mut out, &picks()).unwrap();
    let text = String::from_utf8(out.clone()).unwrap();
    let header = text.lines().next().unwrap();
    assert!(header.starts_with("frame,fruit,class_id,class,score,p1_x,p1_y,p1_conf,"));
    assert!(
        header.contains(",cam_cut_x_m,cam_cut_y_m,cam_cut_z_m,") && header.contains(",track_p_seed_z_m,")
    );
    assert!(header.ends_with(",track_approach_z,status"));
    assert_eq!(
        picks_header().len(),
        5 + 3 * TOMATO_KEYPOINT_NAMES.len() + 7 + 2 * 9 * 3 + 1
    );
    assert_eq!(read_picks(out.as_slice()).unwrap(), picks());
    // Status names as written.
    assert!(text.lines().nth(1).unwrap().ends_with(",crowded"));
    for s in PickStatus::ALL {
        assert_eq!(PickStatus::from_name(s.name()), Some(s));
    }
}

#[test]
fn unreadable_files_name_the_line_and_column() {
    let mut out = Vec::new();
    write_picks(&mut out, &picks()).unwrap();
    let text = String::from_utf8(out).unwrap();
    let bad = text.replacen("ripe,0.8765", "ripe,high", 1);
    let e = read_picks(bad.as_bytes()).unwrap_err().to_string();
    assert!(e.contains("line 2") && e.contains("column score"), "{e}");
    let bad = text.replace(",crowded", ",eaten");
    let e = read_picks(bad.as_bytes()).unwrap_err().to_string();
    assert!(e.contains("unknown status \"eaten\""), "{e}");
    let e = read_picks("frame,fruit\n".as_bytes()).unwrap_err();
    assert!(matches!(e, PickError::Csv { line: 1, .. }), "{e}");
    let short = format!("{}\n3,0,1\n", picks_header().join(","));
    assert!(
        read_picks(short.as_bytes())
            .unwrap_err()
            .to_string()
            .contains("3 fields")
    );
    let mut odd = picks();
    odd[0].class = "ripe, mostly".into();
    assert!(write_picks(Vec::new(), &odd).is_err());
}
