//! truss's keypoint AP against pycocotools' COCOeval (`iouType='keypoints'`) on a committed fixture
//! (`tests/fixtures/coco_kpt_golden.json`, written by `tools/golden/coco_kpt_ap.py`): every category's
//! AP50, AP75, AP and recall at OKS 0.5, their means, and the class-agnostic figures (the fixture with one
//! category), within 1e-4 (the bar detection AP holds; in practice they agree to rounding).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests fail loudly

use std::collections::BTreeMap;

use serde_json::Value;
use truss_core::BBox;
use truss_metrics::detection::Selection;
use truss_metrics::keypoints::{
    ImageKeypoints, KeypointDt, KeypointGt, MAX_DETS, TOMATO_SIGMAS, keypoint_ap,
};

/// The bar: truss's values equal COCOeval's within this.
const TOLERANCE: f64 = 1e-4;

fn fixture() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/coco_kpt_golden.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// COCO's flat `[x, y, v, ...]` as triples.
fn triples(v: &Value) -> Vec<[f64; 3]> {
    numbers(v).chunks(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// The fixture's images in id order (COCOeval's), categories as indices in id order, and their names.
fn images(doc: &Value) -> (Vec<ImageKeypoints>, Vec<String>) {
    let gt = &doc["ground_truth"];
    let mut cats: Vec<(i64, String)> = gt["categories"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["id"].as_i64().unwrap(), c["name"].as_str().unwrap().to_owned()))
        .collect();
    cats.sort();
    let class = |v: &Value| cats.iter().position(|c| c.0 == v.as_i64().unwrap()).unwrap();
    let mut by_id: BTreeMap<i64, ImageKeypoints> = gt["images"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| (i["id"].as_i64().unwrap(), ImageKeypoints::default()))
        .collect();
    for a in gt["annotations"].as_array().unwrap() {
        assert_eq!(a["iscrowd"], 0);
        let b = numbers(&a["bbox"]);
        let image = by_id.get_mut(&a["image_id"].as_i64().unwrap()).unwrap();
        let g = KeypointGt {
            class: class(&a["category_id"]),
            bbox: BBox::new(
                b[0] as f32,
                b[1] as f32,
                (b[0] + b[2]) as f32,
                (b[1] + b[3]) as f32,
            ),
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
    let coco = coco.as_f64().unwrap();
    let ours = ours.unwrap();
    assert!(
        (ours - coco).abs() <= TOLERANCE,
        "{what}: truss {ours}, COCOeval {coco}"
    );
}

#[test]
fn keypoint_ap_equals_cocoeval_on_the_fixture() {
    let doc = fixture();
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
