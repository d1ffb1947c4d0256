//! Domain randomisation of exported training images (issue 24 item 2): what tells the renders from real
//! greenhouse photos, drawn afresh for every image so a detector trained on the renders does not learn the
//! renderer's exact colours and sharpness. `tools/sim_to_real.py` measured the gap on the shared photos
//! (docs/detect.md): their light is magenta (mean R, G, B 116 / 95 / 109 against the renders' 122 / 142 /
//! 104), their green fruit are pale (150 / 140 / 120 against 106 / 140 / 68), and they are far softer
//! (variance of the Laplacian 289 against 1,696).
//!
//! The steps, in order, each off at 0: 1. a colour cast (per-channel gains, white balance and LED light);
//! 2. exposure (one gain); 3. saturation (towards each pixel's grey); 4. Gaussian blur; 5. sensor noise.

use truss_core::RgbImage;
use truss_core::rng::Rng;

/// The random stream of an image's randomisation (its frame index is the other half of the seed).
const RANDOMISE_STREAM: u64 = 0xD0_4A17;

/// How strongly each step varies; all zero (the default) leaves images as rendered.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Randomise {
    /// Standard deviation of each channel's log gain (0.15: gains of about 0.86–1.16 at one standard
    /// deviation, the range of a camera's white balance under LED light).
    pub cast: f64,
    /// Standard deviation of the log exposure gain.
    pub exposure: f64,
    /// Most saturation taken away: each image keeps a share drawn in `[1 - saturation, 1]`.
    pub saturation: f64,
    /// Largest Gaussian blur standard deviation, pixels (drawn in `[0, blur_px]`).
    pub blur_px: f64,
    /// Largest sensor-noise standard deviation, 8-bit levels (drawn in `[0, noise]`).
    pub noise: f64,
}

/// The draws for one image.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Draws {
    gains: [f64; 3],
    keep_saturation: f64,
    blur_px: f64,
    noise: f64,
}

impl Randomise {
    /// Whether every step is off.
    #[must_use]
    pub fn is_off(&self) -> bool {
        *self == Self::default()
    }

    /// Checks that every setting is a finite number, the saturation within `[0, 1]`.
    ///
    /// # Errors
    /// The first setting out of its domain, named as its flag.
    pub fn validate(&self) -> Result<(), String> {
        for (flag, v) in [
            ("--dr-cast", self.cast),
            ("--dr-exposure", self.exposure),
            ("--dr-saturation", self.saturation),
            ("--dr-blur-px", self.blur_px),
            ("--dr-noise", self.noise),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{flag} {v}: a number of at least 0 is needed"));
            }
        }
        if self.saturation > 1.0 {
            return Err(format!("--dr-saturation {}: at most 1", self.saturation));
        }
        Ok(())
    }

    fn draws(&self, seed: u64, image: u64) -> Draws {
        let mut rng = Rng::new(seed ^ image.wrapping_mul(0x9E37_79B9_7F4A_7C15), RANDOMISE_STREAM);
        let exposure = (self.exposure * rng.normal()).exp();
        let gains = [0; 3].map(|_| (self.cast * rng.normal()).exp() * exposure);
        Draws {
            gains,
            keep_saturation: 1.0 - self.saturation * rng.unit(),
            blur_px: self.blur_px * rng.unit(),
            noise: self.noise * rng.unit(),
        }
    }

    /// `img` randomised with the draws of image `image` of the run with `seed` (the same pair always gives
    /// the same image); `img` itself when every step is off.
    #[must_use]
    pub fn apply(&self, img: &RgbImage, seed: u64, image: u64) -> RgbImage {
        if self.is_off() {
            return img.clone();
        }
        let d = self.draws(seed, image);
        let (w, h) = (img.width() as usize, img.height() as usize);
        // 1–3. Cast and exposure gains, then saturation towards the pixel's grey (Rec. 601 weights).
        let mut px: Vec<f64> = img
            .as_slice()
            .chunks_exact(3)
            .flat_map(|p| {
                let c = [0, 1, 2].map(|i| f64::from(p[i]) * d.gains[i]);
                let grey = 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2];
                c.map(|v| grey + d.keep_saturation * (v - grey))
            })
            .collect();
        // 4. Separable Gaussian blur, edges clamped.
        if d.blur_px > 0.05 {
            blur(&mut px, w, h, d.blur_px);
        }
        // 5. Gaussian sensor noise, per value.
        let mut rng = Rng::new(seed ^ image, RANDOMISE_STREAM + 1);
        let out: Vec<u8> = px
            .iter()
            .map(|&v| {
                let n = if d.noise > 0.0 {
                    d.noise * rng.normal()
                } else {
                    0.0
                };
                (v + n).round().clamp(0.0, 255.0) as u8
            })
            .collect();
        RgbImage::new(img.width(), img.height(), out).unwrap_or_else(|_| img.clone())
    }
}

/// Blurs interleaved RGB values in place with a Gaussian of `sigma` pixels (kernel to 3 sigma).
fn blur(px: &mut [f64], w: usize, h: usize, sigma: f64) {
    let r = (3.0 * sigma).ceil() as i64;
    let k: Vec<f64> = (-r..=r)
        .map(|i| (-(i as f64).powi(2) / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = k.iter().sum();
    let k: Vec<f64> = k.iter().map(|v| v / sum).collect();
    let pass = |src: &[f64], horizontal: bool| -> Vec<f64> {
        let mut dst = vec![0.0; src.len()];
        for y in 0..h {
            for x in 0..w {
                for c in 0..3 {
                    let mut acc = 0.0;
                    for (j, kv) in k.iter().enumerate() {
                        let o = j as i64 - r;
                        let (sx, sy) = if horizontal {
                            ((x as i64 + o).clamp(0, w as i64 - 1) as usize, y)
                        } else {
                            (x, (y as i64 + o).clamp(0, h as i64 - 1) as usize)
                        };
                        acc += kv * src[(sy * w + sx) * 3 + c];
                    }
                    dst[(y * w + x) * 3 + c] = acc;
                }
            }
        }
        dst
    };
    let across = pass(px, true);
    let both = pass(&across, false);
    px.copy_from_slice(&both);
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn checker(w: u32, h: u32) -> RgbImage {
        let data = (0..w * h)
            .flat_map(|i| {
                let on = ((i % w) / 4 + (i / w) / 4).is_multiple_of(2);
                if on { [200, 60, 40] } else { [40, 160, 60] }
            })
            .collect();
        RgbImage::new(w, h, data).unwrap()
    }

    fn mean(img: &RgbImage, c: usize) -> f64 {
        let v: Vec<f64> = img
            .as_slice()
            .iter()
            .skip(c)
            .step_by(3)
            .map(|&x| f64::from(x))
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    }

    /// Sum of squared differences of horizontal neighbours: what blur takes away.
    fn roughness(img: &RgbImage) -> f64 {
        let s = img.as_slice();
        let w = img.width() as usize * 3;
        s.chunks_exact(w)
            .flat_map(|row| {
                row.windows(6)
                    .map(|p| (f64::from(p[0]) - f64::from(p[3])).powi(2))
            })
            .sum()
    }

    #[test]
    fn off_is_the_image_and_each_step_does_what_it_says() {
        let img = checker(32, 24);
        assert_eq!(Randomise::default().apply(&img, 7, 3), img);
        // Exposure alone scales every channel by the same gain.
        let e = Randomise {
            exposure: 0.3,
            ..Randomise::default()
        };
        let out = e.apply(&img, 7, 3);
        let g: Vec<f64> = (0..3).map(|c| mean(&out, c) / mean(&img, c)).collect();
        assert!(
            (g[0] - g[1]).abs() < 0.02 && (g[1] - g[2]).abs() < 0.02 && (g[0] - 1.0).abs() > 0.01,
            "{g:?}"
        );
        // Full desaturation leaves grey pixels.
        let s = Randomise {
            saturation: 1.0,
            ..Randomise::default()
        };
        // Saturation moves pixels towards their grey: each image keeps a share drawn in [0, 1] of its
        // colour spread, half on average.
        let spread = |o: &RgbImage| -> f64 {
            o.as_slice()
                .chunks_exact(3)
                .map(|p| f64::from(p[0].abs_diff(p[1])))
                .sum()
        };
        let ratios: Vec<f64> = (0..50)
            .map(|i| spread(&s.apply(&img, 1, i)) / spread(&img))
            .collect();
        assert!(ratios.iter().all(|&r| r <= 1.01), "{ratios:?}");
        let mean = ratios.iter().sum::<f64>() / 50.0;
        assert!((0.35..0.65).contains(&mean), "{mean}");
        // Blur smooths, noise roughens a flat image.
        let b = Randomise {
            blur_px: 2.0,
            ..Randomise::default()
        };
        assert!(roughness(&b.apply(&img, 7, 3)) < 0.8 * roughness(&img));
        let flat = RgbImage::new(16, 16, vec![128; 16 * 16 * 3]).unwrap();
        let n = Randomise {
            noise: 8.0,
            ..Randomise::default()
        };
        assert!(roughness(&n.apply(&flat, 7, 3)) > 0.0 && roughness(&flat) == 0.0);
        // The same seed and image give the same result, another image another.
        let all = Randomise {
            cast: 0.15,
            exposure: 0.2,
            saturation: 0.5,
            blur_px: 1.0,
            noise: 3.0,
        };
        assert_eq!(all.apply(&img, 7, 3), all.apply(&img, 7, 3));
        assert_ne!(all.apply(&img, 7, 3), all.apply(&img, 7, 4));
    }

    #[test]
    fn settings_out_of_their_domain_are_refused() {
        let bad = Randomise {
            saturation: 1.5,
            ..Randomise::default()
        };
        assert!(bad.validate().unwrap_err().contains("--dr-saturation"));
        let bad = Randomise {
            blur_px: f64::NAN,
            ..Randomise::default()
        };
        assert!(bad.validate().unwrap_err().contains("--dr-blur-px"));
        assert!(Randomise::default().validate().is_ok());
    }
}
