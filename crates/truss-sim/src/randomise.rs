//! Domain randomisation of exported training images (issue 24 item 2): what tells the renders from real
//! greenhouse photos, drawn afresh for every image so a detector trained on the renders does not learn the
//! renderer's exact colours and sharpness. `tools/sim_to_real.py` measured the gap on the shared photos
//! (docs/detect.md): their light is magenta (mean R, G, B 116 / 95 / 109 against the renders' 122 / 142 /
//! 104), their green fruit are pale (150 / 140 / 120 against 106 / 140 / 68), and they are far softer
//! (variance of the Laplacian 289 against 1,696).
//!
//! The steps, in order, each off at 0: 1. distractors (bars and discs of non-fruit colours — pipes,
//! strings, trays, labels — painted where no labelled object is); 2. a colour cast (per-channel gains,
//! white balance and LED light); 3. exposure (one gain); 4. saturation (towards each pixel's grey); 5. light
//! from one side (a log gain that varies linearly across the image in a random direction); 6. texture (a
//! smooth random log gain over cells of 8–48 pixels: mottled skin and leaves, uneven light); 7. Gaussian
//! blur; 8. sensor noise; 9. JPEG compression at a random quality. Steps 2–4, 7 and 8 draw exactly what
//! they drew before steps 1, 5, 6 and 9 existed, so an export made with those alone is unchanged.

use truss_core::RgbImage;
use truss_core::rng::Rng;

/// The random stream of an image's randomisation (its frame index is the other half of the seed).
const RANDOMISE_STREAM: u64 = 0xD0_4A17;
/// The stream of the steps added later (distractors, light, texture, JPEG), apart so that the first
/// steps' draws stay as they were.
const LATER_STREAM: u64 = RANDOMISE_STREAM + 2;

/// Texture cells' side, pixels of the exported image: from fine mottling to a leaf's size at row range.
const TEXTURE_CELL_PX: (f64, f64) = (8.0, 48.0);
/// The best JPEG quality drawn (a camera's "fine" setting); `--dr-jpeg Q` draws in `[Q, 95]`.
pub const JPEG_BEST_QUALITY: u8 = 95;
/// Tries to place one distractor clear of every labelled object before it is left out.
const DISTRACTOR_TRIES: usize = 20;
/// A distractor's long side as a share of the image's width: a label to a pipe across the view.
const DISTRACTOR_LONG: (f64, f64) = (0.05, 0.4);
/// Its short side as a share of its long one: a string to a square tray.
const DISTRACTOR_ASPECT: (f64, f64) = (0.03, 1.0);
/// The share of distractors that are discs rather than bars: most greenhouse clutter is straight (pipes,
/// strings, tray edges), some round (pots, lamps, labels).
const DISTRACTOR_DISC_SHARE: f64 = 0.3;
/// A distractor's shade, times its palette colour: in shadow to lit a little brighter.
const DISTRACTOR_SHADE: (f64, f64) = (0.7, 1.1);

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
    /// Largest log gain of light from one side, reached half the image's diagonal from its centre along
    /// the light's direction (drawn in `[0, light]`; 0.4: 0.67x there on one side, 1.5x on the other).
    pub light: f64,
    /// Largest standard deviation of the texture's log gain (drawn in `[0, texture]`).
    pub texture: f64,
    /// Most distractors painted on one image (drawn in `0..=distractors`).
    pub distractors: u32,
    /// Worst JPEG quality (drawn in `[jpeg, 95]`); 0 writes the image without compression.
    pub jpeg: u8,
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
            ("--dr-light", self.light),
            ("--dr-texture", self.texture),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{flag} {v}: a number of at least 0 is needed"));
            }
        }
        if self.saturation > 1.0 {
            return Err(format!("--dr-saturation {}: at most 1", self.saturation));
        }
        if self.jpeg > JPEG_BEST_QUALITY {
            return Err(format!(
                "--dr-jpeg {}: a quality of 1 to {JPEG_BEST_QUALITY}, or 0 for none",
                self.jpeg
            ));
        }
        Ok(())
    }

    fn draws(&self, seed: u64, image: u64) -> Draws {
        let mut rng = Rng::new(image_seed(seed, image), RANDOMISE_STREAM);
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
    /// the same image); `img` itself when every step is off. `avoid` are the labelled objects' boxes
    /// `[x0, y0, x1, y1]` in the image's pixels, which no distractor covers.
    ///
    /// # Errors
    /// The JPEG step fails to encode or decode the image (a codec fault; never expected).
    pub fn apply(
        &self,
        img: &RgbImage,
        seed: u64,
        image: u64,
        avoid: &[[f64; 4]],
    ) -> Result<RgbImage, String> {
        if self.is_off() {
            return Ok(img.clone());
        }
        let d = self.draws(seed, image);
        let mut later = Rng::new(image_seed(seed, image), LATER_STREAM);
        let (w, h) = (img.width() as usize, img.height() as usize);
        let mut px: Vec<f64> = img.as_slice().iter().map(|&v| f64::from(v)).collect();
        // 1. Distractors where no labelled object is.
        if self.distractors > 0 {
            paint_distractors(&mut px, w, h, avoid, self.distractors, &mut later);
        }
        // 2–4. Cast and exposure gains, then saturation towards the pixel's grey (Rec. 601 weights).
        for p in px.chunks_exact_mut(3) {
            let c = [0, 1, 2].map(|i| p[i] * d.gains[i]);
            let grey = 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2];
            for i in 0..3 {
                p[i] = grey + d.keep_saturation * (c[i] - grey);
            }
        }
        // 5. Light from one side.
        if self.light > 0.0 {
            let (edge, angle) = (self.light * later.unit(), std::f64::consts::TAU * later.unit());
            let (ca, sa) = (angle.cos(), angle.sin());
            let half = ((w * w + h * h) as f64).sqrt() / 2.0;
            let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
            for (i, p) in px.chunks_exact_mut(3).enumerate() {
                let (x, y) = ((i % w) as f64 + 0.5 - cx, (i / w) as f64 + 0.5 - cy);
                let g = (edge * (x * ca + y * sa) / half).exp();
                p.iter_mut().for_each(|v| *v *= g);
            }
        }
        // 6. Texture.
        if self.texture > 0.0 {
            texture(&mut px, w, h, self.texture * later.unit(), &mut later);
        }
        // 7. Separable Gaussian blur, edges clamped.
        if d.blur_px > 0.05 {
            blur(&mut px, w, h, d.blur_px);
        }
        // 8. Gaussian sensor noise, per value.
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
        let out = RgbImage::new(img.width(), img.height(), out).map_err(|e| e.to_string())?;
        // 9. JPEG at a quality drawn in [jpeg, 95].
        if self.jpeg == 0 {
            return Ok(out);
        }
        let q = later
            .uniform(f64::from(self.jpeg), f64::from(JPEG_BEST_QUALITY) + 1.0)
            .floor();
        jpeg_round_trip(&out, (q as u8).min(JPEG_BEST_QUALITY))
    }
}

/// The seed of image `image`'s draws in the run with `seed` (the golden-ratio multiplier spreads
/// neighbouring frame indices over the seed's bits).
fn image_seed(seed: u64, image: u64) -> u64 {
    seed ^ image.wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// `img` encoded as a JPEG of `quality` and decoded again.
fn jpeg_round_trip(img: &RgbImage, quality: u8) -> Result<RgbImage, String> {
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality)
        .encode(
            img.as_slice(),
            img.width(),
            img.height(),
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| format!("JPEG encoding: {e}"))?;
    let back = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)
        .map_err(|e| format!("JPEG decoding: {e}"))?
        .into_rgb8();
    RgbImage::new(back.width(), back.height(), back.into_raw()).map_err(|e| e.to_string())
}

/// Multiplies interleaved RGB values by `exp(n)`, `n` a smooth interpolation (bilinear with smoothstep
/// weights, so no cell's edge shows) of independent normal draws of standard deviation `sigma` on a grid
/// of cells drawn in [`TEXTURE_CELL_PX`].
fn texture(px: &mut [f64], w: usize, h: usize, sigma: f64, rng: &mut Rng) {
    let cell = rng.uniform(TEXTURE_CELL_PX.0, TEXTURE_CELL_PX.1);
    let (gw, gh) = (
        (w as f64 / cell).ceil() as usize + 2,
        (h as f64 / cell).ceil() as usize + 2,
    );
    let grid: Vec<f64> = (0..gw * gh).map(|_| sigma * rng.normal()).collect();
    for (i, p) in px.chunks_exact_mut(3).enumerate() {
        let (fx, fy) = (((i % w) as f64 + 0.5) / cell, ((i / w) as f64 + 0.5) / cell);
        let (x0, y0) = (fx.floor() as usize, fy.floor() as usize);
        let smooth = |t: f64| t * t * (3.0 - 2.0 * t);
        let (tx, ty) = (smooth(fx - fx.floor()), smooth(fy - fy.floor()));
        let at = |x: usize, y: usize| grid[y * gw + x];
        let n = (1.0 - ty) * ((1.0 - tx) * at(x0, y0) + tx * at(x0 + 1, y0))
            + ty * ((1.0 - tx) * at(x0, y0 + 1) + tx * at(x0 + 1, y0 + 1));
        let g = n.exp();
        p.iter_mut().for_each(|v| *v *= g);
    }
}

/// Paints up to `most` distractors (drawn in `0..=most`): rotated bars and discs in greys, white, blues and
/// yellows — what a greenhouse shows besides plants and no fruit colour — each clear of every `avoid` box.
fn paint_distractors(px: &mut [f64], w: usize, h: usize, avoid: &[[f64; 4]], most: u32, rng: &mut Rng) {
    const PALETTE: [[f64; 3]; 6] = [
        [235.0, 235.0, 230.0],
        [128.0, 128.0, 128.0],
        [40.0, 40.0, 45.0],
        [60.0, 90.0, 170.0],
        [150.0, 190.0, 220.0],
        [220.0, 200.0, 80.0],
    ];
    let count = (rng.unit() * (f64::from(most) + 1.0))
        .floor()
        .min(f64::from(most)) as u32;
    for _ in 0..count {
        for _ in 0..DISTRACTOR_TRIES {
            let long = w as f64 * rng.uniform(DISTRACTOR_LONG.0, DISTRACTOR_LONG.1) / 2.0;
            let short = (long * rng.uniform(DISTRACTOR_ASPECT.0, DISTRACTOR_ASPECT.1)).max(1.0);
            let (cx, cy) = (rng.uniform(0.0, w as f64), rng.uniform(0.0, h as f64));
            let angle = std::f64::consts::PI * rng.unit();
            let disc = rng.unit() < DISTRACTOR_DISC_SHARE;
            let base = PALETTE[(rng.unit() * PALETTE.len() as f64) as usize % PALETTE.len()];
            let shade = rng.uniform(DISTRACTOR_SHADE.0, DISTRACTOR_SHADE.1);
            // The shape's box, rotated: clear of every labelled object or tried again.
            let (ca, sa) = (angle.cos().abs(), angle.sin().abs());
            let (ex, ey) = (long * ca + short * sa, long * sa + short * ca);
            let b = [cx - ex, cy - ey, cx + ex, cy + ey];
            if avoid
                .iter()
                .any(|a| a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3])
            {
                continue;
            }
            let (c, s) = (angle.cos(), angle.sin());
            let (x0, x1) = (b[0].max(0.0) as usize, (b[2].ceil().max(0.0) as usize).min(w));
            let (y0, y1) = (b[1].max(0.0) as usize, (b[3].ceil().max(0.0) as usize).min(h));
            for y in y0..y1 {
                for x in x0..x1 {
                    let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                    let (u, v) = ((dx * c + dy * s) / long, (-dx * s + dy * c) / short);
                    let inside = if disc {
                        u * u + v * v <= 1.0
                    } else {
                        u.abs() <= 1.0 && v.abs() <= 1.0
                    };
                    if inside {
                        let i = (y * w + x) * 3;
                        for k in 0..3 {
                            px[i + k] = base[k] * shade;
                        }
                    }
                }
            }
            break;
        }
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
        assert_eq!(Randomise::default().apply(&img, 7, 3, &[]).unwrap(), img);
        // Exposure alone scales every channel by the same gain.
        let e = Randomise {
            exposure: 0.3,
            ..Randomise::default()
        };
        let out = e.apply(&img, 7, 3, &[]).unwrap();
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
            .map(|i| spread(&s.apply(&img, 1, i, &[]).unwrap()) / spread(&img))
            .collect();
        assert!(ratios.iter().all(|&r| r <= 1.01), "{ratios:?}");
        let mean = ratios.iter().sum::<f64>() / 50.0;
        assert!((0.35..0.65).contains(&mean), "{mean}");
        // Blur smooths, noise roughens a flat image.
        let b = Randomise {
            blur_px: 2.0,
            ..Randomise::default()
        };
        assert!(roughness(&b.apply(&img, 7, 3, &[]).unwrap()) < 0.8 * roughness(&img));
        let flat = RgbImage::new(16, 16, vec![128; 16 * 16 * 3]).unwrap();
        let n = Randomise {
            noise: 8.0,
            ..Randomise::default()
        };
        assert!(roughness(&n.apply(&flat, 7, 3, &[]).unwrap()) > 0.0 && roughness(&flat) == 0.0);
        // The same seed and image give the same result, another image another.
        let all = Randomise {
            cast: 0.15,
            exposure: 0.2,
            saturation: 0.5,
            blur_px: 1.0,
            noise: 3.0,
            ..Randomise::default()
        };
        assert_eq!(
            all.apply(&img, 7, 3, &[]).unwrap(),
            all.apply(&img, 7, 3, &[]).unwrap()
        );
        assert_ne!(
            all.apply(&img, 7, 3, &[]).unwrap(),
            all.apply(&img, 7, 4, &[]).unwrap()
        );
    }

    #[test]
    fn light_from_one_side_is_a_linear_log_gain_through_the_centre() {
        let flat = RgbImage::new(40, 30, vec![100; 40 * 30 * 3]).unwrap();
        let l = Randomise {
            light: 0.4,
            ..Randomise::default()
        };
        let mut steepest = 0.0_f64;
        for i in 0..20 {
            let out = l.apply(&flat, 3, i, &[]).unwrap();
            let v = |x: u32, y: u32| f64::from(out.get(x, y).unwrap()[0]) / 100.0;
            // Pixels mirrored through the centre get reciprocal gains (to rounding).
            for (x, y) in [(0, 0), (39, 0), (5, 17), (20, 3)] {
                let (a, b) = (v(x, y).ln(), v(39 - x, 29 - y).ln());
                assert!((a + b).abs() < 0.02, "image {i}: {a} {b}");
            }
            steepest = steepest.max(v(0, 0).ln().abs().max(v(39, 0).ln().abs()));
        }
        // The edge gain is drawn up to 0.4: corners reach well beyond rounding, never beyond 0.4.
        assert!((0.1..=0.41).contains(&steepest), "{steepest}");
    }

    #[test]
    fn texture_is_smooth_and_mean_preserving_in_the_log() {
        let flat = RgbImage::new(96, 64, vec![120; 96 * 64 * 3]).unwrap();
        let t = Randomise {
            texture: 0.3,
            ..Randomise::default()
        };
        let out = t.apply(&flat, 5, 1, &[]).unwrap();
        let logs: Vec<f64> = out
            .as_slice()
            .iter()
            .step_by(3)
            .map(|&v| (f64::from(v) / 120.0).ln())
            .collect();
        let mean = logs.iter().sum::<f64>() / logs.len() as f64;
        let spread = (logs.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / logs.len() as f64).sqrt();
        assert!(spread > 0.01 && mean.abs() < 0.2, "spread {spread} mean {mean}");
        // Neighbours differ far less than the texture varies: it has cells of 8 px or more.
        let step = logs.windows(2).map(|p| (p[1] - p[0]).abs()).sum::<f64>() / logs.len() as f64;
        assert!(step < spread / 2.0, "step {step} spread {spread}");
    }

    #[test]
    fn distractors_leave_every_labelled_box_as_it_was() {
        let img = checker(120, 80);
        let avoid = [[10.0, 10.0, 50.0, 40.0], [70.0, 30.0, 110.0, 75.0]];
        let d = Randomise {
            distractors: 6,
            ..Randomise::default()
        };
        let mut changed = 0;
        for i in 0..30 {
            let out = d.apply(&img, 9, i, &avoid).unwrap();
            for y in 0..80 {
                for x in 0..120 {
                    let inside = avoid.iter().any(|a| {
                        f64::from(x) + 0.5 > a[0]
                            && f64::from(x) + 0.5 < a[2]
                            && f64::from(y) + 0.5 > a[1]
                            && f64::from(y) + 0.5 < a[3]
                    });
                    if out.get(x, y) != img.get(x, y) {
                        assert!(!inside, "image {i}: ({x}, {y}) inside a labelled box was painted");
                        changed += 1;
                    }
                }
            }
        }
        assert!(changed > 500, "{changed} pixels painted in 30 images");
    }

    #[test]
    fn jpeg_loses_more_at_a_worse_quality_and_stays_close() {
        let img = checker(64, 48);
        let error = |q: u8| {
            let j = Randomise {
                jpeg: q,
                ..Randomise::default()
            };
            let out = j.apply(&img, 2, 0, &[]).unwrap();
            let sum: f64 = out
                .as_slice()
                .iter()
                .zip(img.as_slice())
                .map(|(&a, &b)| f64::from(a.abs_diff(b)))
                .sum();
            sum / img.as_slice().len() as f64
        };
        let (fine, coarse) = (error(95), error(5));
        assert!(
            fine > 0.0 && fine < coarse && coarse < 40.0,
            "fine {fine} coarse {coarse}"
        );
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
        let bad = Randomise {
            jpeg: 96,
            ..Randomise::default()
        };
        assert!(bad.validate().unwrap_err().contains("--dr-jpeg"));
        let bad = Randomise {
            texture: -0.1,
            ..Randomise::default()
        };
        assert!(bad.validate().unwrap_err().contains("--dr-texture"));
        assert!(Randomise::default().validate().is_ok());
    }
}
