//! Keypoint metrics on hand-built fixtures whose values are known in closed form.

use super::*;

/// A label with a 100 x 100 box at `x`, area 1e4, all five keypoints visible on a cross.
fn label(class: usize, x: f64) -> KeypointGt {
    KeypointGt {
        class,
        bbox: BBox::new(x as f32, 0.0, x as f32 + 100.0, 100.0),
        area: 1e4,
        keypoints: vec![
            [x + 40.0, 10.0, 2.0],
            [x + 60.0, 10.0, 2.0],
            [x + 50.0, 95.0, 2.0],
            [x + 5.0, 50.0, 2.0],
            [x + 95.0, 50.0, 1.0],
        ],
    }
}

/// A detection with the label's keypoints moved by `offsets[i]` pixels along x.
fn detection(gt: &KeypointGt, class: usize, score: f32, offsets: [f64; 5]) -> KeypointDt {
    KeypointDt {
        class,
        score,
        keypoints: gt
            .keypoints
            .iter()
            .zip(offsets)
            .map(|(k, o)| [k[0] + o, k[1], 0.9])
            .collect(),
    }
}

/// The offset at which one keypoint's term is `term`: `d² = −2 s² k² ln(term)`.
fn offset_for(term: f64, sigma: f64, area: f64) -> f64 {
    (-2.0 * area * (2.0 * sigma).powi(2) * term.ln()).sqrt()
}

#[test]
fn oks_is_cocos_formula() {
    let gt = label(0, 0.0);
    // Terms 1, 0.9, 0.8, 0.7, 0.6 -> OKS 0.8.
    let terms = [1.0, 0.9, 0.8, 0.7, 0.6];
    let mut offsets = [0.0; 5];
    for i in 0..5 {
        offsets[i] = offset_for(terms[i], TOMATO_SIGMAS[i], gt.area);
    }
    let d = detection(&gt, 0, 0.9, offsets);
    assert!((oks(&gt, &d.keypoints, &TOMATO_SIGMAS) - 0.8).abs() < 1e-9);
    // A keypoint that is not labelled takes no part, however far off.
    let mut partly = gt.clone();
    partly.keypoints[4][2] = 0.0;
    let mut far = d.clone();
    far.keypoints[4][0] += 1000.0;
    assert!((oks(&partly, &far.keypoints, &TOMATO_SIGMAS) - 0.85).abs() < 1e-9);
    // Nothing labelled: the distance outside the box grown by its size (here 0 inside it, 100 px beyond).
    let mut none = gt.clone();
    for k in &mut none.keypoints {
        k[2] = 0.0;
    }
    assert!((oks(&none, &d.keypoints, &TOMATO_SIGMAS) - 1.0).abs() < 1e-12);
    let mut outside = d;
    outside.keypoints[0][0] = 300.0; // the grown box ends at x = 200
    let e: f64 = 100.0 * 100.0 / (2.0 * TOMATO_SIGMAS[0]).powi(2) / gt.area / 2.0;
    let want = (4.0 + (-e).exp()) / 5.0;
    assert!((oks(&none, &outside.keypoints, &TOMATO_SIGMAS) - want).abs() < 1e-12);
}

/// One label, one detection at OKS 0.72: a hit at thresholds 0.50..0.70 (5 of 10), a miss above. With
/// one of each AP is 1 at those and 0 at the others: AP50 1, AP75 0, AP 0.5.
#[test]
fn oks_thresholds_split_a_loose_detection() {
    let gt = label(0, 0.0);
    let mut offsets = [0.0; 5];
    for (i, o) in offsets.iter_mut().enumerate() {
        *o = offset_for(0.72, TOMATO_SIGMAS[i], gt.area);
    }
    let d = detection(&gt, 0, 0.5, offsets);
    assert!((oks(&gt, &d.keypoints, &TOMATO_SIGMAS) - 0.72).abs() < 1e-9);
    let images = [ImageKeypoints {
        gt: vec![gt],
        dt: vec![d],
    }];
    let f = keypoint_ap(&images, &Selection::Class(0), &TOMATO_SIGMAS).unwrap_or_default();
    assert!(
        (f.ap50.unwrap_or(0.0) - 1.0).abs() < 1e-12 && f.ap75 == Some(0.0),
        "{f:?}"
    );
    assert!((f.ap50_95.unwrap_or(0.0) - 0.5).abs() < 1e-12, "{f:?}");
    assert_eq!((f.labels, f.detections, f.recall50), (1, 1, 1.0));
}

/// Two labels, three detections ranked hit, miss, hit (exact keypoints): precision 1, 1/2, 2/3 at recall
/// 1/2, 1/2, 1; the envelope 1, 2/3, 2/3; AP = (51 + 50 · 2/3) / 101 at every threshold.
#[test]
fn closed_form_two_labels_three_detections() {
    let (a, b) = (label(0, 0.0), label(0, 300.0));
    let stray = label(0, 600.0);
    let images = [ImageKeypoints {
        dt: vec![
            detection(&a, 0, 0.9, [0.0; 5]),
            detection(&stray, 0, 0.8, [0.0; 5]),
            detection(&b, 0, 0.7, [0.0; 5]),
        ],
        gt: vec![a, b],
    }];
    let f = keypoint_ap(&images, &Selection::Class(0), &TOMATO_SIGMAS).unwrap_or_default();
    let expected = (51.0 + 50.0 * 2.0 / 3.0) / 101.0;
    assert!((f.ap50.unwrap_or(0.0) - expected).abs() < 1e-12, "{f:?}");
    assert!((f.ap50_95.unwrap_or(0.0) - expected).abs() < 1e-12, "{f:?}");
}

/// A detection on a label with no labelled keypoint is ignored, not a false positive: with it ranked
/// first, AP stays 1 (as a false positive it would leave precision 1/2 at full recall: AP 0.5).
#[test]
fn detections_on_ignored_labels_are_neither_hit_nor_miss() {
    let a = label(0, 0.0);
    let mut hidden = label(0, 300.0);
    for k in &mut hidden.keypoints {
        k[2] = 0.0;
    }
    let images = [ImageKeypoints {
        dt: vec![
            detection(&hidden, 0, 0.9, [0.0; 5]),
            detection(&a, 0, 0.8, [0.0; 5]),
        ],
        gt: vec![a, hidden],
    }];
    let f = keypoint_ap(&images, &Selection::Class(0), &TOMATO_SIGMAS).unwrap_or_default();
    assert_eq!((f.labels, f.ignored_labels, f.detections), (1, 1, 2));
    assert!((f.ap50.unwrap_or(0.0) - 1.0).abs() < 1e-12, "{f:?}");
    // Only ignored labels: no AP (COCOeval's -1).
    let only = [ImageKeypoints {
        gt: vec![images[0].gt[1].clone()],
        dt: vec![images[0].dt[0].clone()],
    }];
    let f = keypoint_ap(&only, &Selection::Class(0), &TOMATO_SIGMAS).unwrap_or_default();
    assert_eq!(f.ap50, None);
}

#[test]
fn at_most_twenty_detections_per_image_are_scored() {
    let a = label(0, 0.0);
    let mut dt: Vec<KeypointDt> = (0..MAX_DETS)
        .map(|i| detection(&label(0, 1000.0 + 200.0 * i as f64), 0, 0.9, [0.0; 5]))
        .collect();
    dt.push(detection(&a, 0, 0.1, [0.0; 5]));
    let images = [ImageKeypoints { gt: vec![a], dt }];
    let f = keypoint_ap(&images, &Selection::Class(0), &TOMATO_SIGMAS).unwrap_or_default();
    assert_eq!((f.detections, f.ap50), (MAX_DETS, Some(0.0)));
}

/// PCK@0.05 of a 100 px box: 5 px. Offsets 0, 3, 5 (the boundary), 5.1, 20: three correct of five; a
/// second, missed label adds five wrong ones.
#[test]
fn pck_counts_keypoints_within_the_share_of_the_box() {
    let a = label(0, 0.0);
    let missed = label(0, 300.0);
    let d = detection(&a, 0, 0.9, [0.0, 3.0, 5.0, 5.1, 20.0]);
    let images = [ImageKeypoints {
        gt: vec![a, missed],
        dt: vec![d],
    }];
    let f = pck(&images, &Selection::Class(0), &TOMATO_SIGMAS, PCK_ALPHA).unwrap_or_default();
    assert_eq!((f.correct, f.keypoints, f.matched_keypoints), (3, 10, 5));
    assert!(
        (f.pck - 0.3).abs() < 1e-12 && (f.pck_matched - 0.6).abs() < 1e-12,
        "{f:?}"
    );
}

#[test]
fn classes_are_kept_apart_unless_merged() {
    let a = label(1, 0.0);
    let d = detection(&a, 0, 0.9, [0.0; 5]);
    let images = [ImageKeypoints {
        gt: vec![a],
        dt: vec![d],
    }];
    let own = keypoint_ap(&images, &Selection::Class(1), &TOMATO_SIGMAS).unwrap_or_default();
    assert_eq!(own.ap50, Some(0.0));
    let any = keypoint_ap(&images, &Selection::Agnostic(vec![0, 1]), &TOMATO_SIGMAS).unwrap_or_default();
    assert_eq!(any.ap50.map(|v| (v - 1.0).abs() < 1e-12), Some(true));
}

#[test]
fn wrong_keypoint_counts_and_bad_sigmas_are_errors() {
    let a = label(0, 0.0);
    let mut d = detection(&a, 0, 0.9, [0.0; 5]);
    d.keypoints.pop();
    let images = [ImageKeypoints {
        gt: vec![a],
        dt: vec![d],
    }];
    let e = keypoint_ap(&images, &Selection::Class(0), &TOMATO_SIGMAS);
    assert_eq!(
        e,
        Err(KeypointError::Count {
            what: "detection",
            image: 0,
            index: 0,
            found: 4,
            expected: 5
        })
    );
    assert!(matches!(
        pck(&[], &Selection::Class(0), &[0.05, -1.0], PCK_ALPHA),
        Err(KeypointError::Sigmas { .. })
    ));
    assert!(keypoint_ap(&[], &Selection::Class(0), &[]).is_err());
}
