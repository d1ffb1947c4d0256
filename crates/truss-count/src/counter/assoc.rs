//! Association of a frame's tuples with the truss tracks by IoU (seed 000 §2.3.2): greedy, highest IoU
//! first, or Hungarian (globally optimal), with confirmed tracks matched first where the cascade is on;
//! and the buffers one frame's association (and the fruit tracks' pairing) reuse from frame to frame.

use truss_core::{BBox, hungarian_assign};

use super::TrussCounter;
use crate::config::Assignment;

/// Cost of a pair below the IoU threshold in the Hungarian assignment: larger than any sum of real costs.
const FORBIDDEN: f64 = 1e6;

/// `marks` value of a row or column that [`greedy`] paired.
pub(super) const PAIRED: u32 = u32::MAX;

/// How many `(score, row, column)` candidates want each row, then each column, into `marks`.
fn count_wants(candidates: &[(f32, usize, usize)], rows: usize, cols: usize, marks: &mut Vec<u32>) {
    marks.clear();
    marks.resize(rows + cols, 0);
    for &(_, i, j) in candidates {
        marks[i] += 1;
        marks[rows + j] += 1;
    }
}

/// Highest-score-first one-to-one pairing of `(score, row, column)` candidates among `rows` rows and
/// `cols` columns (equal scores in row, then column order), appended to `out` (in no particular order);
/// `marks` ends [`PAIRED`] for the rows, then the columns, that were paired.
pub(super) fn greedy(
    candidates: &mut Vec<(f32, usize, usize)>,
    rows: usize,
    cols: usize,
    marks: &mut Vec<u32>,
    out: &mut Vec<(usize, usize)>,
) {
    // 1. A candidate whose row and column no other wants is paired whatever the order.
    count_wants(candidates, rows, cols, marks);
    candidates.retain(|&(_, i, j)| {
        let lonely = marks[i] == 1 && marks[rows + j] == 1;
        if lonely {
            out.push((i, j));
            marks[i] = PAIRED;
            marks[rows + j] = PAIRED;
        }
        !lonely
    });
    // 2. The competing ones by score.
    candidates.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    for &(_, i, j) in candidates.iter() {
        if marks[i] != PAIRED && marks[rows + j] != PAIRED {
            marks[i] = PAIRED;
            marks[rows + j] = PAIRED;
            out.push((i, j));
        }
    }
}

/// The IoU of every box of `rows` with every box of `cols`, row-major, into `out`.
fn iou_matrix(rows: &[BBox], cols: &[BBox], out: &mut Vec<f32>) {
    out.clear();
    out.extend(rows.iter().flat_map(|p| cols.iter().map(|b| p.iou(b))));
}

/// Reusable buffers of one frame's association, so that a warm counter allocates little per frame.
#[derive(Debug, Default)]
pub(super) struct Scratch {
    pub(super) live: Vec<usize>,
    pub(super) predicted: Vec<BBox>,
    pub(super) detected: Vec<BBox>,
    pub(super) iou: Vec<f32>,
    pub(super) rows: Vec<usize>,
    pub(super) cols: Vec<usize>,
    pub(super) candidates: Vec<(f32, usize, usize)>,
    pub(super) marks: Vec<u32>,
    pub(super) pairs: Vec<(usize, usize)>,
    /// Fruit observations of the frame as (tuple, fruit) indices.
    pub(super) obs: Vec<(usize, usize)>,
    /// Fruit tracks that can match, their predicted boxes, and those sorted by centre x ([`x_key`]).
    pub(super) fruit_live: Vec<usize>,
    pub(super) fruit_predicted: Vec<BBox>,
    pub(super) by_x: Vec<u64>,
    /// The odometry errors the fruit vote for, and the fruit box centres they vote on
    /// ([`TrussCounter::odometry_error`]).
    pub(super) votes: Vec<f64>,
    pub(super) vote_centres: Vec<(f32, f32)>,
    /// (fruit track, observation) pairs.
    pub(super) fruit_pairs: Vec<(usize, usize)>,
    pub(super) matched: Vec<bool>,
}

impl Scratch {
    /// Pairs `(row, column)` of `self.iou` (`width` columns) among the rows `self.rows` and the columns
    /// `self.cols` whose IoU is above `threshold`, by `method`, appended to `self.pairs`.
    fn assign(&mut self, width: usize, threshold: f32, method: Assignment) {
        let (rows, cols) = (&self.rows, &self.cols);
        let at = |a: usize, b: usize| self.iou[rows[a] * width + cols[b]];
        self.candidates.clear();
        for a in 0..rows.len() {
            for b in 0..cols.len() {
                if at(a, b) > threshold {
                    self.candidates.push((at(a, b), a, b));
                }
            }
        }
        match method {
            Assignment::Greedy => {
                let start = self.pairs.len();
                greedy(
                    &mut self.candidates,
                    rows.len(),
                    cols.len(),
                    &mut self.marks,
                    &mut self.pairs,
                );
                for p in &mut self.pairs[start..] {
                    *p = (rows[p.0], cols[p.1]);
                }
            }
            Assignment::Hungarian => {
                count_wants(&self.candidates, rows.len(), cols.len(), &mut self.marks);
                if self.marks.iter().all(|&m| m <= 1) {
                    // Pairs above the threshold that compete for nothing are the optimal assignment as
                    // they are (in row order, like the solver's).
                    self.pairs
                        .extend(self.candidates.iter().map(|&(_, a, b)| (rows[a], cols[b])));
                    return;
                }
                let cost = |a, b| {
                    let v = at(a, b);
                    if v > threshold {
                        1.0 - f64::from(v)
                    } else {
                        FORBIDDEN
                    }
                };
                for (a, b) in hungarian_assign(rows.len(), cols.len(), cost)
                    .into_iter()
                    .enumerate()
                {
                    if let Some(b) = b
                        && at(a, b) > threshold
                    {
                        self.pairs.push((rows[a], cols[b]));
                    }
                }
            }
        }
    }
}

impl TrussCounter {
    /// Step 6: pairs the predicted tracks `sc.live` with this frame's boxes `sc.detected` by IoU, into
    /// `sc.pairs` as (live index, tuple index). With the cascade, confirmed tracks first, then the
    /// tentative ones with what is left (a new track started by a duplicate box must not take over an
    /// established truss).
    pub(super) fn associate(&self, sc: &mut Scratch) {
        let c = &self.config;
        let (n_live, n_det) = (sc.live.len(), sc.detected.len());
        iou_matrix(&sc.predicted, &sc.detected, &mut sc.iou);
        sc.pairs.clear();
        let stages: &[Option<bool>] = if c.confirmed_first {
            &[Some(true), Some(false)]
        } else {
            &[None]
        };
        for &stage in stages {
            sc.rows.clear();
            let tracks = &self.tracks;
            sc.rows
                .extend((0..n_live).filter(|&i| stage.is_none_or(|s| tracks[sc.live[i]].confirmed(c) == s)));
            sc.cols.clear();
            let pairs = &sc.pairs;
            sc.cols
                .extend((0..n_det).filter(|&j| pairs.iter().all(|p| p.1 != j)));
            sc.assign(n_det, c.iou_threshold, c.assignment);
        }
    }
}
