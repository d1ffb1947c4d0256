//! Shared helpers of the truss-stereo integration tests.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

use truss_stereo::GrayImage;

/// `$TRUSS_DATA`, or `../shared/data` from the repository root; `None` (with a message) when absent.
pub fn data_dir(sub: &str) -> Option<PathBuf> {
    let root = std::env::var_os("TRUSS_DATA").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        PathBuf::from,
    );
    let dir = root.join(sub);
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("skipping: {} not found (set TRUSS_DATA)", dir.display());
        None
    }
}

/// The committed OpenCV golden values.
pub fn golden() -> serde_json::Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opencv_golden.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A JSON number.
pub fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap()
}

/// A JSON matrix (array of arrays of numbers).
pub fn mat(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_array().unwrap().iter().map(num).collect())
        .collect()
}

/// Loads an image file as gray (OpenCV luma for colour files).
pub fn load_gray(path: &std::path::Path) -> GrayImage {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    match img {
        image::DynamicImage::ImageLuma8(g) => {
            let (w, h) = g.dimensions();
            GrayImage::new(w, h, g.into_raw()).unwrap()
        }
        other => {
            let rgb = other.to_rgb8();
            let (w, h) = rgb.dimensions();
            GrayImage::from_rgb(&truss_core::RgbImage::new(w, h, rgb.into_raw()).unwrap())
        }
    }
}
