//! Letterbox preprocessing (ultralytics' `LetterBox`): the image scaled to fit the model's input with its
//! aspect kept, centred on grey padding, and the inverse mapping of model coordinates back to the image.

use truss_core::RgbImage;

/// Grey of the padding, as ultralytics pads (114 of 255).
pub const PAD_VALUE: u8 = 114;

/// Where an image lands in a model's input: `x_input = x_image * scale + left` (in the pixel-corner
/// frame, where the image spans `[0, width]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    /// Input-pixels per image-pixel.
    pub scale: f32,
    /// Padding columns left of the image in the input.
    pub left: usize,
    /// Padding rows above the image in the input.
    pub top: usize,
    /// Width of the scaled image inside the input.
    pub scaled_width: usize,
    /// Height of the scaled image inside the input.
    pub scaled_height: usize,
    /// The model input's width.
    pub input_width: usize,
    /// The model input's height.
    pub input_height: usize,
}

/// Rounds half away from zero and converts to a pixel count (`x` is a small non-negative size).
fn round_px(x: f64) -> usize {
    x.round().max(0.0) as usize
}

impl Letterbox {
    /// The placement of a `width` x `height` image in an `input_width` x `input_height` input:
    /// 1. scale = min(input_h / h, input_w / w), the scaled size rounded;
    /// 2. the scaled image centred, the odd padding pixel going right / below (ultralytics' `- 0.1`).
    #[must_use]
    pub fn new(width: u32, height: u32, input_width: usize, input_height: usize) -> Self {
        let (w, h) = (f64::from(width.max(1)), f64::from(height.max(1)));
        let (iw, ih) = (input_width as f64, input_height as f64);
        let scale = (ih / h).min(iw / w);
        let scaled_width = round_px(w * scale).clamp(1, input_width.max(1));
        let scaled_height = round_px(h * scale).clamp(1, input_height.max(1));
        let (pad_w, pad_h) = (
            (input_width - scaled_width) as f64 / 2.0,
            (input_height - scaled_height) as f64 / 2.0,
        );
        let scale = scale as f32;
        Self {
            scale,
            left: round_px(pad_w - 0.1),
            top: round_px(pad_h - 0.1),
            scaled_width,
            scaled_height,
            input_width,
            input_height,
        }
    }

    /// Writes the letterboxed image into `input` as planar RGB in `[0, 1]` (`[3, input_h, input_w]`),
    /// resized bilinearly with pixel centres aligned (OpenCV's `INTER_LINEAR`, in floating point).
    pub fn fill(&self, rgb: &RgbImage, input: &mut Vec<f32>) {
        let plane = self.input_width * self.input_height;
        input.clear();
        input.resize(3 * plane, f32::from(PAD_VALUE) / 255.0);
        if (self.scaled_width, self.scaled_height) == (rgb.width() as usize, rgb.height() as usize) {
            self.copy(rgb, input);
        } else {
            self.blend(rgb, input);
        }
    }

    /// [`Letterbox::fill`] at scale 1: every tap is one source pixel with weight 0, so the bytes
    /// themselves give the values the blend gives.
    fn copy(&self, rgb: &RgbImage, input: &mut [f32]) {
        let plane = self.input_width * self.input_height;
        let w = rgb.width() as usize;
        for (y, src) in rgb.as_bytes().chunks_exact(3 * w.max(1)).enumerate() {
            for c in 0..3 {
                let start = c * plane + (self.top + y) * self.input_width + self.left;
                for (dst, px) in input[start..start + w].iter_mut().zip(src.chunks_exact(3)) {
                    *dst = f32::from(px[c]) / 255.0;
                }
            }
        }
    }

    /// [`Letterbox::fill`]'s bilinear resize into the padded `input`.
    fn blend(&self, rgb: &RgbImage, input: &mut [f32]) {
        let plane = self.input_width * self.input_height;
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        let bytes = rgb.as_bytes();
        let xs = taps(self.scaled_width, w);
        let ys = taps(self.scaled_height, h);
        let mut row = vec![0f32; 3 * self.scaled_width];
        for (dy, &(y0, y1, fy)) in ys.iter().enumerate() {
            // 1. Blend the two source rows, 2. then the two columns, per channel.
            let (r0, r1) = (
                &bytes[y0 * w * 3..(y0 + 1) * w * 3],
                &bytes[y1 * w * 3..(y1 + 1) * w * 3],
            );
            for (dx, &(x0, x1, fx)) in xs.iter().enumerate() {
                for c in 0..3 {
                    let top = lerp(r0[x0 * 3 + c], r0[x1 * 3 + c], fx);
                    let bottom = lerp(r1[x0 * 3 + c], r1[x1 * 3 + c], fx);
                    row[dx * 3 + c] = top + (bottom - top) * fy;
                }
            }
            let y = self.top + dy;
            for c in 0..3 {
                let start = c * plane + y * self.input_width + self.left;
                for (dst, px) in input[start..start + self.scaled_width]
                    .iter_mut()
                    .zip(row.chunks_exact(3))
                {
                    *dst = px[c] / 255.0;
                }
            }
        }
    }

    /// An input x coordinate (pixel-corner frame) in the image's pixel-centre frame (truss' `BBox`).
    #[must_use]
    pub fn image_x(&self, x: f32) -> f32 {
        let left = self.left as f32;
        (x - left) / self.scale - 0.5
    }

    /// An input y coordinate (pixel-corner frame) in the image's pixel-centre frame (truss' `BBox`).
    #[must_use]
    pub fn image_y(&self, y: f32) -> f32 {
        let top = self.top as f32;
        (y - top) / self.scale - 0.5
    }
}

/// `a + (b - a) t` on two bytes.
fn lerp(a: u8, b: u8, t: f32) -> f32 {
    let a = f32::from(a);
    a + (f32::from(b) - a) * t
}

/// For each of `n_out` output pixels, the two source pixels and the weight of the second, pixel centres
/// aligned and clamped to the edges.
fn taps(n_out: usize, n_in: usize) -> Vec<(usize, usize, f32)> {
    let ratio = n_in as f32 / n_out as f32;
    let last = (n_in - 1) as f32;
    (0..n_out)
        .map(|i| {
            let s = ((i as f32 + 0.5) * ratio - 0.5).clamp(0.0, last);
            let i0 = s.floor() as usize;
            let frac = s - i0 as f32;
            (i0, (i0 + 1).min(n_in - 1), frac)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_720p_frame_fills_a_640x384_input_with_12_rows_of_padding() {
        let lb = Letterbox::new(1280, 720, 640, 384);
        assert_eq!((lb.scaled_width, lb.scaled_height), (640, 360));
        assert_eq!((lb.left, lb.top), (0, 12));
        // The image's corners map back onto themselves (pixel-centre frame: -0.5 .. w - 0.5).
        assert!((lb.image_x(0.0) + 0.5).abs() < 1e-6);
        assert!((lb.image_y(372.0) - 719.5).abs() < 1e-4);
    }

    #[test]
    fn padding_is_grey_and_a_uniform_image_stays_uniform() {
        let img = RgbImage::new(10, 4, [200u8, 50, 7].repeat(40)).unwrap();
        let lb = Letterbox::new(10, 4, 8, 8);
        assert_eq!((lb.scaled_width, lb.scaled_height, lb.top), (8, 3, 2));
        let mut input = Vec::new();
        lb.fill(&img, &mut input);
        let at = |c: usize, y: usize, x: usize| input[c * 64 + y * 8 + x] * 255.0;
        assert!((at(0, 0, 3) - 114.0).abs() < 1e-4, "padding row");
        assert!((at(0, 7, 3) - 114.0).abs() < 1e-4, "padding row below");
        for (c, v) in [200.0, 50.0, 7.0].into_iter().enumerate() {
            assert!((at(c, 3, 5) - v).abs() < 1e-3, "channel {c}");
        }
    }

    #[test]
    fn at_scale_one_the_copy_is_the_blend() {
        // A 7x5 image with every byte different, letterboxed at scale 1 into 7x9 (2 padding rows above).
        let img = RgbImage::new(7, 5, (0..105).map(|i| (i * 7 % 251) as u8).collect()).unwrap();
        let lb = Letterbox::new(7, 5, 7, 9);
        assert_eq!((lb.scaled_width, lb.scaled_height, lb.top), (7, 5, 2));
        let mut copied = Vec::new();
        lb.fill(&img, &mut copied);
        let mut blended = vec![f32::from(PAD_VALUE) / 255.0; copied.len()];
        lb.blend(&img, &mut blended);
        assert_eq!(copied, blended);
        assert_eq!(copied[2 * 7 + 1] * 255.0, 21.0, "row 0, pixel 1, red: byte 3 * 7");
    }
}
