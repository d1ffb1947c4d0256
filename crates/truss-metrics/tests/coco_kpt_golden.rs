//! truss's keypoint AP against pycocotools' COCOeval (`iouType='keypoints'`) on a committed fixture
//! (`tests/fixtures/coco_kpt_golden.json`, written by `tools/golden/coco_kpt_ap.py`): every category's
//! AP50, AP75, AP and recall at OKS 0.5, their means, and the class-agnostic figures (the fixture with one
//! category), within 1e-4 (the bar detection AP holds; in practice they agree to rounding).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests fail loudly

use std::collections::BTreeMap;

mod common;

use common::{bbox, by_image, categories, class, fixture, numbers};
use serde_json::Value;
use truss_metrics::detection::Selection;
use truss_metrics::keypoints::{
    ImageKeypoints, KeypointDt, KeypointGt, MAX_DETS, TOMATO_SIGMAS, keypoint_ap,
};

/// COCO's flat `[x, y, v, ...]` as triples.
fn triples(v: &Value) -> Vec<[f64; 3]> {
    numbers(v).chunks(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// The fixture's images in id order (COCOeval's), categories as indices in id order, and their names.
fn images(doc: &Value) -> (Vec<ImageKeypoints>, Vec<String>) {
    let gt = &doc["ground_truth"];
    let cats = categories(gt);
    let class = |v: &Value| class(&cats, v);
    let mut by_id: BTreeMap<i64, ImageKeypoints> = by_image(gt);
    for a in gt["annotations"].as_array().unwrap() {
        assert_eq!(a["iscrowd"], 0);
        let image = by_id.get_mut(&a["image_id"].as_i64().unwrap()).unwrap();
        let g = KeypointGt {
            class: class(&a["category_id"]),
            bbox: bbox(&a["bbox"]),
            area: a["area"].as_f64().unwrap(),
            keypoints: triples(&a["keypoints"]),
        };
        // truss derives COCOeval's `num_keypoints == 0` rule from the keypoints themselves.
        assert_eq!(g.ignored(), a["num_keypoints"].as_u64().unwrap() == 0);
        image.gt.push(g);
    }
    for d in doc["detections"].as_array().unwrap() {
        let image = by_id.get_mut(&d["image_id"].as_i64().unwrap()).unwrap();
        image.dt.push(KeypointDt {
            class: class(&d["category_id"]),
            score: d["score"].as_f64().unwrap() as f32,
            keypoints: triples(&d["keypoints"]),
        });
    }
    (
        by_id.into_values().collect(),
        cats.into_iter().map(|c| c.1).collect(),
    )
}

fn close(what: &str, ours: Option<f64>, coco: &Value) {
    common::close(what, ours.unwrap(), coco);
}

#[test]
fn keypoint_ap_equals_cocoeval_on_the_fixture() {
    let doc = fixture("coco_kpt_golden.json");
    assert_eq!(numbers(&doc["sigmas"]), TOMATO_SIGMAS.to_vec());
    let (images, names) = images(&doc);
    let expected = &doc["expected"];
    // The fixture holds what the module must handle.
    assert!(images.iter().any(|i| i.gt.is_empty() && !i.dt.is_empty()));
    assert!(images.iter().any(|i| !i.gt.is_empty() && i.dt.is_empty()));
    assert!(images.iter().any(|i| i.dt.len() > MAX_DETS));
    assert!(images.iter().flat_map(|i| &i.gt).any(KeypointGt::ignored));
    let (mut sum50, mut sum75, mut sum) = (0.0, 0.0, 0.0);
    for (k, name) in names.iter().enumerate() {
        let f = keypoint_ap(&images, &Selection::Class(k), &TOMATO_SIGMAS).unwrap();
        let e = &expected["classes"][name];
        close(&format!("{name} AP50"), f.ap50, &e["ap50"]);
        close(&format!("{name} AP75"), f.ap75, &e["ap75"]);
        close(&format!("{name} AP"), f.ap50_95, &e["ap50_95"]);
        close(&format!("{name} recall"), Some(f.recall50), &e["recall50"]);
        sum50 += f.ap50.unwrap();
        sum75 += f.ap75.unwrap();
        sum += f.ap50_95.unwrap();
    }
    let n = names.len() as f64;
    close("mean AP50", Some(sum50 / n), &expected["mean"]["ap50"]);
    close("mean AP75", Some(sum75 / n), &expected["mean"]["ap75"]);
    close("mean AP", Some(sum / n), &expected["mean"]["ap50_95"]);
    let any = keypoint_ap(
        &images,
        &Selection::Agnostic((0..names.len()).collect()),
        &TOMATO_SIGMAS,
    )
    .unwrap();
    let e = &expected["agnostic"];
    close("agnostic AP50", any.ap50, &e["ap50"]);
    close("agnostic AP75", any.ap75, &e["ap75"]);
    close("agnostic AP", any.ap50_95, &e["ap50_95"]);
    close("agnostic recall", Some(any.recall50), &e["recall50"]);
}
