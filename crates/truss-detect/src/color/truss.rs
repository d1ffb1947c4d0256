//! Step 7 of the colour detector: trusses as single-linkage groups of fruit close in 3D.

use truss_core::{BBox, Class, Detection};

use super::{ColorDetector, Fruit, Grid};

impl ColorDetector {
    /// (7) Trusses: single linkage of fruit in 3D (centre pixel + depth through the intrinsics) at
    ///     `truss_link` mean diameters; a truss box is the union of its fruit boxes. Appends the trusses of
    ///     at least `min_truss_fruits` fruit to `out`.
    pub(super) fn trusses(&self, g: &Grid, kept: &[(Fruit, Detection)], out: &mut Vec<Detection>) {
        let c = self.config;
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
                let diameter = 2.0 * f64::from(f.r) * z / g.fx_block;
                let p = g.cam.deproject(f64::from(u), f64::from(v), z + diameter / 2.0);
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
                let z = f.depth_m.map_or(self.max_depth_m, |z| z);
                f64::from(f.r) >= c.truss_radius_share * self.r_min_at(g, z)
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
            let group = &mut groups[group_of[r]];
            group.0 = group.0.union(&b);
            group.1 += 1;
            group.2 += det.score;
        }
        for (bbox, count, score_sum) in groups {
            if count >= c.min_truss_fruits {
                let score = score_sum / count as f32;
                out.push(Detection {
                    class: Class::Truss,
                    score,
                    bbox,
                });
            }
        }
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
