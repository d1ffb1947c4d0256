//! Ripeness of a fruit box on a real photo: [`RipenessClassifier`] (truss's method: gray-world colour
//! constancy, then a vote of every pixel of the box's central ellipse by its log-chromaticity cell) and seed
//! 000's k-index baseline ([`k_index_raw`], eqs. 5–6 with [`k_index_mature`]).
//!
//! The classifier's weights are fitted by `tools/fit_ripeness.py` on the Tomato Plant Factory photos
//! (purple LED light); docs/ripeness.md gives the method, the measured accuracies and the limitations.
//!
//! ```
//! use truss_core::{BBox, RgbImage};
//! use truss_detect::{GrayWorld, RipenessClassifier};
//! // a red fruit on a green background
//! let mut data = Vec::new();
//! for y in 0..64 {
//!     for x in 0..64 {
//!         let fruit = (x - 32) * (x - 32) + (y - 32) * (y - 32) < 200;
//!         data.extend_from_slice(if fruit { &[200, 40, 30] } else { &[60, 120, 50] });
//!     }
//! }
//! let image = RgbImage::new(64, 64, data)?;
//! let white = GrayWorld::of(&image);
//! let fruit = BBox::new(18.0, 18.0, 46.0, 46.0);
//! assert_eq!(RipenessClassifier::default().is_mature(&image, &white, &fruit), Some(true));
//! # Ok::<(), truss_core::CoreError>(())
//! ```

use truss_core::{BBox, Class, RgbImage, box_ripeness_k};

/// Seed 000's normalised k at and above which a fruit is mature (§2.3.3: "0-74% immature, 74-100% mature").
pub const K_INDEX_MATURE: f64 = 0.74;

/// Share of the inscribed ellipse's half-axes that the classifier looks at: the box's corners and rim hold
/// the neighbours, leaves and stems, the centre the fruit (0.8 did best of 0.6, 0.8 and 1.0 in
/// leave-images-out cross-validation of the first features tried, docs/ripeness.md).
pub const ELLIPSE_SCALE: f64 = 0.8;

/// Cell edges on u = ln(R / G) after gray world: green leaves and immature fruit below about 0, yellow and
/// turning fruit about 0.1–0.5, red fruit above 0.5.
const U_EDGES: [f64; 6] = [-0.3, -0.1, 0.1, 0.3, 0.5, 0.8];
/// Cell edges on v = ln(B / G) after gray world: yellow-orange (little blue) below −0.6, neutral around 0,
/// purple-lit (blue above green) above 0.2.
const V_EDGES: [f64; 3] = [-0.6, -0.2, 0.2];
/// Number of cells along u.
const U_CELLS: usize = U_EDGES.len() + 1;
/// Number of cells along v.
const V_CELLS: usize = V_EDGES.len() + 1;

/// Logistic-regression bias: the score of a box is `BIAS` plus the mean of its pixels' cell votes
/// [`WEIGHTS`]. Fitted by `tools/fit_ripeness.py` (L2 0.01 on standardised cell shares) on the 841 boxes of
/// `../shared/data/tomato-plant-factory`: training accuracy 0.936, 5-fold cross-validation by image 0.924
/// (10 splits; folds 0.883–0.962).
const BIAS: f64 = 2.381_935;
/// Each cell's vote for "mature" (rows: u cells from low to high; columns: v cells), from the same fit as
/// [`BIAS`]. Rare cells carry large votes because the fit standardises the shares.
const WEIGHTS: [[f64; V_CELLS]; U_CELLS] = [
    [-5.635_411, -4.629_516, -2.305_217, -8.256_232],
    [-2.329_294, -6.275_664, -2.026_809, 5.360_097],
    [-3.216_079, -5.480_352, -4.023_709, -2.322_338],
    [3.233_313, -1.697_586, -5.785_302, -0.153_841],
    [1.706_244, 3.857_761, 29.486_422, -7.617_291],
    [4.435_221, 3.870_571, 9.895_913, 4.657_716],
    [4.245_971, 5.123_066, 8.071_673, 3.318_409],
];

/// Lowest channel value after white balance: keeps the log-chromaticity finite on black pixels.
const CHANNEL_FLOOR: f64 = 1.0;
/// Highest channel value after white balance (8-bit white): a saturated channel stays saturated.
const CHANNEL_CEIL: f64 = 255.0;

/// Gray-world white balance of one image: every channel is scaled so that the image's mean colour is gray.
///
/// Under the purple LED light of a plant factory the whole image is tinted; scaling the channels by the
/// image's own means (von Kries) removes most of the tint before colours are compared with fixed cells.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrayWorld {
    gains: [f64; 3],
}

impl GrayWorld {
    /// The white balance of `image`: gain `mean(m_R, m_G, m_B) / m_c` on channel `c`, `m_c` the image's mean
    /// of channel c (floored at 1, so a channel that is black everywhere still gets a finite gain).
    #[must_use]
    pub fn of(image: &RgbImage) -> Self {
        let mut sum = [0u64; 3];
        for p in image.as_bytes().chunks_exact(3) {
            for c in 0..3 {
                sum[c] += u64::from(p[c]);
            }
        }
        let n = (image.as_bytes().len() / 3).max(1);
        let means = sum.map(|s| (s as f64 / n as f64).max(CHANNEL_FLOOR));
        let gray = means.iter().sum::<f64>() / 3.0;
        Self {
            gains: means.map(|m| gray / m),
        }
    }

    /// No correction (all gains 1): for images that are already white-balanced.
    #[must_use]
    pub fn identity() -> Self {
        Self { gains: [1.0; 3] }
    }

    /// The gains on R, G and B.
    #[must_use]
    pub fn gains(&self) -> [f64; 3] {
        self.gains
    }
}

/// truss's ripeness classifier of a fruit box: mature (red, including turning fruit) or immature (green).
///
/// Every pixel of the box's central ellipse casts a vote by the cell of its white-balanced
/// log-chromaticity; the box is mature when the bias plus the mean vote is at least 0. It needs only the
/// image and the box, so any detector or counter can call it on its fruit boxes.
#[derive(Debug, Clone, PartialEq)]
pub struct RipenessClassifier {
    bias: f64,
    weights: [[f64; V_CELLS]; U_CELLS],
}

impl Default for RipenessClassifier {
    /// The classifier fitted on the Tomato Plant Factory photos (`tools/fit_ripeness.py`).
    fn default() -> Self {
        Self {
            bias: BIAS,
            weights: WEIGHTS,
        }
    }
}

impl RipenessClassifier {
    /// The classifier's score of the fruit in `bbox` on `image` balanced by `white`: positive for mature,
    /// negative for immature, its magnitude the log-odds. `None` when the box has no area inside the image.
    ///
    /// 1. White balance: each channel times its gray-world gain, clamped to `[1, 255]`.
    /// 2. Pixels: those whose centres lie in the ellipse inscribed in the box, shrunk to [`ELLIPSE_SCALE`]
    ///    (the pixel nearest the box centre when that ellipse holds none).
    /// 3. Each pixel's cell by u = ln(R / G) and v = ln(B / G).
    /// 4. Score = bias + the mean of the pixels' cell weights.
    #[must_use]
    pub fn score(&self, image: &RgbImage, white: &GrayWorld, bbox: &BBox) -> Option<f64> {
        let clipped = bbox.clipped(image.width(), image.height())?;
        let (cx, cy) = bbox.center();
        let (cx, cy) = (f64::from(cx), f64::from(cy));
        let ax = ELLIPSE_SCALE * f64::from(bbox.width()) / 2.0;
        let ay = ELLIPSE_SCALE * f64::from(bbox.height()) / 2.0;
        let (max_x, max_y) = (f64::from(image.width() - 1), f64::from(image.height() - 1));
        let (mut votes, mut n) = (0.0, 0u32);
        // (2) the pixel rows and columns that can be inside the ellipse and the image
        if ax > 0.0 && ay > 0.0 {
            let (x0, x1, y0, y1) = (
                (cx - ax).ceil().clamp(0.0, max_x) as u32,
                (cx + ax).floor().clamp(0.0, max_x) as u32,
                (cy - ay).ceil().clamp(0.0, max_y) as u32,
                (cy + ay).floor().clamp(0.0, max_y) as u32,
            );
            for y in y0..=y1 {
                let dy = (f64::from(y) - cy) / ay;
                for x in x0..=x1 {
                    let dx = (f64::from(x) - cx) / ax;
                    if dx * dx + dy * dy <= 1.0
                        && let Some(p) = image.get(x, y)
                    {
                        votes += self.vote(p, white);
                        n += 1;
                    }
                }
            }
        }
        if n == 0 {
            // a box too thin for its ellipse to hold a pixel centre: its centre pixel, inside the image
            let (x, y) = clipped.center();
            let (x, y) = (
                f64::from(x).round().clamp(0.0, max_x) as u32,
                f64::from(y).round().clamp(0.0, max_y) as u32,
            );
            votes = self.vote(image.get(x, y)?, white);
            n = 1;
        }
        // (4) bias plus the mean vote
        Some(self.bias + votes / f64::from(n))
    }

    /// Whether the fruit in `bbox` is mature (see [`RipenessClassifier::score`]); `None` when the box does
    /// not overlap the image.
    #[must_use]
    pub fn is_mature(&self, image: &RgbImage, white: &GrayWorld, bbox: &BBox) -> Option<bool> {
        self.score(image, white, bbox).map(|s| s >= 0.0)
    }

    /// The fruit class of the fruit in `bbox`: [`Class::FruitMature`] or [`Class::FruitImmature`].
    #[must_use]
    pub fn class(&self, image: &RgbImage, white: &GrayWorld, bbox: &BBox) -> Option<Class> {
        self.is_mature(image, white, bbox).map(|mature| {
            if mature {
                Class::FruitMature
            } else {
                Class::FruitImmature
            }
        })
    }

    /// (1) and (3) of [`RipenessClassifier::score`]: one pixel's vote.
    fn vote(&self, p: [u8; 3], white: &GrayWorld) -> f64 {
        let [r, g, b] =
            [0, 1, 2].map(|c| (f64::from(p[c]) * white.gains[c]).clamp(CHANNEL_FLOOR, CHANNEL_CEIL));
        let u = (r / g).ln();
        let v = (b / g).ln();
        let iu = U_EDGES.iter().filter(|&&e| e <= u).count();
        let iv = V_EDGES.iter().filter(|&&e| e <= v).count();
        self.weights[iu][iv]
    }
}

/// Seed 000's eq. 5 on a fruit box: k = (R + a*) / G of the mean colour of the box's central half (the pixels
/// wholly inside the half-size box at the same centre, every second row and column, the mean truncated to
/// 8 bits) — the same sampling as `truss_count::k_index`, un-normalised. `None` when the central half holds
/// no pixel of the image.
#[must_use]
pub fn k_index_raw(image: &RgbImage, bbox: &BBox) -> Option<f64> {
    box_ripeness_k(image, bbox)
}

/// Seed 000's eq. 6: `(k_i − min k) / (max k − min k)` over the whole set `ks` (the paper normalises each
/// fruit's k against the smallest and largest k of the fruits it classifies, not against a fixed range).
/// All values are 0 when they are all equal.
#[must_use]
pub fn normalise_min_max(ks: &[f64]) -> Vec<f64> {
    let lo = ks.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ks.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let span = hi - lo;
    ks.iter()
        .map(|&k| if span > 0.0 { (k - lo) / span } else { 0.0 })
        .collect()
}

/// Seed 000's maturity of a set of fruit from their raw k ([`k_index_raw`]): eq. 6 over the set, then
/// mature at and above [`K_INDEX_MATURE`].
#[must_use]
pub fn k_index_mature(ks: &[f64]) -> Vec<bool> {
    normalise_min_max(ks)
        .into_iter()
        .map(|k| k >= K_INDEX_MATURE)
        .collect()
}

/// The single threshold t on `scores` (mature when `score >= t`) with the highest accuracy against
/// `mature`, and that accuracy: an upper bound on any one-threshold rule on that score, fitted on the
/// answers themselves. `None` when the slices are empty or of different lengths.
#[must_use]
pub fn best_threshold(scores: &[f64], mature: &[bool]) -> Option<(f64, f64)> {
    if scores.is_empty() || scores.len() != mature.len() {
        return None;
    }
    // 1. Sort by score; a threshold at each distinct score (and above all) splits the sorted list.
    let mut order: Vec<(f64, bool)> = scores.iter().copied().zip(mature.iter().copied()).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    // 2. Start with everything mature, then move the threshold up one distinct score at a time.
    let mut correct = order.iter().filter(|(_, m)| *m).count();
    let mut best = (order[0].0, correct);
    let mut i = 0;
    while i < order.len() {
        let t = order[i].0;
        while i < order.len() && order[i].0.total_cmp(&t).is_eq() {
            if order[i].1 {
                correct -= 1;
            } else {
                correct += 1;
            }
            i += 1;
        }
        if correct > best.1 {
            best = (order.get(i).map_or(f64::INFINITY, |p| p.0), correct);
        }
    }
    let accuracy = best.1 as f64 / order.len() as f64;
    Some((best.0, accuracy))
}

#[cfg(test)]
mod tests {
    use super::*;
    use truss_core::lab_from_srgb;

    /// An image of one colour.
    fn flat(w: u32, h: u32, rgb: [u8; 3]) -> RgbImage {
        let data = (0..w * h).flat_map(|_| rgb).collect();
        RgbImage::new(w, h, data).unwrap_or_else(|_| RgbImage::black(w, h))
    }

    /// A 120 x 80 image of `background` with discs of radius 15 at `(cx, cy)`, the first listed on top.
    fn discs(background: [u8; 3], discs: &[(i32, i32, [u8; 3])]) -> RgbImage {
        let mut data = Vec::new();
        for y in 0..80i32 {
            for x in 0..120i32 {
                let inside = discs
                    .iter()
                    .find(|&&(cx, cy, _)| (x - cx) * (x - cx) + (y - cy) * (y - cy) <= 225);
                data.extend_from_slice(&inside.map_or(background, |d| d.2));
            }
        }
        RgbImage::new(120, 80, data).unwrap_or_else(|_| RgbImage::black(120, 80))
    }

    /// A `fruit` disc in box [`LEFT`] and an `other` disc in box [`RIGHT`] on `background`.
    fn scene(background: [u8; 3], fruit: [u8; 3], other: [u8; 3]) -> RgbImage {
        discs(background, &[(30, 40, fruit), (90, 40, other)])
    }

    /// A purple LED cast: strong red and blue, weak green.
    const PURPLE: [f64; 3] = [1.25, 0.7, 1.45];

    /// Every pixel times `cast` per channel, rounded and clamped to 8 bits.
    fn lit(image: &RgbImage, cast: [f64; 3]) -> RgbImage {
        let data = image
            .as_bytes()
            .chunks_exact(3)
            .flat_map(|p| [0, 1, 2].map(|c| (f64::from(p[c]) * cast[c]).round().clamp(0.0, 255.0) as u8))
            .collect();
        RgbImage::new(image.width(), image.height(), data).unwrap_or_else(|_| RgbImage::black(1, 1))
    }

    /// The scene under [`PURPLE`] light.
    fn purple(image: &RgbImage) -> RgbImage {
        lit(image, PURPLE)
    }

    /// Colours under white light, near the medians of the photos' box centres (red 183/82/75, green
    /// 151/146/117 under their purple light) on a gray background (the photos' mean is near gray after
    /// white balance).
    const BACKGROUND: [u8; 3] = [100, 100, 100];
    const RED: [u8; 3] = [190, 60, 50];
    const ORANGE: [u8; 3] = [220, 130, 60];
    const GREEN_FRUIT: [u8; 3] = [150, 165, 110];
    const LEFT: BBox = BBox {
        x1: 14.5,
        y1: 24.5,
        x2: 45.5,
        y2: 55.5,
    };
    const RIGHT: BBox = BBox {
        x1: 74.5,
        y1: 24.5,
        x2: 105.5,
        y2: 55.5,
    };

    #[test]
    fn k_index_is_eq_5_of_the_mean_colour() {
        let rgb = [180, 90, 40];
        let expected = (180.0 + lab_from_srgb(rgb).a) / 90.0;
        let k = k_index_raw(&flat(40, 40, rgb), &BBox::new(5.0, 5.0, 30.0, 30.0));
        assert!(
            k.is_some_and(|k| (k - expected).abs() < 1e-12),
            "{k:?} vs {expected}"
        );
        // a box only partly in the image uses the part inside; one outside has no k
        assert!(k_index_raw(&flat(40, 40, rgb), &BBox::new(30.0, 30.0, 60.0, 60.0)).is_some());
        assert_eq!(
            k_index_raw(&flat(40, 40, rgb), &BBox::new(50.0, 50.0, 60.0, 60.0)),
            None
        );
    }

    #[test]
    fn k_index_samples_the_central_half_only() {
        // a red disc on green: the central half of the disc's box is all red, so k is red's k
        let img = scene(BACKGROUND, RED, GREEN_FRUIT);
        let k = k_index_raw(&img, &LEFT);
        assert!(
            k.is_some_and(|k| (k - truss_core::ripeness_k(RED)).abs() < 1e-12),
            "{k:?}"
        );
    }

    #[test]
    fn min_max_normalisation_and_threshold_on_a_known_set() {
        // k of 1, 2, 3, 4, 5: normalised 0, 0.25, 0.5, 0.75, 1; mature from 0.74, so only the top two
        let ks = [3.0, 1.0, 5.0, 4.0, 2.0];
        assert_eq!(normalise_min_max(&ks), [0.5, 0.0, 1.0, 0.75, 0.25]);
        assert_eq!(k_index_mature(&ks), [false, false, true, true, false]);
        // the threshold is at 0.74 exactly: a value normalising to 0.74 is mature, 0.7399 is not
        assert_eq!(
            k_index_mature(&[0.0, 74.0, 73.99, 100.0]),
            [false, true, false, true]
        );
        assert_eq!(normalise_min_max(&[2.0, 2.0]), [0.0, 0.0]);
        // one outlier squeezes every other fruit below 0.74: seed 000's rule then calls them all immature
        assert_eq!(
            k_index_mature(&[0.5, 1.0, 3.0, 200.0]),
            [false, false, false, true]
        );
    }

    #[test]
    fn k_index_separates_synthetic_fruit_under_white_light() {
        let red = k_index_raw(&flat(20, 20, RED), &BBox::new(0.0, 0.0, 19.0, 19.0)).unwrap_or(0.0);
        let green = k_index_raw(&flat(20, 20, GREEN_FRUIT), &BBox::new(0.0, 0.0, 19.0, 19.0)).unwrap_or(9.0);
        let leaf = k_index_raw(&flat(20, 20, [50, 110, 60]), &BBox::new(0.0, 0.0, 19.0, 19.0)).unwrap_or(9.0);
        assert_eq!(k_index_mature(&[red, green, leaf]), [true, false, false]);
    }

    #[test]
    fn best_threshold_finds_the_separating_cut() {
        let scores = [0.1, 0.4, 0.35, 0.8, 0.9, 0.5];
        let mature = [false, false, false, true, true, true];
        assert_eq!(best_threshold(&scores, &mature), Some((0.5, 1.0)));
        // all immature: the best is a threshold above every score
        assert_eq!(
            best_threshold(&[1.0, 2.0], &[false, false]),
            Some((f64::INFINITY, 1.0))
        );
        // ties are split together; 3 of 4 is the best here
        assert_eq!(
            best_threshold(&[1.0, 1.0, 2.0, 2.0], &[false, true, true, true]),
            Some((1.0, 0.75))
        );
        assert_eq!(best_threshold(&[], &[]), None);
        assert_eq!(best_threshold(&[1.0], &[]), None);
    }

    #[test]
    fn gray_world_gains_gray_out_the_mean() {
        let w = GrayWorld::of(&flat(8, 8, [200, 100, 50]));
        let g = w.gains();
        let balanced = [200.0 * g[0], 100.0 * g[1], 50.0 * g[2]];
        for c in balanced {
            assert!((c - 350.0 / 3.0).abs() < 1e-9, "{balanced:?}");
        }
        assert_eq!(GrayWorld::identity().gains(), [1.0; 3]);
        // a black image keeps finite gains
        assert!(
            GrayWorld::of(&RgbImage::black(4, 4))
                .gains()
                .iter()
                .all(|g| g.is_finite())
        );
    }

    #[test]
    fn classifier_tells_red_from_green_fruit_under_white_and_purple_light() {
        let c = RipenessClassifier::default();
        for (fruit, other) in [(RED, GREEN_FRUIT), (ORANGE, GREEN_FRUIT)] {
            for img in [
                scene(BACKGROUND, fruit, other),
                purple(&scene(BACKGROUND, fruit, other)),
            ] {
                let w = GrayWorld::of(&img);
                assert_eq!(c.class(&img, &w, &LEFT), Some(Class::FruitMature), "{fruit:?}");
                assert_eq!(c.class(&img, &w, &RIGHT), Some(Class::FruitImmature), "{other:?}");
            }
        }
    }

    #[test]
    fn gray_world_undoes_the_purple_cast() {
        // the cast is a per-channel scale, which gray world removes: every pixel's vote is the same under
        // white and purple light (up to 8-bit rounding), so the scores agree closely
        let c = RipenessClassifier::default();
        for fruit in [RED, ORANGE, GREEN_FRUIT] {
            let white = scene(BACKGROUND, fruit, GREEN_FRUIT);
            let cast = purple(&white);
            let a = c.score(&white, &GrayWorld::of(&white), &LEFT).unwrap_or(f64::NAN);
            let b = c.score(&cast, &GrayWorld::of(&cast), &LEFT).unwrap_or(f64::NAN);
            assert!(
                (a - b).abs() < 0.5,
                "{fruit:?}: {a} under white light, {b} under purple"
            );
        }
    }

    #[test]
    fn a_strong_cast_fools_the_classifier_without_gray_world_but_not_with_it() {
        // a red-heavy cast makes a green fruit look orange (u = ln(R/G) up by ln(1.5 / 0.8) = 0.63)
        let cast = lit(&scene(BACKGROUND, RED, GREEN_FRUIT), [1.5, 0.8, 1.0]);
        let c = RipenessClassifier::default();
        assert_eq!(c.is_mature(&cast, &GrayWorld::identity(), &RIGHT), Some(true));
        assert_eq!(c.is_mature(&cast, &GrayWorld::of(&cast), &RIGHT), Some(false));
        assert_eq!(c.is_mature(&cast, &GrayWorld::of(&cast), &LEFT), Some(true));
    }

    #[test]
    fn a_red_neighbour_in_the_box_corner_does_not_flip_a_green_fruit() {
        // a green fruit at (60, 40) whose box corner lies inside a red fruit at (80, 60): the corner is
        // outside the classifier's ellipse
        for img in [
            discs(BACKGROUND, &[(60, 40, GREEN_FRUIT), (80, 60, RED)]),
            purple(&discs(BACKGROUND, &[(60, 40, GREEN_FRUIT), (80, 60, RED)])),
        ] {
            let w = GrayWorld::of(&img);
            let green_box = BBox::new(44.5, 24.5, 75.5, 55.5);
            let red_pixels_in_box = (45..76)
                .flat_map(|x| (25..56).map(move |y| (x, y)))
                .filter(|&(x, y)| (x - 80) * (x - 80) + (y - 60) * (y - 60) <= 225)
                .count();
            assert!(
                red_pixels_in_box > 40,
                "the box must overlap the red fruit ({red_pixels_in_box})"
            );
            let c = RipenessClassifier::default();
            assert_eq!(c.is_mature(&img, &w, &green_box), Some(false));
            // the whole box's mean colour would be much redder than the green fruit's own
            assert!(k_index_raw(&img, &BBox::new(44.5, 24.5, 105.5, 85.5)) > k_index_raw(&img, &green_box));
        }
    }

    #[test]
    fn degenerate_boxes_do_not_panic() {
        let img = scene(BACKGROUND, RED, GREEN_FRUIT);
        let w = GrayWorld::of(&img);
        let c = RipenessClassifier::default();
        // a box outside the image or without area has no class
        assert_eq!(c.score(&img, &w, &BBox::new(200.0, 200.0, 220.0, 220.0)), None);
        assert_eq!(c.score(&img, &w, &BBox::new(30.0, 40.0, 30.0, 40.0)), None);
        // a box too thin for its ellipse to hold a pixel centre uses the pixel nearest its centre
        assert_eq!(
            c.is_mature(&img, &w, &BBox::new(30.1, 30.0, 30.4, 50.0)),
            Some(true)
        );
        assert_eq!(
            c.is_mature(&img, &w, &BBox::new(90.1, 30.0, 90.4, 50.0)),
            Some(false)
        );
        // a box half outside the image uses the pixels inside
        assert!(c.score(&img, &w, &BBox::new(100.0, -20.0, 140.0, 20.0)).is_some());
    }
}
