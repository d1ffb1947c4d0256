//! DBSCAN (Ester et al. 1996) with scikit-learn's labels, over space or space + CIELAB colour.
//!
//! Labels follow `sklearn.cluster.DBSCAN`: a point is core when at least `min_samples` points (itself
//! included) lie within `eps` (distance `<= eps`); clusters are numbered 0, 1, … in the order of their
//! lowest-index core point; noise is −1. A border point (not core, within `eps` of cores of several
//! clusters) joins the cluster that reaches it first, which in scikit-learn's loop is the cluster of lowest
//! number among its core neighbours' clusters — so the labels are identical, not only the partition.
//!
//! The work runs on rayon's pool in three passes, each over all points in parallel and in the grid's
//! memory order: core flags; the components of core points within `eps` of each other (each close pair
//! once, into a lock-free union–find whose roots are each component's lowest index, which numbers the
//! clusters as scikit-learn does); each border point's lowest-numbered core neighbour's cluster. The
//! labels do not depend on the thread count.

use std::sync::atomic::{AtomicU32, Ordering};

use rayon::prelude::*;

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
        // 1. Core points, per sorted slot (memory order): at least min_samples neighbours (counting stops
        // there).
        let core_slot: Vec<bool> = (0..n)
            .into_par_iter()
            .with_min_len(PAR_CHUNK)
            .map(|k| grid.count_within_slot(k, self.min_samples) >= self.min_samples)
            .collect();
        // 2. Components of core points within eps of each other, each close pair visited once. Union by
        // input index keeps each component's root at its lowest input index, so numbering roots in index
        // order numbers clusters as sklearn's loop does (in order of their lowest-index core point).
        let parent: Vec<AtomicU32> = (0..n as u32).map(AtomicU32::new).collect();
        (0..grid.cells())
            .into_par_iter()
            .with_min_len(PAR_CHUNK / 16)
            .for_each(|c| {
                grid.for_each_close_pair(
                    c,
                    |k| core_slot[k],
                    |k, l| union(&parent, grid.input_index(k) as u32, grid.input_index(l) as u32),
                );
            });
        let core: Vec<bool> = (0..n).map(|i| core_slot[grid.slot_of(i)]).collect();
        let mut labels = vec![NOISE; n];
        let mut cluster = 0i32;
        for i in 0..n {
            if core[i] {
                let root = find(&parent, i as u32) as usize;
                if root == i {
                    labels[i] = cluster;
                    cluster += 1;
                } else {
                    labels[i] = labels[root];
                }
            }
        }
        // 3. Border points: the lowest-numbered cluster among their core neighbours' (the first to reach
        // them in sklearn's loop, which grows cluster 0 fully, then 1, ...).
        let border: Vec<(usize, i32)> = (0..n)
            .into_par_iter()
            .with_min_len(PAR_CHUNK)
            .filter(|&k| !core_slot[k])
            .filter_map(|k| {
                let mut best = i32::MAX;
                grid.for_each_neighbour_slot(k, |l| {
                    if core_slot[l] {
                        best = best.min(labels[grid.input_index(l)]);
                    }
                    true
                });
                (best != i32::MAX).then_some((grid.input_index(k), best))
            })
            .collect();
        for (i, l) in border {
            labels[i] = l;
        }
        Ok(Clustering {
            labels,
            core,
            clusters: cluster as usize,
        })
    }
}

/// Points per rayon task: a grid query costs well under a microsecond, so small tasks would cost more to
/// schedule than to run.
const PAR_CHUNK: usize = 4096;

/// The root of `x`'s set, halving the path on the way (each node pointed at its grandparent). Parents only
/// ever move to lower indices, so concurrent halving and linking keep every path acyclic.
fn find(parent: &[AtomicU32], mut x: u32) -> u32 {
    loop {
        let p = parent[x as usize].load(Ordering::Acquire);
        if p == x {
            return x;
        }
        let g = parent[p as usize].load(Ordering::Acquire);
        if g != p {
            let _ = parent[x as usize].compare_exchange(p, g, Ordering::AcqRel, Ordering::Acquire);
        }
        x = g;
    }
}

/// Joins the sets of `a` and `b`, the higher root linked under the lower, retried if another thread
/// linked that root first (lock-free union–find).
fn union(parent: &[AtomicU32], a: u32, b: u32) {
    let (mut a, mut b) = (a, b);
    loop {
        a = find(parent, a);
        b = find(parent, b);
        if a == b {
            return;
        }
        let (hi, lo) = if a > b { (a, b) } else { (b, a) };
        if parent[hi as usize]
            .compare_exchange(hi, lo, Ordering::AcqRel, Ordering::Acquire)
            .is_ok()
        {
            return;
        }
    }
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

    /// scikit-learn's sequential loop (grow clusters from core points in index order, depth first), the
    /// reference for the parallel passes.
    fn sequential(points: &[[f64; 4]], eps: f64, min_samples: usize) -> Vec<i32> {
        let n = points.len();
        let grid = Grid::new(points, eps).unwrap();
        let near = |i: usize| -> Vec<usize> {
            let mut out = Vec::new();
            grid.for_each_neighbour(i, |j| {
                out.push(j);
                true
            });
            out
        };
        let core: Vec<bool> = (0..n).map(|i| near(i).len() >= min_samples).collect();
        let mut labels = vec![NOISE; n];
        let mut cluster = 0;
        for i in 0..n {
            if labels[i] != NOISE || !core[i] {
                continue;
            }
            labels[i] = cluster;
            let mut stack = vec![i];
            while let Some(p) = stack.pop() {
                for j in near(p) {
                    if labels[j] == NOISE {
                        labels[j] = cluster;
                        if core[j] {
                            stack.push(j);
                        }
                    }
                }
            }
            cluster += 1;
        }
        labels
    }

    /// Sparse random points (many small clusters, many border points between them), ten times
    /// [`PAR_CHUNK`] of them, on 4 threads: the labels equal the sequential loop's.
    #[test]
    fn parallel_labels_equal_the_sequential_loop() {
        let mut rng = truss_core::rng::Rng::new(5, 0);
        let pts: Vec<[f64; 4]> = (0..10 * PAR_CHUNK)
            .map(|_| [0, 1, 2, 3].map(|k| rng.uniform(0.0, if k < 3 { 23.0 } else { 1.0 })))
            .collect();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(4).build().unwrap();
        for (eps, min_samples) in [(0.6, 4), (0.8, 6), (0.5, 2)] {
            let got = pool.install(|| Dbscan { eps, min_samples }.fit(&pts)).unwrap();
            let want = sequential(&pts, eps, min_samples);
            assert!(got.clusters > 5, "{} clusters", got.clusters);
            assert_eq!(got.labels, want, "eps {eps}, min_samples {min_samples}");
        }
    }
}
