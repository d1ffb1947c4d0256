//! Labelled image sets beside YOLO label folders: COCO ground-truth JSON (images, boxes `[x, y, w, h]` in
//! pixels with the image spanning `0..width`, categories) and the class names of an ultralytics
//! `data.yaml` (`names:` as a list or as `id: name` pairs). Boxes come out in truss's pixel convention (the
//! centre of the top-left pixel is `(0, 0)`), as [`crate::YoloLabel`]s whose class is the category's
//! position among the categories sorted by id.

use std::collections::HashMap;
use std::path::Path;

use serde::Deserialize;
use truss_core::BBox;
use yaml_rust2::Yaml;

use crate::{IoError, YoloLabel};

/// The largest `data.yaml` read: real ones are a few hundred bytes.
const MAX_DATA_YAML_BYTES: u64 = 1 << 20;

/// One image of a COCO file and its labels.
#[derive(Debug, Clone, PartialEq)]
pub struct CocoImage {
    /// The image's `file_name`.
    pub file_name: String,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Its boxes (class: the category's index in [`CocoLabels::names`]; `line` 0).
    pub labels: Vec<YoloLabel>,
}

/// A COCO ground-truth file.
#[derive(Debug, Clone, PartialEq)]
pub struct CocoLabels {
    /// Category names, sorted by category id.
    pub names: Vec<String>,
    /// The images, in file order.
    pub images: Vec<CocoImage>,
}

#[derive(Deserialize)]
struct RawCoco {
    images: Vec<RawImage>,
    #[serde(default)]
    annotations: Vec<RawAnnotation>,
    categories: Vec<RawCategory>,
}

#[derive(Deserialize)]
struct RawImage {
    id: i64,
    file_name: String,
    width: u32,
    height: u32,
}

#[derive(Deserialize)]
struct RawAnnotation {
    image_id: i64,
    category_id: i64,
    bbox: Vec<f64>,
    #[serde(default)]
    iscrowd: u8,
}

#[derive(Deserialize)]
struct RawCategory {
    id: i64,
    name: String,
}

/// Reads a COCO ground-truth JSON file.
///
/// # Errors
/// [`IoError::Json`] naming the file and what is wrong: JSON that does not parse or lacks `images` /
/// `categories`, an annotation of an unknown image or category, a `bbox` that is not four finite numbers
/// with positive width and height, a crowd annotation (`iscrowd: 1`, not supported), a duplicate id.
pub fn read_coco_labels(path: &Path) -> Result<CocoLabels, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::os(path, e))?;
    let err = |message: String| IoError::Json {
        path: path.to_owned(),
        message,
    };
    let raw: RawCoco = serde_json::from_str(&text).map_err(|e| err(format!("not a COCO file: {e}")))?;
    let mut cats: Vec<&RawCategory> = raw.categories.iter().collect();
    cats.sort_by_key(|c| c.id);
    if let Some(w) = cats.windows(2).find(|w| w[0].id == w[1].id) {
        return Err(err(format!("category id {} appears twice", w[0].id)));
    }
    let cat_index: HashMap<i64, u32> = cats.iter().enumerate().map(|(i, c)| (c.id, i as u32)).collect();
    let mut image_index = HashMap::new();
    let mut images = Vec::with_capacity(raw.images.len());
    for (i, im) in raw.images.iter().enumerate() {
        if image_index.insert(im.id, i).is_some() {
            return Err(err(format!("image id {} appears twice", im.id)));
        }
        images.push(CocoImage {
            file_name: im.file_name.clone(),
            width: im.width,
            height: im.height,
            labels: Vec::new(),
        });
    }
    for (k, a) in raw.annotations.iter().enumerate() {
        let at = format!(
            "annotation {} (image {}, category {})",
            k + 1,
            a.image_id,
            a.category_id
        );
        let &image = image_index
            .get(&a.image_id)
            .ok_or_else(|| err(format!("{at}: no image has id {}", a.image_id)))?;
        let &class = cat_index
            .get(&a.category_id)
            .ok_or_else(|| err(format!("{at}: no category has id {}", a.category_id)))?;
        if a.iscrowd != 0 {
            return Err(err(format!(
                "{at}: crowd annotations (iscrowd {}) are not supported",
                a.iscrowd
            )));
        }
        let [x, y, w, h] = a.bbox[..] else {
            return Err(err(format!(
                "{at}: bbox needs 4 numbers [x, y, w, h], found {}",
                a.bbox.len()
            )));
        };
        if ![x, y, w, h].iter().all(|v| v.is_finite()) || w <= 0.0 || h <= 0.0 {
            return Err(err(format!(
                "{at}: bbox {:?} needs finite numbers and a positive width and height",
                a.bbox
            )));
        }
        images[image].labels.push(YoloLabel {
            class,
            bbox: BBox::new(
                (x - 0.5) as f32,
                (y - 0.5) as f32,
                (x + w - 0.5) as f32,
                (y + h - 0.5) as f32,
            ),
            line: 0,
        });
    }
    Ok(CocoLabels {
        names: cats.into_iter().map(|c| c.name.clone()).collect(),
        images,
    })
}

/// The class names of an ultralytics dataset file (`data.yaml`): `names: [a, b]`, or `names:` with
/// `0: a`, `1: b`, ... (ids from 0 without gaps).
///
/// # Errors
/// [`IoError::MissingFile`], a file over 1 MiB or not YAML, no `names` key, names that are not strings,
/// ids that are not 0, 1, 2, ... ([`IoError::Dataset`] naming the file).
pub fn read_dataset_names(path: &Path) -> Result<Vec<String>, IoError> {
    let err = |message: String| IoError::Dataset {
        path: path.to_owned(),
        message,
    };
    let meta = std::fs::metadata(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => IoError::MissingFile {
            path: path.to_owned(),
            referenced_by: "--data".to_owned(),
        },
        _ => IoError::os(path, e),
    })?;
    if meta.len() > MAX_DATA_YAML_BYTES {
        return Err(err(format!(
            "{} bytes is too large for a dataset file (at most {MAX_DATA_YAML_BYTES})",
            meta.len()
        )));
    }
    let text = std::fs::read_to_string(path).map_err(|e| IoError::os(path, e))?;
    let docs = crate::yaml_file::load(&text, path).map_err(|e| match e {
        IoError::Camera { message, .. } => err(message.replace("camera files", "dataset files")),
        other => other,
    })?;
    let names = docs
        .first()
        .map(|d| &d["names"])
        .filter(|n| !n.is_badvalue())
        .ok_or_else(|| err("no `names:` key (the class names, in id order)".to_owned()))?;
    let name = |v: &Yaml| -> Result<String, IoError> {
        match v {
            Yaml::String(s) => Ok(s.clone()),
            Yaml::Integer(i) => Ok(i.to_string()),
            other => Err(err(format!(
                "class name {} is not a string",
                crate::yaml_file::show(other)
            ))),
        }
    };
    match names {
        Yaml::Array(items) => items.iter().map(name).collect(),
        Yaml::Hash(pairs) => {
            let mut out = Vec::with_capacity(pairs.len());
            for (i, (k, v)) in pairs.iter().enumerate() {
                if k.as_i64() != Some(i as i64) {
                    return Err(err(format!(
                        "names: id {} where {i} was expected (ids run 0, 1, 2, ... in order)",
                        crate::yaml_file::show(k)
                    )));
                }
                out.push(name(v)?);
            }
            Ok(out)
        }
        other => Err(err(format!(
            "names: {} is neither a list nor `id: name` pairs",
            crate::yaml_file::show(other)
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("truss-label-sets-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_default();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap_or_default();
        p
    }

    #[test]
    fn coco_boxes_shift_into_pixel_centres_and_classes_follow_category_ids() {
        let p = temp(
            "a.json",
            r#"{"images": [{"id": 5, "file_name": "x.jpg", "width": 100, "height": 50}],
                "annotations": [{"image_id": 5, "category_id": 9, "bbox": [10, 20, 30, 5], "iscrowd": 0}],
                "categories": [{"id": 9, "name": "red"}, {"id": 2, "name": "green"}]}"#,
        );
        let c = read_coco_labels(&p).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.names, ["green", "red"]);
        assert_eq!(c.images.len(), 1);
        assert_eq!(c.images[0].labels[0].class, 1);
        assert_eq!(c.images[0].labels[0].bbox, BBox::new(9.5, 19.5, 39.5, 24.5));
    }

    #[test]
    fn bad_coco_files_say_what_is_wrong() {
        let base = |ann: &str| {
            format!(
                r#"{{"images": [{{"id": 1, "file_name": "x.jpg", "width": 10, "height": 10}}],
                    "annotations": [{ann}], "categories": [{{"id": 0, "name": "g"}}]}}"#
            )
        };
        for (ann, says) in [
            (
                r#"{"image_id": 2, "category_id": 0, "bbox": [0, 0, 1, 1]}"#,
                "no image has id 2",
            ),
            (
                r#"{"image_id": 1, "category_id": 3, "bbox": [0, 0, 1, 1]}"#,
                "no category has id 3",
            ),
            (
                r#"{"image_id": 1, "category_id": 0, "bbox": [0, 0, 1]}"#,
                "needs 4 numbers",
            ),
            (
                r#"{"image_id": 1, "category_id": 0, "bbox": [0, 0, 0, 1]}"#,
                "positive width",
            ),
            (
                r#"{"image_id": 1, "category_id": 0, "bbox": [0, 0, 1, 1], "iscrowd": 1}"#,
                "crowd annotations",
            ),
        ] {
            let p = temp("bad.json", &base(ann));
            let e = read_coco_labels(&p).map(|_| ()).unwrap_err().to_string();
            assert!(e.contains(says) && e.contains("bad.json"), "{ann}: {e}");
        }
        let p = temp("notcoco.json", "[1, 2]");
        let e = read_coco_labels(&p).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("not a COCO file"), "{e}");
    }

    #[test]
    fn dataset_names_as_list_or_pairs() {
        let list = temp("list.yaml", "path: .\nnames: [green, red]\n");
        assert_eq!(read_dataset_names(&list).unwrap_or_default(), ["green", "red"]);
        let pairs = temp("pairs.yaml", "names:\n  0: truss\n  1: fruit_mature\n");
        assert_eq!(
            read_dataset_names(&pairs).unwrap_or_default(),
            ["truss", "fruit_mature"]
        );
        let gap = temp("gap.yaml", "names:\n  0: a\n  2: b\n");
        let e = read_dataset_names(&gap).unwrap_err().to_string();
        assert!(e.contains("id 2 where 1"), "{e}");
        let none = temp("none.yaml", "path: .\n");
        assert!(
            read_dataset_names(&none)
                .unwrap_err()
                .to_string()
                .contains("no `names:`")
        );
    }
}
