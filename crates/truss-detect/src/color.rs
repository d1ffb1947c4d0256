//! The classical colour detector: no model, only colour, shape and depth. Fruit are blobs of tomato-coloured
//! pixels (CIELAB: red and orange fruit by a*, green fruit by a yellowness that leaves and stems lack), split
//! where they touch by the peaks of the blob's distance transform at the fruit radius that the depth and the
//! focal length predict; each fruit is classed mature / immature by seed 000's k-index (eq. 5) on its own
//! pixels; trusses are single-linkage groups of fruit that are close in 3D (depth + intrinsics), boxed by the
//! union of their fruit boxes.
//!
//! It sees only what a camera gives: the RGB image, the aligned depth image (optional: without it the
//! detector works on colour and shape alone) and the camera intrinsics.

use truss_core::{BBox, Class, Detection, Frame, Intrinsics, lab_from_srgb, ripeness_k};

use crate::{DetectError, Detector};

/// Settings of the colour detector; parsed from `key=value,...` (see [`ColorConfig::parse`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColorConfig {
    /// Side of the square pixel blocks the detector works on (their mean colour and depth). Fruit are 40+
    /// pixels across at working distance (0.04 m at 0.7 m with fx ≈ 820), so blocks of 2 lose little box
    /// precision and make a 1280x720 frame four times cheaper.
    pub step: u32,
    /// Pixels with valid depth beyond this are not fruit: seed 000 §2.3 keeps what is nearer than 70 cm,
    /// which keeps the target ridge and drops the background ridges seen through the gaps.
    pub max_depth_m: f64,
    /// Least yellowness `b* - yellow_l_slope * L*` of a green fruit pixel. Unripe tomato skin is yellower
    /// than leaves and stems of the same lightness (measured on simulated rows under the three lighting
    /// presets: leaves and stems 95th percentile ≤ 18.5, green fruit 25th percentile ≥ 20).
    pub yellow_min: f64,
    /// How much of b* lightness alone explains (b* grows with L* on any green surface); see `yellow_min`.
    pub yellow_l_slope: f64,
    /// Least a* of a red or orange fruit pixel. Leaves and stems have a* ≤ -11 in every lighting; fruit
    /// from turning to red have a* > -8.
    pub red_a_min: f64,
    /// Least CIELAB chroma of any fruit pixel: greys (floor, wall, specular highlights) are not fruit.
    pub min_chroma: f64,
    /// Least and greatest fruit diameter, metres (cherry to round tomatoes; the simulator uses 0.04–0.07).
    pub fruit_diameter_m: (f64, f64),
    /// Depth assumed for the expected fruit size where the depth image has nothing (a typical working
    /// distance; the radius gate then uses the far end, `max_depth_m`, to stay permissive).
    pub default_depth_m: f64,
    /// A distance-transform peak is a fruit only when its inscribed radius is at least this share of the
    /// smallest fruit's radius at its depth: thin stems and slivers of fruit behind leaves are not fruit.
    pub min_radius_share: f64,
    /// A peak whose centre lies within an accepted (larger) fruit's radius plus this share of its own
    /// radius is part of that fruit: touching fruit have centres one radius plus the other apart (share 1),
    /// the shoulders of one fruit's blob lie inside it (share near 0).
    pub peak_merge: f64,
    /// A fruit pixel belongs to the fruit whose centre is nearest in units of that fruit's radius, if
    /// within this many radii: keeps stems and neighbours from stretching a fruit's box.
    pub assign_radius: f64,
    /// Neighbouring pixel blocks whose depths differ by more than this (metres) lie on an occlusion edge,
    /// where one fruit hides part of another: fruit in a truss are set back from each other by 1–3 cm,
    /// while a fruit's own surface changes this fast between neighbouring blocks only at its rim.
    pub depth_edge_m: f64,
    /// Holes in the fruit mask smaller than this share of the smallest fruit's disc are filled (specular
    /// highlights, thin pedicels across a fruit).
    pub max_hole_share: f64,
    /// Raw k-index `(R + a*) / G` (seed 000 eq. 5) at and above which a fruit is mature. 0.98 is seed 000's
    /// normalised threshold 0.74 on truss-count's reference range (0.40, 1.184).
    pub k_mature: f64,
    /// Two fruit belong to the same truss when their 3D centres are at most this many diameters apart
    /// (their measured mean, at least the middle of `fruit_diameter_m`: partly hidden fruit look small).
    /// Fruit of a truss touch or nearly touch (neighbours about 1.1 diameters apart), but depth noise and
    /// fruit hidden between two visible ones need a margin.
    pub truss_link: f64,
    /// Fruit whose inscribed radius is at least this share of the smallest fruit's radius at their depth
    /// link into trusses with each other; smaller ones (partly hidden fruit, fragments) only join the truss
    /// of a nearby larger one, so they cannot chain two neighbouring trusses into one. 0.65: at 0.85 too
    /// many of a truss's own fruit were weak and its box split in two (seven short tuning rows: 252 trusses
    /// counted of 165, mean MOTA −0.45; at 0.65: 157 of 165, MOTA 0.56; docs/benchmarks.md).
    pub truss_radius_share: f64,
    /// Least number of fruit that make a truss (a lone fruit is often a fragment or a neighbour's).
    pub min_truss_fruits: usize,
    /// Least fruit score to report a fruit (and use it in a truss).
    pub min_score: f32,
}

impl Default for ColorConfig {
    fn default() -> Self {
        Self {
            step: 2,
            max_depth_m: 0.70,
            yellow_min: 17.0,
            yellow_l_slope: 0.25,
            red_a_min: -8.0,
            min_chroma: 15.0,
            fruit_diameter_m: (0.04, 0.07),
            default_depth_m: 0.5,
            min_radius_share: 0.65,
            peak_merge: 0.5,
            assign_radius: 1.25,
            depth_edge_m: 0.008,
            max_hole_share: 0.7,
            k_mature: 0.98,
            truss_link: 1.5,
            truss_radius_share: 0.65,
            min_truss_fruits: 3,
            min_score: 0.0,
        }
    }
}

/// Keys accepted by [`ColorConfig::parse`].
const KEYS: &str = "step, max_depth, yellow_min, yellow_l_slope, red_a_min, min_chroma, min_diameter, \
                    max_diameter, default_depth, min_radius_share, peak_merge, assign_radius, depth_edge, max_hole_share, \
                    k_mature, truss_link, truss_radius_share, min_truss_fruits, min_score";

impl ColorConfig {
    /// Parses `key=value` pairs separated by commas (keys: step, max_depth, yellow_min, yellow_l_slope,
    /// red_a_min, min_chroma, min_diameter, max_diameter, default_depth, min_radius_share, peak_merge,
    /// assign_radius, depth_edge, max_hole_share, k_mature, truss_link, truss_radius_share, min_truss_fruits,
    /// min_score); keys not given keep their defaults. An empty string gives the defaults.
    ///
    /// # Errors
    /// [`DetectError::Spec`] for unknown keys, values that are not numbers, or values out of range.
    pub fn parse(spec: &str) -> Result<Self, DetectError> {
        let err = crate::spec_error("color", spec);
        let pairs = crate::spec_pairs(spec, &err)?;
        let mut c = Self::default();
        for (key, v) in pairs {
            let positive = |v: f64| {
                if v > 0.0 {
                    Ok(v)
                } else {
                    Err(err(format!("{key}={v} must be > 0")))
                }
            };
            let whole = |v: f64, lo: f64, hi: f64| {
                if v.fract() == 0.0 && (lo..=hi).contains(&v) {
                    Ok(v)
                } else {
                    Err(err(format!("{key}={v} must be a whole number in [{lo}, {hi}]")))
                }
            };
            match key {
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // whole, in [1, 16]
                "step" => c.step = whole(v, 1.0, 16.0)? as u32,
                "max_depth" => c.max_depth_m = positive(v)?,
                "yellow_min" => c.yellow_min = v,
                "yellow_l_slope" => c.yellow_l_slope = v,
                "red_a_min" => c.red_a_min = v,
                "min_chroma" => c.min_chroma = v,
                "min_diameter" => c.fruit_diameter_m.0 = positive(v)?,
                "max_diameter" => c.fruit_diameter_m.1 = positive(v)?,
                "default_depth" => c.default_depth_m = positive(v)?,
                "min_radius_share" => c.min_radius_share = positive(v)?,
                "peak_merge" => c.peak_merge = positive(v)?,
                "assign_radius" => c.assign_radius = positive(v)?,
                "max_hole_share" if v >= 0.0 => c.max_hole_share = v,
                "depth_edge" => c.depth_edge_m = positive(v)?,
                "k_mature" => c.k_mature = v,
                "truss_link" => c.truss_link = positive(v)?,
                "truss_radius_share" => c.truss_radius_share = positive(v)?,
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // whole, in [1, 1000]
                "min_truss_fruits" => c.min_truss_fruits = whole(v, 1.0, 1000.0)? as usize,
                #[allow(clippy::cast_possible_truncation)]
                "min_score" if (0.0..=1.0).contains(&v) => c.min_score = v as f32,
                "max_hole_share" | "min_score" => return Err(err(format!("{key}={v} is out of range"))),
                other => return Err(err(format!("unknown key {other:?}; expected {KEYS}"))),
            }
        }
        if c.fruit_diameter_m.0 > c.fruit_diameter_m.1 {
            return Err(err(format!(
                "min_diameter {} exceeds max_diameter {}",
                c.fruit_diameter_m.0, c.fruit_diameter_m.1
            )));
        }
        Ok(c)
    }
}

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
    /// A detector for a camera with `intrinsics` (those of the colour image).
    #[must_use]
    pub fn new(config: ColorConfig, intrinsics: Intrinsics) -> Self {
        let side = 1usize << LUT_BITS;
        let mut lut = vec![NOT_FRUIT; side * side * side];
        let half = 1u32 << (7 - LUT_BITS);
        for (i, entry) in lut.iter_mut().enumerate() {
            let q = |shift: u32| {
                let v = ((i >> shift) & (side - 1)) as u32;
                // The centre of the quantisation cell.
                #[allow(clippy::cast_possible_truncation)] // at most 255
                let c = ((v << (8 - LUT_BITS)) + half).min(255) as u8;
                c
            };
            let rgb = [q(2 * LUT_BITS), q(LUT_BITS), q(0)];
            *entry = classify(&config, rgb);
        }
        Self {
            config,
            intrinsics,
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

/// Union–find root with path halving.
fn root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

impl Detector for ColorDetector {
    #[allow(clippy::too_many_lines)] // the numbered steps read best in one place
    fn detect(&mut self, frame: &Frame, out: &mut Vec<Detection>) -> Result<(), DetectError> {
        let c = self.config;
        let rgb = &frame.rgb;
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        let step = c.step.max(1) as usize;
        let (gw, gh) = (w / step, h / step);
        if gw < 3 || gh < 3 {
            return Ok(());
        }
        // The focal length of this image (the intrinsics scaled if the image was resized), per block.
        let fx_block = if self.intrinsics.width > 0 {
            self.intrinsics.fx * w as f64 / f64::from(self.intrinsics.width) / step as f64
        } else {
            0.0
        };
        let fx_block = if fx_block.is_finite() && fx_block > 0.0 {
            fx_block
        } else {
            // No usable intrinsics: a 70° horizontal field of view.
            w as f64 / 2.0 / 35f64.to_radians().tan() / step as f64
        };
        let cam = Intrinsics {
            fx: fx_block * step as f64,
            fy: fx_block * step as f64 * self.intrinsics.fy / self.intrinsics.fx.max(f64::MIN_POSITIVE),
            ..self.intrinsics
        };
        // Depth only where it is aligned with the colour image.
        let depth = frame
            .depth
            .as_ref()
            .filter(|d| d.width() as usize == w && d.height() as usize == h);
        let n = gw * gh;
        self.last_mask_width = gw;
        self.block_rgb.clear();
        self.block_rgb.resize(n, [0; 3]);
        self.block_depth.clear();
        self.block_depth.resize(n, 0.0);
        self.mask.clear();
        self.mask.resize(n, NOT_FRUIT);
        let bytes = rgb.as_bytes();
        let side_bits = LUT_BITS;
        let shift = 8 - LUT_BITS;
        #[allow(clippy::cast_possible_truncation)] // metres of a 16-bit sensor fit f32
        let max_depth = c.max_depth_m as f32;

        // (1) Per block: mean colour, mean valid depth, and fruit colour from the look-up table; blocks
        //     with valid depth beyond `max_depth_m` are background ridge, not fruit.
        let area = (step * step) as u32;
        for gy in 0..gh {
            for gx in 0..gw {
                let mut sum = [0u32; 3];
                let (mut dsum, mut dn) = (0u32, 0u32);
                for y in gy * step..(gy + 1) * step {
                    let row = y * w;
                    for x in gx * step..(gx + 1) * step {
                        let p = 3 * (row + x);
                        sum[0] += u32::from(bytes[p]);
                        sum[1] += u32::from(bytes[p + 1]);
                        sum[2] += u32::from(bytes[p + 2]);
                        if let Some(d) = depth {
                            let v = d.as_raw()[row + x];
                            if v != 0 {
                                dsum += u32::from(v);
                                dn += 1;
                            }
                        }
                    }
                }
                #[allow(clippy::cast_possible_truncation)] // a mean of u8 values
                let mean = sum.map(|s| (s / area) as u8);
                let i = gy * gw + gx;
                self.block_rgb[i] = mean;
                #[allow(clippy::cast_possible_truncation)]
                let d = match (depth, dn) {
                    (Some(img), 1..) => (f64::from(dsum) / f64::from(dn) * img.scale_m()) as f32,
                    _ => 0.0,
                };
                self.block_depth[i] = d;
                let key = (usize::from(mean[0] >> shift) << (2 * side_bits))
                    | (usize::from(mean[1] >> shift) << side_bits)
                    | usize::from(mean[2] >> shift);
                let class = self.lut[key];
                self.mask[i] = if d > max_depth { NOT_FRUIT } else { class };
            }
        }

        // Expected smallest fruit radius in blocks at a depth (metres), for gates.
        let r_min_at = |z: f64| fx_block * c.fruit_diameter_m.0 / 2.0 / z.max(0.05);

        // (2) Fill small holes: 4-connected non-fruit regions away from the image border and smaller than
        //     `max_hole_share` of the smallest fruit's disc at the far limit (highlights, pedicels).
        let r_far = r_min_at(c.max_depth_m);
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let max_hole = (c.max_hole_share * std::f64::consts::PI * r_far * r_far) as usize;
        self.seen.clear();
        self.seen.resize(n, false);
        let mut region: Vec<usize> = Vec::new();
        for start in 0..n {
            if self.mask[start] != NOT_FRUIT || self.seen[start] {
                continue;
            }
            region.clear();
            let mut border = false;
            self.stack.clear();
            self.stack.push(start);
            self.seen[start] = true;
            let (mut reds, mut any) = (0usize, 0usize);
            while let Some(i) = self.stack.pop() {
                region.push(i);
                let (x, y) = (i % gw, i / gw);
                border |= x == 0 || y == 0 || x + 1 == gw || y + 1 == gh;
                let mut visit = |j: usize, stack: &mut Vec<usize>, seen: &mut Vec<bool>| {
                    if self.mask[j] == NOT_FRUIT {
                        if !seen[j] {
                            seen[j] = true;
                            stack.push(j);
                        }
                    } else {
                        any += 1;
                        reds += usize::from(self.mask[j] == RED_FRUIT);
                    }
                };
                if x > 0 {
                    visit(i - 1, &mut self.stack, &mut self.seen);
                }
                if x + 1 < gw {
                    visit(i + 1, &mut self.stack, &mut self.seen);
                }
                if y > 0 {
                    visit(i - gw, &mut self.stack, &mut self.seen);
                }
                if y + 1 < gh {
                    visit(i + gw, &mut self.stack, &mut self.seen);
                }
            }
            if !border && region.len() <= max_hole {
                let fill = if 2 * reds >= any { RED_FRUIT } else { GREEN_FRUIT };
                for &i in &region {
                    // A hole beyond the depth limit is background seen between fruit: keep it open.
                    if self.block_depth[i] <= max_depth {
                        self.mask[i] = fill;
                    }
                }
            }
        }

        // (3) Chamfer distance transform (3-4 units per block, two passes) of the fruit mask, with depth
        //     edges cut out: where neighbouring blocks differ in depth by more than `depth_edge_m` one fruit
        //     occludes another, and the distance restarts. The image border counts as background.
        #[allow(clippy::cast_possible_truncation)]
        let edge = c.depth_edge_m as f32;
        self.seen.clear();
        self.seen.extend(self.mask.iter().map(|&m| m != NOT_FRUIT));
        let core = &mut self.seen;
        for (i, is_core) in core.iter_mut().enumerate() {
            let di = self.block_depth[i];
            if !*is_core || di <= 0.0 {
                continue;
            }
            let (x, y) = (i % gw, i / gw);
            let cut = |j: usize| {
                let dj = self.block_depth[j];
                self.mask[j] != NOT_FRUIT && dj > 0.0 && (di - dj).abs() > edge
            };
            if (x > 0 && cut(i - 1))
                || (x + 1 < gw && cut(i + 1))
                || (y > 0 && cut(i - gw))
                || (y + 1 < gh && cut(i + gw))
            {
                *is_core = false;
            }
        }
        self.dist.clear();
        self.dist.resize(n, 0);
        for gy in 0..gh {
            for gx in 0..gw {
                let i = gy * gw + gx;
                if !core[i] {
                    continue;
                }
                if gx == 0 || gy == 0 || gx + 1 == gw || gy + 1 == gh {
                    self.dist[i] = CHAMFER_AXIS;
                    continue;
                }
                let d = |j: usize, add: u16| if core[j] { self.dist[j] + add } else { add };
                let v = d(i - 1, CHAMFER_AXIS)
                    .min(d(i - gw, CHAMFER_AXIS))
                    .min(d(i - gw - 1, CHAMFER_DIAG))
                    .min(d(i - gw + 1, CHAMFER_DIAG));
                self.dist[i] = v;
            }
        }
        for gy in (0..gh).rev() {
            for gx in (0..gw).rev() {
                let i = gy * gw + gx;
                if !core[i] || gx == 0 || gy == 0 || gx + 1 == gw || gy + 1 == gh {
                    continue;
                }
                let d = |j: usize, add: u16| if core[j] { self.dist[j] + add } else { add };
                let v = self.dist[i]
                    .min(d(i + 1, CHAMFER_AXIS))
                    .min(d(i + gw, CHAMFER_AXIS))
                    .min(d(i + gw + 1, CHAMFER_DIAG))
                    .min(d(i + gw - 1, CHAMFER_DIAG));
                self.dist[i] = v;
            }
        }

        // (4) Fruit centres: local maxima of the distance at least `min_radius_share` of the smallest
        //     fruit's radius at the local depth, strongest first; a peak inside an accepted fruit
        //     (`peak_merge` radii) is part of it.
        let mut peaks: Vec<(u16, usize)> = Vec::new();
        for gy in 1..gh - 1 {
            for gx in 1..gw - 1 {
                let i = gy * gw + gx;
                let v = self.dist[i];
                if v == 0 {
                    continue;
                }
                let neighbours = [
                    i - gw - 1,
                    i - gw,
                    i - gw + 1,
                    i - 1,
                    i + 1,
                    i + gw - 1,
                    i + gw,
                    i + gw + 1,
                ];
                if neighbours.iter().any(|&j| self.dist[j] > v) {
                    continue;
                }
                let z = if self.block_depth[i] > 0.0 {
                    f64::from(self.block_depth[i])
                } else {
                    c.max_depth_m
                };
                let r = f64::from(v) / f64::from(CHAMFER_AXIS);
                if r >= c.min_radius_share * r_min_at(z) {
                    peaks.push((v, i));
                }
            }
        }
        peaks.sort_unstable_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
        self.fruits.clear();
        for &(v, i) in &peaks {
            let (gx, gy) = (i % gw, i / gw);
            #[allow(clippy::cast_precision_loss)]
            let r = f32::from(v) / f32::from(CHAMFER_AXIS);
            #[allow(clippy::cast_precision_loss, clippy::cast_possible_truncation)]
            let inside = self.fruits.iter().any(|f| {
                let (dx, dy) = (gx as f32 - f.gx as f32, gy as f32 - f.gy as f32);
                dx.hypot(dy) < f.r + c.peak_merge as f32 * r
            });
            if !inside {
                self.fruits.push(Fruit {
                    gx,
                    gy,
                    r,
                    x0: gx,
                    y0: gy,
                    x1: gx,
                    y1: gy,
                    n: 0,
                    rgb: [0; 3],
                    depth_m: None,
                });
            }
        }

        // (5) Assign each fruit block to the fruit whose centre is nearest in
        //     units of its radius (within `assign_radius`); each fruit's box is the extent of its blocks.
        self.owner.clear();
        self.owner.resize(n, u32::MAX);
        self.best.clear();
        self.best.resize(n, f32::INFINITY);
        #[allow(clippy::cast_possible_truncation)]
        let reach = c.assign_radius as f32;
        for (k, f) in self.fruits.iter().enumerate() {
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let span = (reach * f.r).ceil() as usize + 1;
            for y in f.gy.saturating_sub(span)..(f.gy + span + 1).min(gh) {
                for x in f.gx.saturating_sub(span)..(f.gx + span + 1).min(gw) {
                    let i = y * gw + x;
                    if self.mask[i] == NOT_FRUIT {
                        continue;
                    }
                    #[allow(clippy::cast_precision_loss)]
                    let (dx, dy) = (x as f32 - f.gx as f32, y as f32 - f.gy as f32);
                    let q = dx.hypot(dy) / f.r.max(0.5);
                    if q <= reach && q < self.best[i] {
                        self.best[i] = q;
                        #[allow(clippy::cast_possible_truncation)] // far fewer fruit than 2^32
                        let owner = k as u32;
                        self.owner[i] = owner;
                    }
                }
            }
        }
        self.depths.resize_with(self.fruits.len(), Vec::new);
        for d in &mut self.depths {
            d.clear();
        }
        for i in 0..n {
            let Some(f) = self.fruits.get_mut(self.owner[i] as usize) else {
                continue;
            };
            let (x, y) = (i % gw, i / gw);
            f.x0 = f.x0.min(x);
            f.x1 = f.x1.max(x);
            f.y0 = f.y0.min(y);
            f.y1 = f.y1.max(y);
            f.n += 1;
            for ch in 0..3 {
                f.rgb[ch] += u64::from(self.block_rgb[i][ch]);
            }
            if self.block_depth[i] > 0.0 {
                self.depths[self.owner[i] as usize].push(self.block_depth[i]);
            }
        }
        for (f, d) in self.fruits.iter_mut().zip(&mut self.depths) {
            if !d.is_empty() {
                let mid = d.len() / 2;
                let (_, m, _) = d.select_nth_unstable_by(mid, f32::total_cmp);
                f.depth_m = Some(f64::from(*m));
            }
        }

        // (6) Fruit detections: class by the k-index of the fruit's mean colour, score by how much of the
        //     expected disc the blob fills and how its radius fits the depth.
        let s = step as f32;
        let mut kept: Vec<(Fruit, Detection)> = Vec::with_capacity(self.fruits.len());
        for f in &self.fruits {
            if f.n == 0 {
                continue;
            }
            #[allow(clippy::cast_possible_truncation)]
            let mean = f.rgb.map(|v| (v / u64::from(f.n)).min(255) as u8);
            let class = if ripeness_k(mean) >= c.k_mature {
                Class::FruitMature
            } else {
                Class::FruitImmature
            };
            let z = f.depth_m.unwrap_or(c.default_depth_m);
            let r_expected = fx_block * (c.fruit_diameter_m.0 + c.fruit_diameter_m.1) / 4.0 / z.max(0.05);
            let size_fit = (f64::from(f.r) / r_expected).min(1.0);
            #[allow(clippy::cast_precision_loss)]
            let fill = (f64::from(f.n) / (std::f64::consts::PI * f64::from(f.r).powi(2)).max(1.0)).min(1.0);
            #[allow(clippy::cast_possible_truncation)]
            let score = (0.3 + 0.4 * size_fit + 0.3 * fill).clamp(0.0, 1.0) as f32;
            if score < c.min_score {
                continue;
            }
            #[allow(clippy::cast_precision_loss)]
            let bbox = BBox::new(
                f.x0 as f32 * s - 0.5,
                f.y0 as f32 * s - 0.5,
                (f.x1 + 1) as f32 * s - 0.5,
                (f.y1 + 1) as f32 * s - 0.5,
            );
            kept.push((*f, Detection { class, score, bbox }));
        }
        out.extend(kept.iter().map(|(_, d)| *d));

        // (7) Trusses: single linkage of fruit in 3D (centre pixel + depth through the intrinsics) at
        //     `truss_link` mean diameters; a truss box is the union of its fruit boxes.
        let known: Vec<f64> = kept.iter().filter_map(|(f, _)| f.depth_m).collect();
        let fallback_z = if known.is_empty() {
            c.default_depth_m
        } else {
            let mut k = known;
            let mid = k.len() / 2;
            let (_, m, _) = k.select_nth_unstable_by(mid, f64::total_cmp);
            *m
        };
        let points: Vec<([f64; 3], f64)> = kept
            .iter()
            .map(|(f, d)| {
                let z = f.depth_m.unwrap_or(fallback_z);
                let (u, v) = d.bbox.center();
                // The fruit's centre lies one radius behind its visible surface.
                let diameter = 2.0 * f64::from(f.r) * z / fx_block;
                let p = cam.deproject(f64::from(u), f64::from(v), z + diameter / 2.0);
                (p, diameter)
            })
            .collect();
        let mean_diameter = (c.fruit_diameter_m.0 + c.fruit_diameter_m.1) / 2.0;
        let linked = |i: usize, j: usize| {
            let ((a, da), (b, db)) = (points[i], points[j]);
            let dist = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            // Partly hidden fruit look smaller than they are: the link uses at least the mean size.
            let size = ((da + db) / 2.0).max(mean_diameter);
            (dist <= c.truss_link * size).then_some(dist / size)
        };
        // Only fruit seen large enough chain into trusses; smaller ones (partly hidden fruit, fragments)
        // join the truss of the nearest such fruit, so they cannot bridge two trusses.
        let strong: Vec<bool> = kept
            .iter()
            .map(|(f, _)| {
                let z = f.depth_m.map_or(c.max_depth_m, |z| z);
                f64::from(f.r) >= c.truss_radius_share * r_min_at(z)
            })
            .collect();
        let mut parent: Vec<usize> = (0..points.len()).collect();
        for i in 0..points.len() {
            for j in i + 1..points.len() {
                if strong[i] && strong[j] && linked(i, j).is_some() {
                    let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
                    parent[ri.max(rj)] = ri.min(rj);
                }
            }
        }
        for i in (0..points.len()).filter(|&i| !strong[i]) {
            let nearest = (0..points.len())
                .filter(|&j| strong[j])
                .filter_map(|j| linked(i, j).map(|q| (j, q)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((j, _)) = nearest {
                parent[i] = root(&mut parent, j);
            }
        }
        let mut groups: Vec<(BBox, usize, f32)> = Vec::new();
        let mut group_of: Vec<usize> = vec![usize::MAX; points.len()];
        for (i, (_, det)) in kept.iter().enumerate() {
            let r = root(&mut parent, i);
            let b = det.bbox;
            if group_of[r] == usize::MAX {
                group_of[r] = groups.len();
                groups.push((b, 0, 0.0));
            }
            let g = &mut groups[group_of[r]];
            g.0 = g.0.union(&b);
            g.1 += 1;
            g.2 += det.score;
        }
        for (bbox, count, score_sum) in groups {
            if count >= c.min_truss_fruits {
                #[allow(clippy::cast_precision_loss)]
                let score = score_sum / count as f32;
                out.push(Detection {
                    class: Class::Truss,
                    score,
                    bbox,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use truss_core::{DepthImage, Lab, RgbImage, srgb_from_lab};

    const W: u32 = 1280;
    const H: u32 = 720;
    /// Typical simulated-greenhouse focal length (camera.yaml of a row run).
    const FX: f64 = 824.0;

    fn lab(l: f64, a: f64, b: f64) -> [u8; 3] {
        srgb_from_lab(Lab { l, a, b })
    }

    /// Median leaf, green fruit and red fruit colours measured on simulated frames (CIELAB).
    fn leaf() -> [u8; 3] {
        lab(39.0, -23.6, 24.0)
    }
    fn green() -> [u8; 3] {
        lab(50.0, -21.0, 37.0)
    }
    fn red() -> [u8; 3] {
        lab(47.0, 30.0, 38.0)
    }

    /// A disc in the scene: centre, radius (pixels), colour, depth of its surface (metres).
    struct Disc {
        cx: f64,
        cy: f64,
        r: f64,
        rgb: [u8; 3],
        z: f64,
    }

    fn disc(cx: f64, cy: f64, z: f64, rgb: [u8; 3]) -> Disc {
        // A 55 mm fruit at depth z.
        Disc {
            cx,
            cy,
            r: FX * 0.0275 / z,
            rgb,
            z,
        }
    }

    /// A leaf-green frame at 0.5 m with `discs` drawn in order (later ones in front), depth if `with_depth`.
    fn scene(discs: &[Disc], with_depth: bool) -> Frame {
        let mut rgb = vec![0u8; (W * H * 3) as usize];
        let mut depth = vec![500u16; (W * H) as usize];
        for y in 0..H as usize {
            for x in 0..W as usize {
                let i = y * W as usize + x;
                let mut c = leaf();
                for d in discs {
                    if (x as f64 - d.cx).hypot(y as f64 - d.cy) <= d.r {
                        c = d.rgb;
                        depth[i] = (d.z * 1000.0) as u16;
                    }
                }
                rgb[3 * i..3 * i + 3].copy_from_slice(&c);
            }
        }
        Frame {
            index: 0,
            timestamp_s: 0.0,
            rgb: RgbImage::new(W, H, rgb).unwrap(),
            depth: with_depth.then(|| DepthImage::new(W, H, depth, 0.001).unwrap()),
            odometry: None,
        }
    }

    fn truth_box(d: &Disc) -> BBox {
        BBox::new(
            (d.cx - d.r) as f32,
            (d.cy - d.r) as f32,
            (d.cx + d.r) as f32,
            (d.cy + d.r) as f32,
        )
    }

    fn detect(frame: &Frame, config: ColorConfig) -> Vec<Detection> {
        let mut d = ColorDetector::new(config, Intrinsics::centered(W, H, FX, FX));
        let mut out = Vec::new();
        d.detect(frame, &mut out).unwrap();
        out
    }

    fn fruit(out: &[Detection]) -> Vec<Detection> {
        out.iter().copied().filter(|d| d.class.is_fruit()).collect()
    }

    /// The detection of `class` best overlapping `b`, and the IoU.
    fn best(out: &[Detection], b: &BBox) -> Option<(Detection, f32)> {
        out.iter()
            .map(|d| (*d, d.bbox.iou(b)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }

    #[test]
    fn separate_discs_give_tight_boxes_and_the_right_classes() {
        let discs = [disc(300.0, 300.0, 0.5, red()), disc(900.0, 400.0, 0.5, green())];
        for with_depth in [true, false] {
            let out = detect(&scene(&discs, with_depth), ColorConfig::default());
            let f = fruit(&out);
            assert_eq!(f.len(), 2, "depth {with_depth}: {f:?}");
            for (d, class) in discs.iter().zip([Class::FruitMature, Class::FruitImmature]) {
                let (det, iou) = best(&f, &truth_box(d)).unwrap();
                assert!(iou > 0.85, "depth {with_depth}: IoU {iou} for {det:?}");
                assert_eq!(det.class, class);
            }
            assert!(
                out.iter().all(|d| d.class != Class::Truss),
                "two fruit 0.6 m apart are no truss: {out:?}"
            );
        }
    }

    #[test]
    fn touching_discs_are_split() {
        // Three touching green fruit in a row and two touching red ones, at 0.45 m.
        let r = FX * 0.0275 / 0.45;
        let discs = [
            disc(300.0, 360.0, 0.45, green()),
            disc(300.0 + 2.0 * r, 360.0, 0.45, green()),
            disc(300.0 + r, 360.0 + 1.9 * r, 0.45, green()),
            disc(900.0, 300.0, 0.45, red()),
            disc(900.0 + 1.95 * r, 300.0, 0.45, red()),
        ];
        let out = detect(&scene(&discs, true), ColorConfig::default());
        let f = fruit(&out);
        assert_eq!(f.len(), discs.len(), "{f:?}");
        for d in &discs {
            let (det, iou) = best(&f, &truth_box(d)).unwrap();
            assert!(iou > 0.7, "IoU {iou} for {det:?}");
        }
    }

    #[test]
    fn highlights_do_not_split_a_fruit() {
        let d = disc(640.0, 360.0, 0.5, green());
        let mut frame = scene(std::slice::from_ref(&d), true);
        // A white specular spot, a fifth of the radius, above and left of the centre.
        let bytes = frame.rgb.as_bytes_mut();
        let (hx, hy, hr) = (d.cx - 0.35 * d.r, d.cy - 0.35 * d.r, 0.2 * d.r);
        for y in 0..H as usize {
            for x in 0..W as usize {
                if (x as f64 - hx).hypot(y as f64 - hy) <= hr {
                    let i = 3 * (y * W as usize + x);
                    bytes[i..i + 3].copy_from_slice(&[245, 245, 240]);
                }
            }
        }
        let f = fruit(&detect(&frame, ColorConfig::default()));
        assert_eq!(f.len(), 1, "{f:?}");
        assert!(f[0].bbox.iou(&truth_box(&d)) > 0.85, "{f:?}");
    }

    #[test]
    fn far_fruit_are_dropped_by_depth() {
        let discs = [disc(300.0, 360.0, 0.5, red()), disc(900.0, 360.0, 1.2, red())];
        let f = fruit(&detect(&scene(&discs, true), ColorConfig::default()));
        assert_eq!(f.len(), 1, "{f:?}");
        assert!(f[0].bbox.iou(&truth_box(&discs[0])) > 0.85);
    }

    #[test]
    fn trusses_are_groups_of_nearby_fruit_at_similar_depth() {
        let r = FX * 0.0275 / 0.5;
        let cluster = |x: f64, z: f64, rgb: [u8; 3]| {
            vec![
                disc(x, 250.0, z, rgb),
                disc(x + 2.0 * r, 250.0, z, rgb),
                disc(x + r, 250.0 + 1.9 * r, z, rgb),
            ]
        };
        // Two trusses 0.25 m apart side by side, and a third 0.18 m behind the first, partly hidden by it.
        let mut discs = cluster(150.0, 0.5, green());
        discs.extend(cluster(150.0 + FX * 0.25 / 0.5 + 2.0 * r, 0.5, red()));
        let rb = FX * 0.0275 / 0.68;
        let behind = vec![
            disc(180.0, 250.0 + 3.2 * r, 0.68, green()),
            disc(180.0 + 2.0 * rb, 250.0 + 3.2 * r, 0.68, green()),
            disc(180.0 + rb, 250.0 + 3.2 * r + 1.9 * rb, 0.68, green()),
        ];
        let mut all = behind;
        all.extend(discs);
        let out = detect(&scene(&all, true), ColorConfig::default());
        let trusses: Vec<BBox> = out
            .iter()
            .filter(|d| d.class == Class::Truss)
            .map(|d| d.bbox)
            .collect();
        assert_eq!(trusses.len(), 3, "{trusses:?}");
        for group in [&all[0..3], &all[3..6], &all[6..9]] {
            let union = group.iter().map(truth_box).reduce(|a, b| a.union(&b)).unwrap();
            let iou = trusses.iter().map(|t| t.iou(&union)).fold(0.0, f32::max);
            assert!(iou > 0.8, "IoU {iou} for {union:?} among {trusses:?}");
        }
    }

    #[test]
    fn a_leaf_only_frame_has_no_detections() {
        let out = detect(&scene(&[], true), ColorConfig::default());
        assert!(out.is_empty(), "{out:?}");
    }

    #[test]
    fn odd_frames_do_not_panic() {
        let k = Intrinsics::centered(W, H, FX, FX);
        let mut d = ColorDetector::new(ColorConfig::default(), k);
        let mut out = Vec::new();
        for (w, h) in [(1, 1), (2, 5), (7, 3), (641, 359)] {
            let frame = Frame {
                index: 0,
                timestamp_s: 0.0,
                rgb: RgbImage::new(w, h, vec![200; (w * h * 3) as usize]).unwrap(),
                // A depth image of the wrong size is ignored.
                depth: Some(DepthImage::new(3, 3, vec![0; 9], 0.001).unwrap()),
                odometry: None,
            };
            d.detect(&frame, &mut out).unwrap();
        }
        let bad = Intrinsics { fx: 0.0, ..k };
        let mut d = ColorDetector::new(ColorConfig::default(), bad);
        d.detect(&scene(&[disc(640.0, 360.0, 0.5, red())], true), &mut out)
            .unwrap();
    }

    #[test]
    fn specs_parse_and_bad_ones_are_refused() {
        assert_eq!(ColorConfig::parse("").unwrap(), ColorConfig::default());
        let c = ColorConfig::parse("step=4, max_depth=0.8,truss_link=2,min_truss_fruits=3").unwrap();
        assert_eq!(
            (c.step, c.max_depth_m, c.truss_link, c.min_truss_fruits),
            (4, 0.8, 2.0, 3)
        );
        for spec in [
            "step=0",
            "step=1.5",
            "max_depth=-1",
            "miss=0.1",
            "step",
            "yellow_min=abc",
            "min_diameter=0.08",
            "min_score=2",
            "k_mature=nan",
        ] {
            assert!(ColorConfig::parse(spec).is_err(), "{spec}");
        }
    }
}
