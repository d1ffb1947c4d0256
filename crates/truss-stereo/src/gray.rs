//! 8-bit grayscale images, the input of corner detection and matching.

use truss_core::RgbImage;

use crate::StereoError;

/// An 8-bit single-channel image, row-major.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GrayImage {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

/// OpenCV's fixed-point BT.601 luma weights (`cvtColor` RGB2GRAY): R, G, B scaled by 2^14.
const LUMA_WEIGHTS_Q14: [u32; 3] = [4899, 9617, 1868];
/// Fixed-point shift of [`LUMA_WEIGHTS_Q14`].
const LUMA_SHIFT: u32 = 14;

impl GrayImage {
    /// Wraps a buffer of `width * height` bytes.
    ///
    /// # Errors
    /// [`StereoError::InvalidParameter`] when the buffer length does not match.
    pub fn new(width: u32, height: u32, data: Vec<u8>) -> Result<Self, StereoError> {
        if data.len() != width as usize * height as usize {
            return Err(StereoError::InvalidParameter {
                name: "data.len()",
                value: data.len().to_string(),
                reason: "must equal width * height",
            });
        }
        Ok(Self { width, height, data })
    }

    /// Luma of an RGB image, rounded exactly as OpenCV's `cvtColor(.., COLOR_RGB2GRAY)`.
    #[must_use]
    pub fn from_rgb(rgb: &RgbImage) -> Self {
        let data = rgb
            .as_bytes()
            .chunks_exact(3)
            .map(|p| {
                let y = u32::from(p[0]) * LUMA_WEIGHTS_Q14[0]
                    + u32::from(p[1]) * LUMA_WEIGHTS_Q14[1]
                    + u32::from(p[2]) * LUMA_WEIGHTS_Q14[2];
                // Round half up, then shift back; the result is at most 255.
                u8::try_from((y + (1 << (LUMA_SHIFT - 1))) >> LUMA_SHIFT).unwrap_or(u8::MAX)
            })
            .collect();
        Self {
            width: rgb.width(),
            height: rgb.height(),
            data,
        }
    }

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

    /// The bytes, row-major.
    #[must_use]
    pub fn as_bytes(&self) -> &[u8] {
        &self.data
    }

    /// The value at `(x, y)`, clamped to the border (replicate).
    #[must_use]
    pub fn at_clamped(&self, x: i64, y: i64) -> u8 {
        let xi = x.clamp(0, i64::from(self.width) - 1);
        let yi = y.clamp(0, i64::from(self.height) - 1);
        #[allow(clippy::cast_sign_loss, clippy::cast_possible_truncation)]
        let i = yi as usize * self.width as usize + xi as usize;
        self.data[i]
    }

    /// Bilinear sample at `(x, y)` with replicated borders.
    #[must_use]
    pub fn bilinear(&self, x: f64, y: f64) -> f64 {
        let x0 = x.floor();
        let y0 = y.floor();
        let (fx, fy) = (x - x0, y - y0);
        #[allow(clippy::cast_possible_truncation)]
        let (xi, yi) = (x0 as i64, y0 as i64);
        let p = |dx: i64, dy: i64| f64::from(self.at_clamped(xi + dx, yi + dy));
        (1.0 - fy) * ((1.0 - fx) * p(0, 0) + fx * p(1, 0)) + fy * ((1.0 - fx) * p(0, 1) + fx * p(1, 1))
    }
}
