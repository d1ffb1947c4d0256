//! Steps 1–3 of the colour detector: the block grid's mean colours and depths and the fruit mask they
//! give, the mask's small holes filled, and its distance transform cut at depth edges.

use truss_core::{DepthImage, RgbImage};

use super::{CHAMFER_AXIS, CHAMFER_DIAG, ColorDetector, GREEN_FRUIT, Grid, LUT_BITS, NOT_FRUIT, RED_FRUIT};

impl ColorDetector {
    /// (1) Per block: mean colour, mean valid depth, and fruit colour from the look-up table; blocks
    ///     with valid depth beyond the depth gate are background ridge, not fruit.
    pub(super) fn average_blocks(&mut self, rgb: &RgbImage, depth: Option<&DepthImage>, g: &Grid) {
        let (w, step, gw, gh, n) = (g.w, g.step, g.gw, g.gh, g.blocks());
        self.block_rgb.clear();
        self.block_rgb.resize(n, [0; 3]);
        self.block_depth.clear();
        self.block_depth.resize(n, 0.0);
        self.mask.clear();
        self.mask.resize(n, NOT_FRUIT);
        let bytes = rgb.as_bytes();
        let side_bits = LUT_BITS;
        let shift = 8 - LUT_BITS;
        let max_depth = self.max_depth_m as f32;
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
                let mean = sum.map(|s| (s / area) as u8);
                let i = gy * gw + gx;
                self.block_rgb[i] = mean;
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
    }

    /// (2) Fill small holes: 4-connected non-fruit regions away from the image border and smaller than
    ///     `max_hole_share` of the smallest fruit's disc at the far limit (highlights, pedicels).
    pub(super) fn fill_holes(&mut self, g: &Grid) {
        let (c, gw, gh, n) = (self.config, g.gw, g.gh, g.blocks());
        let max_depth = self.max_depth_m as f32;
        let r_far = self.r_min_at(g, self.max_depth_m);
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
    }

    /// (3) Chamfer distance transform (3-4 units per block, two passes) of the fruit mask, with depth
    ///     edges cut out: where neighbouring blocks differ in depth by more than `depth_edge_m` one fruit
    ///     occludes another, and the distance restarts. The image border counts as background.
    pub(super) fn distance_transform(&mut self, g: &Grid) {
        let (c, gw, gh, n) = (self.config, g.gw, g.gh, g.blocks());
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
    }
}
