//! A uniform grid over the first three coordinates for fixed-radius neighbour queries.
//!
//! Cells are `radius` wide, so every neighbour within `radius` of a point lies in the 27 cells around the
//! point's cell. Points are sorted by their cell's packed key (x, then y, then z: a cache-friendly order)
//! and each occupied cell keeps the list of its occupied neighbour cells, itself first (the likeliest
//! neighbours, so capped counts stop early), so a query costs no lookup. Coordinates past the third
//! (colour, say) take part in the distance but not in the cell. Queries come in two spaces: input indices
//! (`for_each_neighbour`) and sorted slots (`*_slot`, `for_each_close_pair`), the latter for passes that
//! walk the points in memory order.

use rayon::prelude::*;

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
    /// Cell `c`'s occupied neighbour cells (itself first) are `adjacent[adjacent_at[c]..adjacent_at[c + 1]]`.
    adjacent: Vec<u32>,
    /// See `adjacent`.
    adjacent_at: Vec<u32>,
    /// Per sorted point, its cell.
    cell_of: Vec<u32>,
    radius2: f64,
}

/// Bits of each axis's cell number in a packed key: 2^21 cells (6 km at a 3 mm radius) per axis.
const AXIS_BITS: u32 = 21;
/// Largest cell number on an axis, leaving room for the neighbour above it.
const AXIS_MAX: u64 = (1 << AXIS_BITS) - 2;

/// The packed key of cell `(x, y, z)` (each offset by one so the neighbour below cell 0 exists).
fn pack(x: u64, y: u64, z: u64) -> u64 {
    (x << (2 * AXIS_BITS)) | (y << AXIS_BITS) | z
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
    /// A non-positive radius, fewer than three coordinates, more than `u32::MAX` points, a non-finite
    /// coordinate, or a cloud spanning more than 2^21 − 2 radii along an axis.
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
        let lo = points.iter().fold([f64::INFINITY; 3], |lo, p| {
            [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])]
        });
        let hi = points.iter().fold([f64::NEG_INFINITY; 3], |hi, p| {
            [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])]
        });
        if let Some(k) = (0..3).find(|&k| (hi[k] - lo[k]) * inv >= (AXIS_MAX - 1) as f64) {
            return Err(GrowError::BadSetting {
                what: "cloud extent in radii",
                value: (hi[k] - lo[k]) * inv,
                why: "under 2^21 - 3 along each axis",
            });
        }
        let cell_xyz = |p: &[f64; D]| [0, 1, 2].map(|k| ((p[k] - lo[k]) * inv).floor() as u64 + 1);
        // 1. Points sorted by packed cell key (ties by input index, so the order is deterministic).
        let mut keyed: Vec<(u64, u32)> = points
            .par_iter()
            .enumerate()
            .map(|(i, p)| {
                let c = cell_xyz(p);
                (pack(c[0], c[1], c[2]), i as u32)
            })
            .collect();
        keyed.par_sort_unstable();
        let order: Vec<u32> = keyed.iter().map(|&(_, i)| i).collect();
        let mut slot = vec![0u32; points.len()];
        for (k, &i) in order.iter().enumerate() {
            slot[i as usize] = k as u32;
        }
        // 2. Cells: runs of one key.
        let mut keys: Vec<u64> = Vec::new();
        let mut ranges: Vec<(u32, u32)> = Vec::new();
        let mut cell_of = vec![0u32; points.len()];
        for (k, &(key, _)) in keyed.iter().enumerate() {
            if keys.last() != Some(&key) {
                keys.push(key);
                ranges.push((k as u32, k as u32));
            }
            let last = ranges.len() - 1;
            ranges[last].1 = k as u32 + 1;
            cell_of[k] = last as u32;
        }
        drop(keyed);
        let sorted: Vec<[f64; D]> = order.par_iter().map(|&i| points[i as usize]).collect();
        // 3. Each cell's occupied neighbours: per (dx, dy), the cells from z − 1 to z + 1 are one run of
        // the sorted keys, found by one binary search.
        let mask = (1u64 << AXIS_BITS) - 1;
        let lists: Vec<Vec<u32>> = keys
            .par_iter()
            .enumerate()
            .map(|(c, &key)| {
                let (x, y, z) = (key >> (2 * AXIS_BITS), (key >> AXIS_BITS) & mask, key & mask);
                let mut out = Vec::with_capacity(27);
                out.push(c as u32);
                for nx in x - 1..=x + 1 {
                    for ny in y - 1..=y + 1 {
                        let (first, last) = (pack(nx, ny, z - 1), pack(nx, ny, z + 1));
                        let mut at = keys.partition_point(|&k| k < first);
                        while at < keys.len() && keys[at] <= last {
                            if at != c {
                                out.push(at as u32);
                            }
                            at += 1;
                        }
                    }
                }
                out
            })
            .collect();
        let mut adjacent_at = Vec::with_capacity(lists.len() + 1);
        adjacent_at.push(0u32);
        let mut adjacent = Vec::with_capacity(lists.iter().map(Vec::len).sum());
        for l in &lists {
            adjacent.extend_from_slice(l);
            adjacent_at.push(adjacent.len() as u32);
        }
        Ok(Self {
            sorted,
            order,
            slot,
            ranges,
            adjacent,
            adjacent_at,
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

    /// Number of occupied cells.
    #[must_use]
    pub fn cells(&self) -> usize {
        self.ranges.len()
    }

    /// The input index of the point in sorted slot `k`.
    #[must_use]
    pub fn input_index(&self, k: usize) -> usize {
        self.order[k] as usize
    }

    /// The sorted slot of input point `i`.
    #[must_use]
    pub fn slot_of(&self, i: usize) -> usize {
        self.slot[i] as usize
    }

    fn adjacent_cells(&self, c: usize) -> &[u32] {
        &self.adjacent[self.adjacent_at[c] as usize..self.adjacent_at[c + 1] as usize]
    }

    /// Calls `f(l)` for every sorted slot `l` within the radius of the point in slot `k` (itself
    /// included), stopping early when `f` returns `false`.
    pub fn for_each_neighbour_slot(&self, k: usize, mut f: impl FnMut(usize) -> bool) {
        let p = &self.sorted[k];
        for &c in self.adjacent_cells(self.cell_of[k] as usize) {
            let (lo, hi) = self.ranges[c as usize];
            for l in lo as usize..hi as usize {
                if dist2(p, &self.sorted[l]) <= self.radius2 && !f(l) {
                    return;
                }
            }
        }
    }

    /// Calls `f(j)` for every input point `j` within the radius of input point `i` (itself included),
    /// stopping early when `f` returns `false`.
    pub fn for_each_neighbour(&self, i: usize, mut f: impl FnMut(usize) -> bool) {
        self.for_each_neighbour_slot(self.slot[i] as usize, |l| f(self.order[l] as usize));
    }

    /// The number of points within the radius of the point in sorted slot `k` (itself included), counted
    /// up to `cap`.
    #[must_use]
    pub fn count_within_slot(&self, k: usize, cap: usize) -> usize {
        let mut n = 0;
        self.for_each_neighbour_slot(k, |_| {
            n += 1;
            n < cap
        });
        n
    }

    /// The number of points within the radius of input point `i` (itself included), counted up to `cap`.
    #[must_use]
    pub fn count_within(&self, i: usize, cap: usize) -> usize {
        self.count_within_slot(self.slot[i] as usize, cap)
    }

    /// Calls `f(k, l)` (sorted slots, `k` in cell `cell`) once for every pair of distinct points within the
    /// radius whose other point lies in `cell` or a higher-numbered cell — so over all cells, every close
    /// pair once — skipping points `keep(slot)` refuses before measuring. Half the distances of a query
    /// per point.
    pub fn for_each_close_pair(
        &self,
        cell: usize,
        keep: impl Fn(usize) -> bool,
        mut f: impl FnMut(usize, usize),
    ) {
        let (lo, hi) = self.ranges[cell];
        for &d in self.adjacent_cells(cell) {
            if (d as usize) < cell {
                continue;
            }
            let (dlo, dhi) = self.ranges[d as usize];
            for k in lo as usize..hi as usize {
                if !keep(k) {
                    continue;
                }
                let p = &self.sorted[k];
                let start = if d as usize == cell { k + 1 } else { dlo as usize };
                for l in start..dhi as usize {
                    if keep(l) && dist2(p, &self.sorted[l]) <= self.radius2 {
                        f(k, l);
                    }
                }
            }
        }
    }
}

/// The largest of a point set's extents along x, y and z (0 for no points).
pub(crate) fn largest_extent<P: std::ops::Index<usize, Output = f64>>(pts: &[P]) -> f64 {
    (0..3)
        .map(|k| {
            let (lo, hi) = pts
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p[k]), hi.max(p[k]))
                });
            if pts.is_empty() { 0.0 } else { hi - lo }
        })
        .fold(0.0f64, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use truss_core::rng::Rng;

    /// `n` points in a 2 x 2 x 0.5 box with a fourth coordinate in [0, 1).
    fn random_points(seed: u64, n: usize) -> Vec<[f64; 4]> {
        let mut rng = Rng::new(seed, 0);
        (0..n)
            .map(|_| {
                [
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(0.0, 0.5),
                    rng.unit(),
                ]
            })
            .collect()
    }

    #[test]
    fn neighbours_equal_brute_force() {
        let pts = random_points(3, 400);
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
    fn close_pairs_are_every_pair_within_the_radius_once() {
        let pts = random_points(4, 500);
        let r = 0.19;
        let g = Grid::new(&pts, r).unwrap();
        let odd = |i: usize| !i.is_multiple_of(3);
        let mut got = Vec::new();
        for c in 0..g.cells() {
            g.for_each_close_pair(
                c,
                |k| odd(g.input_index(k)),
                |k, l| {
                    let (a, b) = (g.input_index(k), g.input_index(l));
                    got.push((a.min(b), a.max(b)));
                },
            );
        }
        got.sort_unstable();
        let mut want = Vec::new();
        for a in 0..pts.len() {
            for b in a + 1..pts.len() {
                if odd(a) && odd(b) && dist2(&pts[a], &pts[b]) <= r * r {
                    want.push((a, b));
                }
            }
        }
        assert!(want.len() > 100);
        assert_eq!(got, want);
    }

    #[test]
    fn refuses_bad_input() {
        assert!(Grid::new(&[[0.0, f64::NAN, 0.0]], 1.0).is_err());
        assert!(Grid::new(&[[0.0, 0.0, 0.0]], 0.0).is_err());
        assert!(Grid::new(&[[0.0, 0.0, 0.0], [1e9, 0.0, 0.0]], 1.0).is_err());
    }
}
