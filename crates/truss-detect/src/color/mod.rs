//! The classical colour detector: no model, only colour, shape and depth. Fruit are blobs of tomato-coloured
//! pixels (CIELAB: red and orange fruit by a*, green fruit by a yellowness that leaves and stems lack), split
//! where they touch by the peaks of the blob's distance transform at the fruit radius that the depth and the
//! focal length predict; each fruit is classed mature / immature by seed 000's k-index (eq. 5) on its own
//! pixels; trusses are single-linkage groups of fruit that are close in 3D (depth + intrinsics), boxed by the
//! union of their fruit boxes.
//!
//! It sees only what a camera gives: the RGB image, the aligned depth image (optional: without it the
//! detector works on colour and shape alone) and the camera intrinsics.
//!
//! Files: `config` (the settings and their keys), then the steps of [`ColorDetector`]'s `detect` in order:
//! `mask` (1–3: block colours and depths, holes, distance transform), `fruit` (4–6: centres, blocks,
//! fruit detections), `truss` (7: trusses).

mod config;
mod fruit;
mod mask;
#[cfg(test)]
pub(crate) mod tests;
mod truss;

pub use config::ColorConfig;

use truss_core::{Detection, Frame, Intrinsics, lab_from_srgb};

use crate::{DetectError, Detector};

/// Bits per channel of the colour look-up table: 6 bits (steps of 4 in 0–255) move L*, a*, b* by less than
/// 1.5 units, well inside the margins of the thresholds.
const LUT_BITS: u32 = 6;

/// Fruit colour of a pixel block, from the look-up table.
const NOT_FRUIT: u8 = 0;
/// Green (unripe) fruit colour.
const GREEN_FRUIT: u8 = 1;
/// Red, orange or turning fruit colour.
const RED_FRUIT: u8 = 2;

/// Chamfer distance units per block step (3-4 chamfer: 3 along an axis, 4 diagonally, about 3·√2).
const CHAMFER_AXIS: u16 = 3;
/// Diagonal chamfer step.
const CHAMFER_DIAG: u16 = 4;

/// A fruit candidate: a distance-transform peak and the pixel blocks assigned to it.
#[derive(Debug, Clone, Copy)]
struct Fruit {
    /// Centre, block coordinates.
    gx: usize,
    gy: usize,
    /// Inscribed radius, blocks.
    r: f32,
    /// Extent of the assigned blocks.
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
    /// Assigned blocks and the sum of their mean colours.
    n: u32,
    rgb: [u64; 3],
    /// Depth of the fruit's surface, metres (median of its valid blocks), if any.
    depth_m: Option<f64>,
}

/// The colour detector (see the module documentation). Reuses its buffers from frame to frame.
pub struct ColorDetector {
    config: ColorConfig,
    intrinsics: Intrinsics,
    /// The depth gate, metres: blocks with valid depth beyond it are not fruit.
    max_depth_m: f64,
    /// Fruit class of each 6-bit-per-channel colour.
    lut: Vec<u8>,
    /// Per block: mean colour, depth (metres, 0 = none), fruit class, distance, owner.
    block_rgb: Vec<[u8; 3]>,
    block_depth: Vec<f32>,
    mask: Vec<u8>,
    dist: Vec<u16>,
    owner: Vec<u32>,
    best: Vec<f32>,
    stack: Vec<usize>,
    seen: Vec<bool>,
    fruits: Vec<Fruit>,
    depths: Vec<Vec<f32>>,
    last_mask_width: usize,
}

impl ColorDetector {
    /// A detector for a camera with `intrinsics` (those of the colour image) that takes nothing with
    /// valid depth beyond `max_depth_m` for fruit: the counter's gate (`CountConfig::max_depth_m`, seed 000
    /// §2.3's 70 cm, which keeps the target ridge and drops the background ridges seen through the gaps),
    /// so detector and counter cut at the same depth. Without a depth image the gate only sets the far end
    /// of the fruit sizes expected.
    #[must_use]
    pub fn new(config: ColorConfig, intrinsics: Intrinsics, max_depth_m: f64) -> Self {
        let side = 1usize << LUT_BITS;
        let mut lut = vec![NOT_FRUIT; side * side * side];
        let half = 1u32 << (7 - LUT_BITS);
        for (i, entry) in lut.iter_mut().enumerate() {
            let q = |shift: u32| {
                let v = ((i >> shift) & (side - 1)) as u32;
                // The centre of the quantisation cell.
                ((v << (8 - LUT_BITS)) + half).min(255) as u8
            };
            let rgb = [q(2 * LUT_BITS), q(LUT_BITS), q(0)];
            *entry = classify(&config, rgb);
        }
        Self {
            config,
            intrinsics,
            max_depth_m,
            lut,
            block_rgb: Vec::new(),
            block_depth: Vec::new(),
            mask: Vec::new(),
            dist: Vec::new(),
            owner: Vec::new(),
            best: Vec::new(),
            stack: Vec::new(),
            seen: Vec::new(),
            fruits: Vec::new(),
            depths: Vec::new(),
            last_mask_width: 0,
        }
    }

    /// The settings.
    #[must_use]
    pub fn config(&self) -> &ColorConfig {
        &self.config
    }

    /// The depth gate, metres.
    #[must_use]
    pub fn max_depth_m(&self) -> f64 {
        self.max_depth_m
    }

    /// The smallest fruit's expected radius in blocks at depth `z` (metres), for the size gates.
    fn r_min_at(&self, g: &Grid, z: f64) -> f64 {
        g.fx_block * self.config.fruit_diameter_m.0 / 2.0 / z.max(NEAREST_DEPTH_M)
    }

    /// The last frame's fruit mask, one value per block of `step` x `step` pixels, row-major, after hole
    /// filling (0: not fruit, 1: green fruit colour, 2: red or orange fruit colour), and its width in blocks
    /// — for inspecting what the detector saw.
    #[must_use]
    pub fn last_mask(&self) -> (&[u8], usize) {
        let w = self.last_mask_width;
        (&self.mask, w)
    }
}

/// Fruit class of one colour: [`RED_FRUIT`], [`GREEN_FRUIT`] or [`NOT_FRUIT`].
fn classify(c: &ColorConfig, rgb: [u8; 3]) -> u8 {
    let lab = lab_from_srgb(rgb);
    if lab.a.hypot(lab.b) < c.min_chroma {
        NOT_FRUIT
    } else if lab.a >= c.red_a_min && lab.b > -lab.a {
        // Red to yellow hues (not magenta–blue, which no fruit or plant has).
        RED_FRUIT
    } else if lab.b - c.yellow_l_slope * lab.l >= c.yellow_min {
        GREEN_FRUIT
    } else {
        NOT_FRUIT
    }
}
/// Depths below this (metres) are taken as this in the expected fruit sizes, so a stray near depth
/// cannot make the expected radius huge; nothing in a greenhouse row is nearer than 5 cm to the camera.
const NEAREST_DEPTH_M: f64 = 0.05;

/// Half the horizontal field of view assumed when the intrinsics are unusable (a 70° lens, typical of
/// RGB-D cameras), degrees.
const FALLBACK_HALF_FOV_DEG: f64 = 35.0;

/// One frame's block grid and camera, shared by the steps.
struct Grid {
    /// Image width, pixels.
    w: usize,
    /// Block side, pixels.
    step: usize,
    /// Blocks across.
    gw: usize,
    /// Blocks down.
    gh: usize,
    /// Focal length of this image (the intrinsics scaled if the image was resized), pixels per block.
    fx_block: f64,
    /// The camera at this image's scale, for fruit centres in 3D.
    cam: Intrinsics,
}

impl Grid {
    /// The grid of a `w` x `h` image in blocks of `step` seen with `intrinsics`; `None` when it is too
    /// small for the 3x3 neighbourhoods of the steps.
    fn new(w: usize, h: usize, step: usize, intrinsics: &Intrinsics) -> Option<Self> {
        let (gw, gh) = (w / step, h / step);
        if gw < 3 || gh < 3 {
            return None;
        }
        let fx_block = if intrinsics.width > 0 {
            intrinsics.fx * w as f64 / f64::from(intrinsics.width) / step as f64
        } else {
            0.0
        };
        let fx_block = if fx_block.is_finite() && fx_block > 0.0 {
            fx_block
        } else {
            w as f64 / 2.0 / FALLBACK_HALF_FOV_DEG.to_radians().tan() / step as f64
        };
        let cam = Intrinsics {
            fx: fx_block * step as f64,
            fy: fx_block * step as f64 * intrinsics.fy / intrinsics.fx.max(f64::MIN_POSITIVE),
            ..*intrinsics
        };
        Some(Self {
            w,
            step,
            gw,
            gh,
            fx_block,
            cam,
        })
    }

    /// Number of blocks.
    fn blocks(&self) -> usize {
        self.gw * self.gh
    }
}

impl Detector for ColorDetector {
    /// Steps: 1. block colours, depths and the fruit mask; 2. small holes filled; 3. distance transform
    /// cut at depth edges; 4. fruit centres at its peaks; 5. blocks assigned to centres; 6. fruit
    /// detections; 7. trusses.
    fn detect(&mut self, frame: &Frame, out: &mut Vec<Detection>) -> Result<(), DetectError> {
        let rgb = &frame.rgb;
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        let step = self.config.step.max(1) as usize;
        let Some(g) = Grid::new(w, h, step, &self.intrinsics) else {
            return Ok(());
        };
        // Depth only where it is aligned with the colour image.
        let depth = frame
            .depth
            .as_ref()
            .filter(|d| d.width() as usize == w && d.height() as usize == h);
        self.last_mask_width = g.gw;
        self.average_blocks(rgb, depth, &g);
        self.fill_holes(&g);
        self.distance_transform(&g);
        self.find_fruit_centres(&g);
        self.assign_blocks(&g);
        let kept = self.fruit_detections(&g);
        out.extend(kept.iter().map(|(_, d)| *d));
        self.trusses(&g, &kept, out);
        Ok(())
    }
}
