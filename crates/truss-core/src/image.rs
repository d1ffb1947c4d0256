//! Owned image buffers: one generic [`Image`] with `C` values per pixel ([`RgbImage`], [`GrayImage`]), and
//! the depth image.

use crate::CoreError;

/// A row-major image of `C` values of type `T` per pixel, `width · height · C` values in all.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image<T, const C: usize> {
    width: u32,
    height: u32,
    data: Vec<T>,
}

/// An 8-bit RGB image, row-major, 3 bytes per pixel.
pub type RgbImage = Image<u8, 3>;

/// An 8-bit single-channel image, row-major: the input of corner detection and matching.
pub type GrayImage = Image<u8, 1>;

/// Number of values for a `width` x `height` image with `channels` values per pixel.
fn buffer_len(width: u32, height: u32, channels: usize) -> usize {
    width as usize * height as usize * channels
}

/// [`CoreError::BufferSize`] when `found` is not the length of a `width` x `height` image of `channels`.
fn check_len(width: u32, height: u32, channels: usize, found: usize) -> Result<(), CoreError> {
    let expected = buffer_len(width, height, channels);
    if found == expected {
        return Ok(());
    }
    Err(CoreError::BufferSize {
        width,
        height,
        channels: u32::try_from(channels).unwrap_or(u32::MAX),
        expected,
        found,
    })
}

impl<T, const C: usize> Image<T, C> {
    /// Wraps a buffer of `width · height · C` values, row-major.
    ///
    /// # Errors
    /// [`CoreError::BufferSize`] when `data.len() != width * height * C`.
    pub fn new(width: u32, height: u32, data: Vec<T>) -> Result<Self, CoreError> {
        check_len(width, height, C, data.len())?;
        Ok(Self { width, height, data })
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

    /// The values, row-major, `C` per pixel.
    #[must_use]
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// The values, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// Consumes the image and returns its values.
    #[must_use]
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// The pixel at `(x, y)`, or `None` outside the image.
    #[must_use]
    pub fn get(&self, x: u32, y: u32) -> Option<[T; C]>
    where
        T: Copy,
    {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = (y as usize * self.width as usize + x as usize) * C;
        Some(std::array::from_fn(|c| self.data[i + c]))
    }
}

impl<T: Clone + Default, const C: usize> Image<T, C> {
    /// An image of zeros (black).
    #[must_use]
    pub fn black(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            data: vec![T::default(); buffer_len(width, height, C)],
        }
    }
}

impl<const C: usize> Image<u8, C> {
    /// The raw bytes, row-major, `C` per pixel.
    #[must_use]
    pub fn as_bytes(&self) -> &[u8] {
        &self.data
    }

    /// The raw bytes, mutable.
    pub fn as_bytes_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// Consumes the image and returns its bytes.
    #[must_use]
    pub fn into_bytes(self) -> Vec<u8> {
        self.data
    }
}

/// OpenCV's fixed-point BT.601 luma weights (`cvtColor` RGB2GRAY): R, G, B scaled by 2^14.
const LUMA_WEIGHTS_Q14: [u32; 3] = [4899, 9617, 1868];
/// Fixed-point shift of [`LUMA_WEIGHTS_Q14`].
const LUMA_SHIFT: u32 = 14;

impl GrayImage {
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

    /// The value at `(x, y)`, clamped to the border (replicate).
    #[must_use]
    pub fn at_clamped(&self, x: i64, y: i64) -> u8 {
        let xi = x.clamp(0, i64::from(self.width) - 1);
        let yi = y.clamp(0, i64::from(self.height) - 1);
        let i = yi as usize * self.width as usize + xi as usize;
        self.data[i]
    }

    /// Bilinear sample at `(x, y)` with replicated borders.
    #[must_use]
    pub fn bilinear(&self, x: f64, y: f64) -> f64 {
        let x0 = x.floor();
        let y0 = y.floor();
        let (fx, fy) = (x - x0, y - y0);
        let (xi, yi) = (x0 as i64, y0 as i64);
        let p = |dx: i64, dy: i64| f64::from(self.at_clamped(xi + dx, yi + dy));
        (1.0 - fy) * ((1.0 - fx) * p(0, 0) + fx * p(1, 0)) + fy * ((1.0 - fx) * p(0, 1) + fx * p(1, 1))
    }
}

/// A 16-bit depth image aligned to a colour image; `0` means no depth (RealSense convention).
///
/// Not an `Image<u16, 1>`: a raw value is a distance only with the sensor's `scale_m` and means "no depth"
/// at 0, so the scale travels with the buffer and pixels are read as metres ([`DepthImage::depth_m`]).
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    width: u32,
    height: u32,
    data: Vec<u16>,
    scale_m: f64,
}

impl DepthImage {
    /// Wraps a depth buffer whose units are `scale_m` metres.
    ///
    /// # Errors
    /// [`CoreError::BufferSize`] when `data.len() != width * height`.
    pub fn new(width: u32, height: u32, data: Vec<u16>, scale_m: f64) -> Result<Self, CoreError> {
        check_len(width, height, 1, data.len())?;
        Ok(Self {
            width,
            height,
            data,
            scale_m,
        })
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

    /// Metres per unit.
    #[must_use]
    pub fn scale_m(&self) -> f64 {
        self.scale_m
    }

    /// The raw units, row-major.
    #[must_use]
    pub fn as_raw(&self) -> &[u16] {
        &self.data
    }

    /// The raw value at `(x, y)`, or `None` outside the image.
    #[must_use]
    pub fn raw(&self, x: u32, y: u32) -> Option<u16> {
        (x < self.width && y < self.height).then(|| self.data[y as usize * self.width as usize + x as usize])
    }

    /// Depth in metres at `(x, y)`, or `None` outside the image or where the sensor gave no depth.
    #[must_use]
    pub fn depth_m(&self, x: u32, y: u32) -> Option<f64> {
        self.raw(x, y)
            .filter(|&d| d != 0)
            .map(|d| f64::from(d) * self.scale_m)
    }

    /// Median depth in metres of the valid pixels in the `(2r+1)²` window around `(x, y)` — robust to holes.
    #[must_use]
    pub fn median_depth_m(&self, x: u32, y: u32, r: u32) -> Option<f64> {
        let mut values: Vec<u16> = Vec::with_capacity(((2 * r + 1) * (2 * r + 1)) as usize);
        for yy in y.saturating_sub(r)..=y.saturating_add(r).min(self.height.saturating_sub(1)) {
            for xx in x.saturating_sub(r)..=x.saturating_add(r).min(self.width.saturating_sub(1)) {
                if let Some(d) = self.raw(xx, yy).filter(|&d| d != 0) {
                    values.push(d);
                }
            }
        }
        if values.is_empty() {
            return None;
        }
        let mid = values.len() / 2;
        let (_, m, _) = values.select_nth_unstable(mid);
        Some(f64::from(*m) * self.scale_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_checked() {
        assert!(RgbImage::new(2, 2, vec![0; 12]).is_ok());
        assert!(matches!(
            RgbImage::new(2, 2, vec![0; 11]),
            Err(CoreError::BufferSize { expected: 12, .. })
        ));
        assert!(DepthImage::new(3, 2, vec![0; 5], 0.001).is_err());
    }

    #[test]
    fn pixel_access() {
        let mut img = RgbImage::black(4, 3);
        img.as_bytes_mut()[(2 * 4 + 1) * 3..(2 * 4 + 1) * 3 + 3].copy_from_slice(&[1, 2, 3]);
        assert_eq!(img.get(1, 2), Some([1, 2, 3]));
        assert_eq!(img.get(4, 0), None);
    }

    #[test]
    fn gray_images_share_the_generic_type() -> Result<(), CoreError> {
        // OpenCV's cvtColor rounding: pure red 76, green 150, blue 29, white 255.
        let rgb = RgbImage::new(4, 1, vec![255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255])?;
        let gray = GrayImage::from_rgb(&rgb);
        assert_eq!(gray.as_bytes(), &[76, 150, 29, 255]);
        assert_eq!(gray.get(1, 0), Some([150]));
        assert_eq!(gray.at_clamped(-3, 5), 76);
        assert!((gray.bilinear(0.5, 0.0) - 113.0).abs() < 1e-12);
        assert!(matches!(
            GrayImage::new(2, 2, vec![0; 5]),
            Err(CoreError::BufferSize {
                channels: 1,
                expected: 4,
                ..
            })
        ));
        let depth16 = Image::<u16, 1>::black(2, 1);
        assert_eq!(depth16.get(1, 0), Some([0]));
        Ok(())
    }

    #[test]
    fn depth_holes_and_median() -> Result<(), CoreError> {
        let d = DepthImage::new(3, 3, vec![0, 450, 452, 0, 451, 0, 2000, 449, 0], 0.001)?;
        assert_eq!(d.depth_m(0, 0), None);
        assert!((d.depth_m(1, 1).unwrap_or(0.0) - 0.451).abs() < 1e-12);
        // Valid: 450 452 451 2000 449 -> median 451, the outlier and the holes ignored.
        assert!((d.median_depth_m(1, 1, 1).unwrap_or(0.0) - 0.451).abs() < 1e-12);
        let empty = DepthImage::new(1, 1, vec![0], 0.001)?;
        assert_eq!(empty.median_depth_m(0, 0, 2), None);
        Ok(())
    }
}
