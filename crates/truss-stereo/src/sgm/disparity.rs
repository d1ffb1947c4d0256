//! The matcher's output: a disparity map in OpenCV's fixed point, and its views as images.

use truss_core::{DepthImage, RgbImage};

use super::SgmParams;
use crate::StereoError;

/// Fixed-point scale of disparities (OpenCV's `StereoMatcher::DISP_SCALE`: 4 fractional bits).
pub const DISP_SCALE: i32 = 16;

/// A disparity map in OpenCV's fixed point (disparity × [`DISP_SCALE`]), invalid pixels at
/// `(min_disparity − 1) × DISP_SCALE`.
///
/// Not a `truss_core::Image`: its values are fixed-point disparities whose invalid value depends on the
/// search range, so reading a pixel means decoding it ([`Disparity::get`]), and a bare `Image<i16, 1>`
/// would hand out raw values that look like pixels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Disparity {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) invalid: i16,
    pub(super) data: Vec<i16>,
}

impl Disparity {
    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The fixed-point values, row-major.
    #[must_use]
    pub fn as_raw(&self) -> &[i16] {
        &self.data
    }

    /// The value marking invalid pixels.
    #[must_use]
    pub fn invalid_value(&self) -> i16 {
        self.invalid
    }

    /// Disparity in pixels at `(x, y)`, or `None` outside the image or where matching failed.
    #[must_use]
    pub fn get(&self, x: u32, y: u32) -> Option<f32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let v = self.data[y as usize * self.width as usize + x as usize];
        (v != self.invalid).then(|| f32::from(v) / DISP_SCALE as f32)
    }

    /// The map as `disparity.png` stores it: 16-bit disparity × 16, 0 = invalid (and negative disparities).
    #[must_use]
    pub fn to_png_u16(&self) -> Vec<u16> {
        self.data
            .iter()
            .map(|&v| {
                if v == self.invalid {
                    0
                } else {
                    u16::try_from(v).unwrap_or(0)
                }
            })
            .collect()
    }

    /// Number of valid pixels.
    #[must_use]
    pub fn valid_count(&self) -> usize {
        self.data.iter().filter(|&&v| v != self.invalid).count()
    }

    /// The map as `disparity.png` holds it: [`Disparity::to_png_u16`] with `1 / DISP_SCALE` pixels per unit.
    ///
    /// # Errors
    /// None in practice: the buffer has the map's size.
    pub fn to_depth_image(&self) -> Result<DepthImage, StereoError> {
        Ok(DepthImage::new(
            self.width,
            self.height,
            self.to_png_u16(),
            1.0 / f64::from(DISP_SCALE),
        )?)
    }

    /// The map in false colour over the searched range of `params`: far blue through green to near red,
    /// black where invalid (`disparity_preview.png`).
    #[must_use]
    pub fn preview(&self, params: &SgmParams) -> RgbImage {
        let (lo, hi) = (
            params.min_disparity as f32,
            (params.min_disparity + params.num_disparities as i32) as f32,
        );
        let mut out = RgbImage::black(self.width, self.height);
        let bytes = out.as_bytes_mut();
        for y in 0..self.height {
            for x in 0..self.width {
                let Some(d) = self.get(x, y) else { continue };
                let t = ((d - lo) / (hi - lo)).clamp(0.0, 1.0);
                let c = |v: f32| (v.clamp(0.0, 1.0) * 255.0) as u8;
                let i = (y as usize * self.width as usize + x as usize) * 3;
                bytes[i..i + 3].copy_from_slice(&[
                    c(2.0 * t - 0.5),
                    c(1.0 - (2.0 * t - 1.0).abs() * 1.2),
                    c(1.5 - 2.0 * t),
                ]);
            }
        }
        out
    }
}
