//! The whole pipeline on a real pair: our corners and calibration, our rectification, our matcher. The
//! disparity at each board corner must equal the corner's own rectified left-right offset (an independent
//! truth: sub-pixel corner positions, not image matching).

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly

mod common;

use truss_stereo::{
    BoardSize, CalibParams, CornerParams, RectifyMap, SgmParams, calibrate_camera, calibrate_stereo,
    compute_disparity, find_chessboard, rectify_stereo,
};

const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };

#[test]
fn disparity_at_board_corners_matches_the_corners() {
    let Some(dir) = common::data_dir("opencv-chessboard") else {
        return;
    };
    let object = BOARD.object_points(0.025);
    let names: Vec<String> = (1..=14)
        .filter(|&i| i != 10)
        .map(|i| format!("{i:02}.jpg"))
        .collect();
    let corners = |side: &str| -> Vec<Vec<[f64; 2]>> {
        names
            .iter()
            .map(|n| {
                find_chessboard(
                    &common::load_gray(&dir.join(format!("{side}{n}"))),
                    BOARD,
                    &CornerParams::default(),
                )
                .unwrap()
            })
            .collect()
    };
    let (lv, rv) = (corners("left"), corners("right"));
    let cp = CalibParams::default();
    let cl = calibrate_camera(&object, &lv, 640, 480, &cp).unwrap();
    let cr = calibrate_camera(&object, &rv, 640, 480, &cp).unwrap();
    let st = calibrate_stereo(&object, &lv, &rv, &cl, &cr, &cp).unwrap();
    let rect = rectify_stereo(
        &cl.intrinsics,
        &cl.distortion,
        &cr.intrinsics,
        &cr.distortion,
        &st.rotation,
        &st.translation,
    )
    .unwrap();
    let ml = RectifyMap::new(&cl.intrinsics, &cl.distortion, &rect.r1, &rect.p1);
    let mr = RectifyMap::new(&cr.intrinsics, &cr.distortion, &rect.r2, &rect.p2);
    // View 03: the board at about 0.3 m, disparities 140..185 px.
    let view = 2;
    let left = ml.remap(&common::load_gray(&dir.join("left03.jpg"))).unwrap();
    let right = mr.remap(&common::load_gray(&dir.join("right03.jpg"))).unwrap();
    let params = SgmParams {
        min_disparity: 96,
        num_disparities: 112,
        ..SgmParams::default()
    };
    let disp = compute_disparity(&left, &right, &params).unwrap();
    let mut errors = Vec::new();
    let mut vertical = 0.0f64;
    for (pl, pr) in lv[view].iter().zip(&rv[view]) {
        let a = rect
            .rectify_point(&cl.intrinsics, &cl.distortion, false, *pl)
            .unwrap();
        let b = rect
            .rectify_point(&cr.intrinsics, &cr.distortion, true, *pr)
            .unwrap();
        vertical = vertical.max((a[1] - b[1]).abs());
        let truth = a[0] - b[0];
        let est = disp.get(a[0].round() as u32, a[1].round() as u32).map(f64::from);
        errors.push(est.map_or(f64::INFINITY, |e| (e - truth).abs()));
    }
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    let within_1px = errors.iter().filter(|&&e| e < 1.0).count();
    eprintln!(
        "rectified rows differ by at most {vertical:.3} px; disparity error at corners: median {median:.3} px, {within_1px}/54 within 1 px"
    );
    // Rectification: corresponding corners on the same row.
    assert!(vertical < 1.0, "vertical disparity {vertical} px");
    assert!(median < 0.5, "median disparity error {median} px");
    assert!(within_1px >= 50, "{within_1px}/54 corners within 1 px");
}
