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

/// Reads the single float32 array of an `.npz` file (zip of one `.npy`, deflated or stored): (rows, cols, values).
pub fn read_npz_f32(path: &std::path::Path) -> (usize, usize, Vec<f32>) {
    let bytes = std::fs::read(path).unwrap();
    // 1. Zip local file header.
    assert_eq!(&bytes[0..4], b"PK\x03\x04", "{}: not a zip file", path.display());
    let u16_at = |i: usize| usize::from(u16::from_le_bytes([bytes[i], bytes[i + 1]]));
    let u32_at = |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]) as usize;
    let method = u16_at(8);
    let compressed = u32_at(18);
    let start = 30 + u16_at(26) + u16_at(28);
    let raw = &bytes[start..start + compressed];
    let npy = match method {
        0 => raw.to_vec(),
        8 => miniz_oxide::inflate::decompress_to_vec(raw).unwrap(),
        m => panic!("zip method {m} not supported"),
    };
    // 2. npy header: magic, version, header length, then a Python dict literal.
    assert_eq!(&npy[0..6], b"\x93NUMPY");
    let (hlen, hstart) = if npy[6] == 1 {
        (usize::from(u16::from_le_bytes([npy[8], npy[9]])), 10)
    } else {
        (
            u32::from_le_bytes([npy[8], npy[9], npy[10], npy[11]]) as usize,
            12,
        )
    };
    let header = std::str::from_utf8(&npy[hstart..hstart + hlen]).unwrap();
    assert!(
        header.contains("'<f4'") && header.contains("False"),
        "unexpected npy header {header}"
    );
    let shape = &header[header.find('(').unwrap() + 1..header.find(')').unwrap()];
    let dims: Vec<usize> = shape
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse().unwrap())
        .collect();
    let data: Vec<f32> = npy[hstart + hlen..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    assert_eq!(data.len(), dims[0] * dims[1]);
    (dims[0], dims[1], data)
}

/// Known ground-truth pixels visible in the right image (same rule as `nonocc_mask` in
/// tools/golden/stereo_golden.py): `x − d` inside the image and no pixel with a disparity more than `margin`
/// larger landing on the same right pixel.
pub fn nonocc_mask(w: usize, h: usize, gt: &[f32], margin: f64) -> Vec<bool> {
    let mut mask = vec![false; w * h];
    for y in 0..h {
        let mut zbuf = vec![f64::NEG_INFINITY; w];
        let right_of = |x: usize| -> Option<usize> {
            let d = f64::from(gt[y * w + x]);
            if !d.is_finite() {
                return None;
            }
            let xr = (x as f64 - d + 0.5).floor();
            (xr >= 0.0 && xr < w as f64).then_some(xr as usize)
        };
        for x in 0..w {
            if let Some(xr) = right_of(x) {
                zbuf[xr] = zbuf[xr].max(f64::from(gt[y * w + x]));
            }
        }
        for x in 0..w {
            if let Some(xr) = right_of(x) {
                mask[y * w + x] = zbuf[xr] <= f64::from(gt[y * w + x]) + margin;
            }
        }
    }
    mask
}
