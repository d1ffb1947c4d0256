//! DBSCAN (Ester et al. 1996) with scikit-learn's labels, over space or space + CIELAB colour.
//!
//! Labels follow `sklearn.cluster.DBSCAN`: a point is core when at least `min_samples` points (itself
//! included) lie within `eps` (distance `<= eps`); clusters are numbered 0, 1, … in the order of their
//! lowest-index core point; noise is −1. A border point (not core, within `eps` of cores of several
//! clusters) joins the cluster that reaches it first, which in scikit-learn's loop (and here) is the
//! cluster of lowest number among its core neighbours' clusters — so the labels are identical, not only
//! the partition.

use crate::GrowError;
use crate::grid::Grid;

/// The label of a noise point, as scikit-learn writes it.
pub const NOISE: i32 = -1;

/// DBSCAN settings, named as scikit-learn names them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dbscan {
    /// Neighbourhood radius (same unit as the coordinates).
    pub eps: f64,
    /// Points within `eps`, the point itself included, that make a point core.
    pub min_samples: usize,
}

/// Labels of a clustering and its core points.
#[derive(Debug, Clone, PartialEq)]
pub struct Clustering {
    /// Cluster per input point, [`NOISE`] for noise.
    pub labels: Vec<i32>,
    /// Whether each point is a core point.
    pub core: Vec<bool>,
    /// Number of clusters.
    pub clusters: usize,
}

impl Dbscan {
    /// Clusters `points`; the grid uses the first three coordinates, the distance all `D`.
    ///
    /// # Errors
    /// `min_samples` of 0, or what [`Grid::new`] refuses.
    pub fn fit<const D: usize>(&self, points: &[[f64; D]]) -> Result<Clustering, GrowError> {
        if self.min_samples == 0 {
            return Err(GrowError::BadSetting {
                what: "min_samples",
                value: 0.0,
                why: ">= 1",
            });
        }
        let grid = Grid::new(points, self.eps)?;
        let n = points.len();
        // 1. Core points: at least min_samples neighbours (counting stops there).
        let core: Vec<bool> = (0..n)
            .map(|i| grid.count_within(i, self.min_samples) >= self.min_samples)
            .collect();
        // 2. Grow clusters from core points in index order, depth first, as sklearn's dbscan_inner.
        let mut labels = vec![NOISE; n];
        let mut stack: Vec<usize> = Vec::new();
        let mut cluster = 0i32;
        for i in 0..n {
            if labels[i] != NOISE || !core[i] {
                continue;
            }
            labels[i] = cluster;
            stack.push(i);
            while let Some(p) = stack.pop() {
                grid.for_each_neighbour(p, |j| {
                    if labels[j] == NOISE {
                        labels[j] = cluster;
                        if core[j] {
                            stack.push(j);
                        }
                    }
                    true
                });
            }
            cluster += 1;
        }
        Ok(Clustering {
            labels,
            core,
            clusters: cluster as usize,
        })
    }
}

/// Space + colour features: `[x, y, z, L*·w, a*·w, b*·w]`, where `w` converts one CIELAB unit to the
/// coordinates' unit, so one `eps` bounds the Euclidean distance in both (the seed's "DBSCAN on colour
/// values" alongside space, §3.5 step 1).
#[must_use]
pub fn space_colour_features(xyz: &[[f64; 3]], lab: &[[f64; 3]], colour_weight: f64) -> Vec<[f64; 6]> {
    xyz.iter()
        .zip(lab)
        .map(|(p, c)| {
            [
                p[0],
                p[1],
                p[2],
                c[0] * colour_weight,
                c[1] * colour_weight,
                c[2] * colour_weight,
            ]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_blobs_and_noise() {
        let mut pts: Vec<[f64; 3]> = Vec::new();
        for k in 0..10 {
            pts.push([f64::from(k) * 0.1, 0.0, 0.0]);
            pts.push([10.0 + f64::from(k) * 0.1, 0.0, 0.0]);
        }
        pts.push([5.0, 5.0, 5.0]);
        let c = Dbscan {
            eps: 0.15,
            min_samples: 3,
        }
        .fit(&pts)
        .unwrap();
        assert_eq!(c.clusters, 2);
        assert_eq!(c.labels[0], 0);
        assert_eq!(c.labels[1], 1);
        assert_eq!(c.labels[20], NOISE);
        // Chain ends have 2 neighbours: border points of their chain.
        assert!(!c.core[0] && c.labels[0] == 0);
    }
}
