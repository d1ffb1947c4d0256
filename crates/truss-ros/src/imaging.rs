//! Image messages into truss's images: raw `sensor_msgs/Image` encodings, JPEG / PNG `CompressedImage`, and
//! image_transport's `compressedDepth` (a 12-byte header, then a PNG).

use image::DynamicImage;
use truss_core::{DepthImage, RgbImage};

use crate::messages::{CompressedMsg, ImageMsg};

/// Depth in truss's images: millimetres (the run directory's and RealSense's convention).
pub const DEPTH_SCALE_M: f64 = 0.001;

/// Bytes of the `compressedDepth` header: `int32` format, `float32` depthQuantA, `float32` depthQuantB.
const COMPRESSED_DEPTH_HEADER: usize = 12;

/// Rows of `bytes_per_row` bytes from a buffer with `step` bytes per row.
fn rows(msg: &ImageMsg, bytes_per_pixel: usize) -> Result<impl Iterator<Item = &[u8]>, String> {
    let row = msg.width as usize * bytes_per_pixel;
    let step = msg.step as usize;
    if step < row || msg.data.len() < step * (msg.height as usize).saturating_sub(1) + row {
        return Err(format!(
            "{}x{} {} image with step {} has {} bytes",
            msg.width,
            msg.height,
            msg.encoding,
            msg.step,
            msg.data.len()
        ));
    }
    Ok((0..msg.height as usize).map(move |y| &msg.data[y * step..y * step + row]))
}

/// A colour image from a raw message: `rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono8`.
///
/// # Errors
/// Another encoding, or a buffer shorter than its size says.
pub fn raw_rgb(msg: &ImageMsg) -> Result<RgbImage, String> {
    let (channels, order): (usize, [usize; 3]) = match msg.encoding.as_str() {
        "rgb8" => (3, [0, 1, 2]),
        "bgr8" => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" => (4, [2, 1, 0]),
        "mono8" | "8UC1" => (1, [0, 0, 0]),
        other => {
            return Err(format!(
                "colour encoding {other:?} is not supported (rgb8, bgr8, rgba8, bgra8, mono8)"
            ));
        }
    };
    let mut out = Vec::with_capacity(msg.width as usize * msg.height as usize * 3);
    for row in rows(msg, channels)? {
        if channels == 3 && order == [0, 1, 2] {
            out.extend_from_slice(row);
            continue;
        }
        for px in row.chunks_exact(channels) {
            out.extend([px[order[0]], px[order[1]], px[order[2]]]);
        }
    }
    RgbImage::new(msg.width, msg.height, out).map_err(|e| e.to_string())
}

/// A depth image from a raw message: `16UC1` / `mono16` in units of `scale_m` (ROS: millimetres), or `32FC1`
/// in metres (rounded to millimetres; NaN, infinite and non-positive depth become 0, depth beyond 65.535 m
/// too).
///
/// # Errors
/// Another encoding, or a buffer shorter than its size says.
pub fn raw_depth(msg: &ImageMsg, scale_m: f64) -> Result<DepthImage, String> {
    let n = msg.width as usize * msg.height as usize;
    let mut out = Vec::with_capacity(n);
    let big = msg.is_bigendian;
    let scale = match msg.encoding.as_str() {
        "16UC1" | "mono16" => {
            for row in rows(msg, 2)? {
                out.extend(row.chunks_exact(2).map(|b| {
                    if big {
                        u16::from_be_bytes([b[0], b[1]])
                    } else {
                        u16::from_le_bytes([b[0], b[1]])
                    }
                }));
            }
            scale_m
        }
        "32FC1" => {
            for row in rows(msg, 4)? {
                out.extend(row.chunks_exact(4).map(|b| {
                    let a = [b[0], b[1], b[2], b[3]];
                    let m = f64::from(if big {
                        f32::from_be_bytes(a)
                    } else {
                        f32::from_le_bytes(a)
                    });
                    metres_to_units(m)
                }));
            }
            DEPTH_SCALE_M
        }
        other => {
            return Err(format!(
                "depth encoding {other:?} is not supported (16UC1, mono16, 32FC1)"
            ));
        }
    };
    DepthImage::new(msg.width, msg.height, out, scale).map_err(|e| e.to_string())
}

/// Metres to millimetre units, 0 for no depth.
fn metres_to_units(m: f64) -> u16 {
    let units = (m / DEPTH_SCALE_M).round();
    if m.is_finite() && m > 0.0 && units <= f64::from(u16::MAX) {
        // In range by the test above.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let u = units as u16;
        u
    } else {
        0
    }
}

fn decode_image(bytes: &[u8]) -> Result<DynamicImage, String> {
    image::load_from_memory(bytes).map_err(|e| e.to_string())
}

/// A colour image from a `CompressedImage` (JPEG or PNG; the format string is not trusted, the bytes are).
///
/// # Errors
/// Bytes that do not decode, or a 16-bit image.
pub fn compressed_rgb(msg: &CompressedMsg) -> Result<RgbImage, String> {
    let img = decode_image(&msg.data)?;
    let rgb = match img {
        DynamicImage::ImageRgb8(rgb) => rgb,
        DynamicImage::ImageLuma8(_) | DynamicImage::ImageLumaA8(_) | DynamicImage::ImageRgba8(_) => {
            img.to_rgb8()
        }
        other => {
            return Err(format!(
                "compressed colour image must be 8-bit, found {:?}",
                other.color()
            ));
        }
    };
    let (w, h) = rgb.dimensions();
    RgbImage::new(w, h, rgb.into_raw()).map_err(|e| e.to_string())
}

/// A depth image from a `CompressedImage`: image_transport's `compressedDepth` (`16UC1; compressedDepth png`:
/// the 12-byte header, then a 16-bit PNG of the raw values; `32FC1; compressedDepth png`: a PNG of inverse
/// depth quantised as `depth = a / (value − b)`), or a plain 16-bit PNG.
///
/// # Errors
/// An unknown format or bytes that do not decode.
pub fn compressed_depth(msg: &CompressedMsg, scale_m: f64) -> Result<DepthImage, String> {
    let format = msg.format.as_str();
    let (png, quant, float) = if format.contains("compressedDepth") {
        if format.contains("rvl") {
            return Err(format!(
                "compressedDepth format {format:?}: RVL is not supported (png only)"
            ));
        }
        let head = msg
            .data
            .get(..COMPRESSED_DEPTH_HEADER)
            .ok_or_else(|| "compressedDepth message shorter than its 12-byte header".to_owned())?;
        let a = f32::from_le_bytes([head[4], head[5], head[6], head[7]]);
        let b = f32::from_le_bytes([head[8], head[9], head[10], head[11]]);
        (
            &msg.data[COMPRESSED_DEPTH_HEADER..],
            (f64::from(a), f64::from(b)),
            format.starts_with("32FC1"),
        )
    } else {
        (msg.data.as_slice(), (0.0, 0.0), false)
    };
    let img = decode_image(png)?;
    let DynamicImage::ImageLuma16(g) = img else {
        return Err(format!("depth PNG must be 16-bit grey, found {:?}", img.color()));
    };
    let (w, h) = g.dimensions();
    let raw = g.into_raw();
    if !float {
        return DepthImage::new(w, h, raw, scale_m).map_err(|e| e.to_string());
    }
    let (a, b) = quant;
    let data = raw
        .iter()
        .map(|&v| {
            if v == 0 {
                0
            } else {
                metres_to_units(a / (f64::from(v) - b))
            }
        })
        .collect();
    DepthImage::new(w, h, data, DEPTH_SCALE_M).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(encoding: &str, width: u32, step: u32, data: Vec<u8>, big: bool) -> ImageMsg {
        ImageMsg {
            stamp_ns: 0,
            frame_id: String::new(),
            width,
            height: 1,
            encoding: encoding.to_owned(),
            is_bigendian: big,
            step,
            data,
        }
    }

    #[test]
    fn colour_orders_and_padding() {
        let bgr = raw_rgb(&msg("bgr8", 1, 4, vec![1, 2, 3, 9], false)).unwrap();
        assert_eq!(bgr.as_slice(), &[3, 2, 1]);
        let bgra = raw_rgb(&msg("bgra8", 1, 4, vec![1, 2, 3, 4], false)).unwrap();
        assert_eq!(bgra.as_slice(), &[3, 2, 1]);
        let mono = raw_rgb(&msg("mono8", 2, 2, vec![5, 6], false)).unwrap();
        assert_eq!(mono.as_slice(), &[5, 5, 5, 6, 6, 6]);
        assert!(raw_rgb(&msg("yuv422", 1, 2, vec![0, 0], false)).is_err());
        assert!(raw_rgb(&msg("rgb8", 2, 6, vec![0; 5], false)).is_err());
    }

    #[test]
    fn depth_endianness_and_float_metres() {
        let le = raw_depth(&msg("16UC1", 1, 2, vec![0x34, 0x12], false), 0.001).unwrap();
        let be = raw_depth(&msg("16UC1", 1, 2, vec![0x12, 0x34], true), 0.001).unwrap();
        assert_eq!(le.as_raw(), &[0x1234]);
        assert_eq!(be.as_raw(), &[0x1234]);
        let mut f = Vec::new();
        for m in [0.4567f32, f32::NAN, -1.0, 70.0] {
            f.extend(m.to_le_bytes());
        }
        let d = raw_depth(&msg("32FC1", 4, 16, f, false), 0.001).unwrap();
        assert_eq!(d.as_raw(), &[457, 0, 0, 0]);
    }
}
