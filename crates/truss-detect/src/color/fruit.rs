//! Steps 4–6 of the colour detector: fruit centres at the distance transform's peaks, each fruit block
//! assigned to its nearest centre, and the fruit detections with their maturity and score.

use truss_core::{BBox, Class, Detection, ripeness_k};

use super::{CHAMFER_AXIS, ColorDetector, Fruit, Grid, NEAREST_DEPTH_M, NOT_FRUIT};

impl ColorDetector {
    /// (4) Fruit centres: local maxima of the distance at least `min_radius_share` of the smallest
    ///     fruit's radius at the local depth, strongest first; a peak inside an accepted fruit
    ///     (`peak_merge` radii) is part of it.
    pub(super) fn find_fruit_centres(&mut self, g: &Grid) {
        let (c, gw, gh) = (self.config, g.gw, g.gh);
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
                    self.max_depth_m
                };
                let r = f64::from(v) / f64::from(CHAMFER_AXIS);
                if r >= c.min_radius_share * self.r_min_at(g, z) {
                    peaks.push((v, i));
                }
            }
        }
        peaks.sort_unstable_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
        self.fruits.clear();
        for &(v, i) in &peaks {
            let (gx, gy) = (i % gw, i / gw);
            let r = f32::from(v) / f32::from(CHAMFER_AXIS);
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
    }

    /// (5) Assign each fruit block to the fruit whose centre is nearest in units of its radius (within
    ///     `assign_radius`); each fruit's box is the extent of its blocks, its depth their median.
    pub(super) fn assign_blocks(&mut self, g: &Grid) {
        let (c, gw, gh, n) = (self.config, g.gw, g.gh, g.blocks());
        self.owner.clear();
        self.owner.resize(n, u32::MAX);
        self.best.clear();
        self.best.resize(n, f32::INFINITY);
        let reach = c.assign_radius as f32;
        for (k, f) in self.fruits.iter().enumerate() {
            let span = (reach * f.r).ceil() as usize + 1;
            for y in f.gy.saturating_sub(span)..(f.gy + span + 1).min(gh) {
                for x in f.gx.saturating_sub(span)..(f.gx + span + 1).min(gw) {
                    let i = y * gw + x;
                    if self.mask[i] == NOT_FRUIT {
                        continue;
                    }
                    let (dx, dy) = (x as f32 - f.gx as f32, y as f32 - f.gy as f32);
                    let q = dx.hypot(dy) / f.r.max(0.5);
                    if q <= reach && q < self.best[i] {
                        self.best[i] = q;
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
    }

    /// (6) Fruit detections: class by the k-index of the fruit's mean colour, score by how much of the
    ///     expected disc the blob fills and how its radius fits the depth; each with its fruit.
    pub(super) fn fruit_detections(&self, g: &Grid) -> Vec<(Fruit, Detection)> {
        let (c, step) = (self.config, g.step);
        let s = step as f32;
        let mut kept: Vec<(Fruit, Detection)> = Vec::with_capacity(self.fruits.len());
        for f in &self.fruits {
            if f.n == 0 {
                continue;
            }
            let mean = f.rgb.map(|v| (v / u64::from(f.n)).min(255) as u8);
            let class = if ripeness_k(mean) >= c.k_mature {
                Class::FruitMature
            } else {
                Class::FruitImmature
            };
            let z = f.depth_m.unwrap_or(c.default_depth_m);
            let r_expected =
                g.fx_block * (c.fruit_diameter_m.0 + c.fruit_diameter_m.1) / 4.0 / z.max(NEAREST_DEPTH_M);
            let size_fit = (f64::from(f.r) / r_expected).min(1.0);
            let fill = (f64::from(f.n) / (std::f64::consts::PI * f64::from(f.r).powi(2)).max(1.0)).min(1.0);
            let score = (0.3 + 0.4 * size_fit + 0.3 * fill).clamp(0.0, 1.0) as f32;
            if score < c.min_score {
                continue;
            }
            let bbox = BBox::new(
                f.x0 as f32 * s - 0.5,
                f.y0 as f32 * s - 0.5,
                (f.x1 + 1) as f32 * s - 0.5,
                (f.y1 + 1) as f32 * s - 0.5,
            );
            kept.push((*f, Detection { class, score, bbox }));
        }
        kept
    }
}
