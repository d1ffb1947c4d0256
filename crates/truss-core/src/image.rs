//! Owned image buffers: 8-bit RGB and 16-bit depth.

use crate::CoreError;

/// An 8-bit RGB image, row-major, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

/// Number of values for a `width` x `height` image with `channels` values per pixel.
fn buffer_len(width: u32, height: u32, channels: u32) -> usize {
    width as usize * height as usize * channels as usize
}

impl RgbImage {
    /// Wraps an RGB buffer.
    ///
    /// # Errors
    /// [`CoreError::BufferSize`] when `data.len() != width * height * 3`.
    pub fn new(width: u32, height: u32, data: Vec<u8>) -> Result<Self, CoreError> {
        let expected = buffer_len(width, height, 3);
        if data.len() != expected {
            return Err(CoreError::BufferSize {
                width,
                height,
                channels: 3,
                expected,
                found: data.len(),
            });
        }
        Ok(Self { width, height, data })
    }

    /// A black image.
    #[must_use]
    pub fn black(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            data: vec![0; buffer_len(width, height, 3)],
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

    /// The raw bytes, row-major RGB.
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

    /// The pixel at `(x, y)`, or `None` outside the image.
    #[must_use]
    pub fn get(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        Some([self.data[i], self.data[i + 1], self.data[i + 2]])
    }
}

/// A 16-bit depth image aligned to a colour image; `0` means no depth (RealSense convention).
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
        let expected = buffer_len(width, height, 1);
        if data.len() != expected {
            return Err(CoreError::BufferSize {
                width,
                height,
                channels: 1,
                expected,
                found: data.len(),
            });
        }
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
