//! A uniform grid over the first three coordinates for fixed-radius neighbour queries.
//!
//! Cells are `radius` wide, so every neighbour within `radius` of a point lies in the 27 cells around the
//! point's cell. Points are copied in cell order (cache-friendly scans) and each occupied cell keeps the
//! list of its occupied neighbour cells, so a query costs no hashing. Coordinates past the third (colour,
//! say) take part in the distance but not in the cell.

use std::collections::HashMap;

use crate::GrowError;

/// The grid: points sorted by cell, the cells' ranges and their occupied neighbours.
#[derive(Debug, Clone)]
pub struct Grid<const D: usize> {
    /// The points in cell order.
    sorted: Vec<[f64; D]>,
    /// `order[k]`: the input index of `sorted[k]`.
    order: Vec<u32>,
    /// `slot[i]`: the position of input point `i` in `sorted`.
    slot: Vec<u32>,
    /// Per cell, the range of its points in `sorted`.
    ranges: Vec<(u32, u32)>,
    /// Per cell, the occupied cells among its 27 (itself included), as indices into `ranges`.
    neighbours: Vec<Vec<u32>>,
    /// Per sorted point, its cell.
    cell_of: Vec<u32>,
    radius2: f64,
}

/// The integer cell of a coordinate triple.
fn cell_key(p: &[f64], inv: f64) -> [i64; 3] {
    [
        (p[0] * inv).floor() as i64,
        (p[1] * inv).floor() as i64,
        (p[2] * inv).floor() as i64,
    ]
}

/// Squared Euclidean distance over all `D` coordinates.
#[inline]
#[must_use]
pub fn dist2<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    let mut s = 0.0;
    for k in 0..D {
        let d = a[k] - b[k];
        s += d * d;
    }
    s
}

impl<const D: usize> Grid<D> {
    /// Builds the grid for queries of `radius` (> 0) over `points` (finite, `D` ≥ 3).
    ///
    /// # Errors
    /// A non-positive radius, fewer than three coordinates, more than `u32::MAX` points or a non-finite
    /// coordinate.
    pub fn new(points: &[[f64; D]], radius: f64) -> Result<Self, GrowError> {
        if D < 3 {
            return Err(GrowError::BadSetting {
                what: "grid dimensions",
                value: D as f64,
                why: "at least 3",
            });
        }
        if !(radius > 0.0 && radius.is_finite()) {
            return Err(GrowError::BadSetting {
                what: "radius",
                value: radius,
                why: "finite and > 0",
            });
        }
        if points.len() >= u32::MAX as usize {
            return Err(GrowError::BadSetting {
                what: "points",
                value: points.len() as f64,
                why: "< 2^32",
            });
        }
        if let Some(index) = points.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(GrowError::NotFinite { what: "point", index });
        }
        let inv = 1.0 / radius;
        // 1. The cell of every point; cells numbered in order of first appearance.
        let mut ids: HashMap<[i64; 3], u32> = HashMap::new();
        let mut keys: Vec<[i64; 3]> = Vec::new();
        let cell: Vec<u32> = points
            .iter()
            .map(|p| {
                let k = cell_key(p, inv);
                *ids.entry(k).or_insert_with(|| {
                    keys.push(k);
                    (keys.len() - 1) as u32
                })
            })
            .collect();
        // 2. Counting sort of the points by cell.
        let mut counts = vec![0u32; keys.len() + 1];
        for &c in &cell {
            counts[c as usize + 1] += 1;
        }
        for k in 1..counts.len() {
            counts[k] += counts[k - 1];
        }
        let ranges: Vec<(u32, u32)> = (0..keys.len()).map(|c| (counts[c], counts[c + 1])).collect();
        let mut next = counts;
        let mut order = vec![0u32; points.len()];
        let mut slot = vec![0u32; points.len()];
        for (i, &c) in cell.iter().enumerate() {
            let at = next[c as usize];
            next[c as usize] += 1;
            order[at as usize] = i as u32;
            slot[i] = at;
        }
        let sorted: Vec<[f64; D]> = order.iter().map(|&i| points[i as usize]).collect();
        let cell_of: Vec<u32> = order.iter().map(|&i| cell[i as usize]).collect();
        // 3. Each cell's occupied neighbours.
        let neighbours = keys
            .iter()
            .map(|k| {
                let mut out = Vec::with_capacity(27);
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            if let Some(&c) = ids.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                                out.push(c);
                            }
                        }
                    }
                }
                out
            })
            .collect();
        Ok(Self {
            sorted,
            order,
            slot,
            ranges,
            neighbours,
            cell_of,
            radius2: radius * radius,
        })
    }

    /// Number of points.
    #[must_use]
    pub fn len(&self) -> usize {
        self.sorted.len()
    }

    /// Whether the grid holds no point.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.sorted.is_empty()
    }

    /// Calls `f(j)` for every input point `j` within the radius of input point `i` (itself included),
    /// stopping early when `f` returns `false`.
    pub fn for_each_neighbour(&self, i: usize, mut f: impl FnMut(usize) -> bool) {
        let s = self.slot[i] as usize;
        let p = &self.sorted[s];
        for &c in &self.neighbours[self.cell_of[s] as usize] {
            let (lo, hi) = self.ranges[c as usize];
            for k in lo as usize..hi as usize {
                if dist2(p, &self.sorted[k]) <= self.radius2 && !f(self.order[k] as usize) {
                    return;
                }
            }
        }
    }

    /// The number of points within the radius of input point `i` (itself included), counted up to `cap`.
    #[must_use]
    pub fn count_within(&self, i: usize, cap: usize) -> usize {
        let mut n = 0;
        self.for_each_neighbour(i, |_| {
            n += 1;
            n < cap
        });
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use truss_core::rng::Rng;

    #[test]
    fn neighbours_equal_brute_force() {
        let mut rng = Rng::new(3, 0);
        let pts: Vec<[f64; 4]> = (0..400)
            .map(|_| {
                [
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(0.0, 0.5),
                    rng.unit(),
                ]
            })
            .collect();
        let r = 0.21;
        let g = Grid::new(&pts, r).unwrap();
        for i in 0..pts.len() {
            let mut got = Vec::new();
            g.for_each_neighbour(i, |j| {
                got.push(j);
                true
            });
            got.sort_unstable();
            let want: Vec<usize> = (0..pts.len())
                .filter(|&j| dist2(&pts[i], &pts[j]) <= r * r)
                .collect();
            assert_eq!(got, want, "point {i}");
        }
    }

    #[test]
    fn refuses_bad_input() {
        assert!(Grid::new(&[[0.0, f64::NAN, 0.0]], 1.0).is_err());
        assert!(Grid::new(&[[0.0, 0.0, 0.0]], 0.0).is_err());
    }
}
