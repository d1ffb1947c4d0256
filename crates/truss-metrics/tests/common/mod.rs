//! What the COCOeval golden tests share: reading a committed fixture written by `tools/golden/`, its
//! boxes, categories and images, and the comparison within the bar.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, dead_code)] // tests fail loudly

use std::collections::BTreeMap;

use serde_json::Value;
use truss_core::BBox;

/// The bar: truss's values equal COCOeval's within this.
pub const TOLERANCE: f64 = 1e-4;

/// The fixture `tests/fixtures/NAME`.
pub fn fixture(name: &str) -> Value {
    let path = format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A JSON array of numbers.
pub fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// A COCO `[x, y, w, h]` as a box (no pixel-convention shift: labels and detections are alike).
pub fn bbox(v: &Value) -> BBox {
    let n: Vec<f32> = numbers(v).into_iter().map(|x| x as f32).collect();
    BBox::new(n[0], n[1], n[0] + n[2], n[1] + n[3])
}

/// A ground-truth document's categories as (id, name) in id order: a category's index there is its class.
pub fn categories(gt: &Value) -> Vec<(i64, String)> {
    let mut cats: Vec<(i64, String)> = gt["categories"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["id"].as_i64().unwrap(), c["name"].as_str().unwrap().to_owned()))
        .collect();
    cats.sort();
    cats
}

/// The class (index in `cats`) of a `category_id`.
pub fn class(cats: &[(i64, String)], id: &Value) -> usize {
    cats.iter().position(|c| c.0 == id.as_i64().unwrap()).unwrap()
}

/// One empty `T` per image of a ground-truth document, by image id (COCOeval's order).
pub fn by_image<T: Default>(gt: &Value) -> BTreeMap<i64, T> {
    gt["images"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| (i["id"].as_i64().unwrap(), T::default()))
        .collect()
}

/// truss's `ours` equals COCOeval's `coco` within [`TOLERANCE`].
pub fn close(what: &str, ours: f64, coco: &Value) {
    let coco = coco.as_f64().unwrap();
    assert!(
        (ours - coco).abs() <= TOLERANCE,
        "{what}: truss {ours}, COCOeval {coco}"
    );
}
