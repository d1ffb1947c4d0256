//! The matcher's output: a disparity map in OpenCV's fixed point.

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
}
