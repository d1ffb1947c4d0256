//! truss's detection AP against pycocotools' COCOeval on a committed fixture
//! (`tests/fixtures/coco_golden.json`, written by `tools/golden/coco_ap.py`): every category's AP50,
//! AP50-95 and recall, their means, and the class-agnostic figures (COCOeval with `useCats = 0`), within
//! 1e-4 (issue 24's bar; in practice they agree to rounding).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests fail loudly

use std::collections::BTreeMap;

mod common;

use common::{bbox, by_image, categories, class, close, fixture};
use serde_json::Value;
use truss_metrics::detection::{Dt, Gt, ImageBoxes, Selection, coco_ap};

/// The fixture's images in id order (COCOeval's), categories as indices in id order, and their names.
fn images(doc: &Value) -> (Vec<ImageBoxes>, Vec<String>) {
    let gt = &doc["ground_truth"];
    let cats = categories(gt);
    let class = |v: &Value| class(&cats, v);
    let mut by_id: BTreeMap<i64, ImageBoxes> = by_image(gt);
    for a in gt["annotations"].as_array().unwrap() {
        assert_eq!(a["iscrowd"], 0);
        let image = by_id.get_mut(&a["image_id"].as_i64().unwrap()).unwrap();
        image.gt.push(Gt {
            class: class(&a["category_id"]),
            bbox: bbox(&a["bbox"]),
        });
    }
    for d in doc["detections"].as_array().unwrap() {
        let image = by_id.get_mut(&d["image_id"].as_i64().unwrap()).unwrap();
        image.dt.push(Dt {
            class: class(&d["category_id"]),
            score: d["score"].as_f64().unwrap() as f32,
            bbox: bbox(&d["bbox"]),
        });
    }
    (
        by_id.into_values().collect(),
        cats.into_iter().map(|c| c.1).collect(),
    )
}

#[test]
fn ap_equals_cocoeval_on_the_fixture() {
    let doc = fixture("coco_golden.json");
    let (images, names) = images(&doc);
    let expected = &doc["expected"];
    // The fixture holds what the module must handle.
    assert!(images.iter().any(|i| i.gt.is_empty() && !i.dt.is_empty()));
    assert!(images.iter().any(|i| !i.gt.is_empty() && i.dt.is_empty()));
    assert!(
        images
            .iter()
            .any(|i| i.dt.len() > truss_metrics::detection::MAX_DETS)
    );
    let (mut sum50, mut sum) = (0.0, 0.0);
    for (k, name) in names.iter().enumerate() {
        let f = coco_ap(&images, &Selection::Class(k));
        let e = &expected["classes"][name];
        close(&format!("{name} AP50"), f.ap50.unwrap(), &e["ap50"]);
        close(&format!("{name} AP50-95"), f.ap50_95.unwrap(), &e["ap50_95"]);
        close(&format!("{name} recall"), f.recall, &e["recall50"]);
        sum50 += f.ap50.unwrap();
        sum += f.ap50_95.unwrap();
    }
    let n = names.len() as f64;
    close("mean AP50", sum50 / n, &expected["mean"]["ap50"]);
    close("mean AP50-95", sum / n, &expected["mean"]["ap50_95"]);
    let any = coco_ap(&images, &Selection::Agnostic((0..names.len()).collect()));
    let e = &expected["agnostic"];
    close("agnostic AP50", any.ap50.unwrap(), &e["ap50"]);
    close("agnostic AP50-95", any.ap50_95.unwrap(), &e["ap50_95"]);
    close("agnostic recall", any.recall, &e["recall50"]);
}
