//! Step 3: aggregation of the window costs along 8, 5, 4 or 3 paths,
//! `L(p,d) = C(p,d) + min(L(p−r,d), L(p−r,d±1)+p1, min L(p−r)+p2) − min L(p−r)`, in a downward and an upward
//! sweep (the upward one is the downward one on the image turned by 180 degrees).

use super::simd::dispatch_avx2;
use super::streams::CostRows;
use super::{SgmMode, SgmParams};

/// The paths of one sweep: always a prefix of horizontal, vertical, the two diagonals (the order of
/// [`step_paths`]' lanes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Paths {
    /// Along the row only.
    Horizontal,
    /// Along the row and the column.
    HorizontalVertical,
    /// Row, column and both diagonals.
    All,
}

/// Paths of the downward and of the upward sweep of a mode.
pub(super) fn sweeps(mode: SgmMode) -> (Paths, Paths) {
    match mode {
        SgmMode::Hh => (Paths::All, Paths::All),
        SgmMode::Sgbm => (Paths::All, Paths::Horizontal),
        SgmMode::Hh4 => (Paths::HorizontalVertical, Paths::HorizontalVertical),
        SgmMode::ThreeWay => (Paths::HorizontalVertical, Paths::Horizontal),
    }
}

/// One aggregation step along the first `N` paths of a pixel (of horizontal, vertical, the two diagonals) in
/// one pass over the disparities, fused with their sum: `out[k][1..=nd]` from the previous pixel's padded
/// costs `prev[k]` (`prev[k][0]` and `prev[k][nd+1]` are `i16::MAX` sentinels; signed 16-bit lanes have SIMD
/// min on every x86-64) and their minimum `prev_min[k]`, with
/// `L(p,d) = C(p,d) + min(L(p−r,d), L(p−r,d±1)+p1, min L(p−r)+p2) − min L(p−r)`. The sum `s` is set, or
/// added to when `accumulate` (saturating; the order of saturating adds of non-negative costs does not
/// matter). A path start passes the zero row (minimum 0), for which the recurrence gives `L = C`. Returns
/// the new minima (entries `N..` are `i16::MAX`).
#[inline(always)]
fn step_paths<const N: usize>(
    c: &[i16],
    prev: [&[i16]; 4],
    prev_min: [i16; 4],
    (p1, p2): (i16, i16),
    out: [&mut [i16]; 4],
    s: &mut [u16],
    accumulate: bool,
) -> [i16; 4] {
    let nd = c.len();
    // Every slice cut to exactly `nd` lanes, so the loop below has no bounds checks and vectorises.
    let (c, s) = (&c[..nd], &mut s[..nd]);
    let jump = prev_min.map(|m| m.saturating_add(p2));
    let same = prev.map(|q| &q[1..=nd]);
    let lower = prev.map(|q| &q[..nd]);
    let upper = prev.map(|q| &q[2..nd + 2]);
    let out = out.map(|o| &mut o[1..=nd]);
    let mut mins = [i16::MAX; 4];
    for d in 0..nd {
        let cd = c[d];
        let mut t = if accumulate { s[d] } else { 0 };
        for k in 0..N {
            let v = cd.saturating_add(
                same[k][d]
                    .min(lower[k][d].min(upper[k][d]).saturating_add(p1))
                    .min(jump[k])
                    - prev_min[k],
            );
            out[k][d] = v;
            mins[k] = mins[k].min(v);
            let v = v as u16;
            t = t.saturating_add(v);
        }
        s[d] = t;
    }
    mins
}

dispatch_avx2! {
    /// Aggregates the paths of one sweep and returns their sum per pixel and disparity. The upward sweep is
    /// the downward one on the image turned by 180 degrees (indices mirrored).
    fn sweep => sweep_avx2 => sweep_impl(
        cost: impl CostRows,
        size: (usize, usize),
        params: &SgmParams,
        paths: Paths,
        upward: bool,
        on_row: impl FnMut(usize, &[i16], &mut [u16]),
    )
}

#[inline(always)]
fn sweep_impl(
    cost: impl CostRows,
    size: (usize, usize),
    params: &SgmParams,
    paths: Paths,
    upward: bool,
    on_row: impl FnMut(usize, &[i16], &mut [u16]),
) {
    match paths {
        Paths::Horizontal => sweep_paths::<1>(cost, size, params, upward, on_row),
        Paths::HorizontalVertical => sweep_paths::<2>(cost, size, params, upward, on_row),
        Paths::All => sweep_paths::<4>(cost, size, params, upward, on_row),
    }
}

/// [`sweep_impl`] for the first `N` paths of horizontal, vertical and the two diagonals (the buffers of the
/// unused paths are passed along but not touched).
#[inline(always)]
fn sweep_paths<const N: usize>(
    mut cost: impl CostRows,
    (w, h): (usize, usize),
    params: &SgmParams,
    upward: bool,
    mut on_row: impl FnMut(usize, &[i16], &mut [u16]),
) {
    let nd = params.num_disparities;
    let np = nd + 2;
    // The sums of one row, handed to `on_row` when the row is done; every entry is overwritten per row.
    let mut sum = vec![0u16; w * nd];
    let penalties = penalties(params);
    let padded = || vec![i16::MAX; w * np];
    // Previous and current rows of the vertical and the two diagonal paths, and the horizontal running one.
    let (mut prev_v, mut cur_v) = (padded(), padded());
    let (mut prev_a, mut cur_a) = (padded(), padded());
    let (mut prev_b, mut cur_b) = (padded(), padded());
    let (mut min_v, mut min_a, mut min_b) = (vec![0i16; w], vec![0i16; w], vec![0i16; w]);
    let (mut nmin_v, mut nmin_a, mut nmin_b) = (vec![0i16; w], vec![0i16; w], vec![0i16; w]);
    let mut lr = vec![i16::MAX; np];
    let mut lr_next = vec![i16::MAX; np];
    // The previous costs of a path's first pixel: zero (minimum 0) between the MAX sentinels gives L = C.
    let zero = zero_row(np);
    for yy in 0..h {
        let y = if upward { h - 1 - yy } else { yy };
        let mut lr_min = 0i16;
        let cost_row = cost.row(y);
        for xx in 0..w {
            let x = if upward { w - 1 - xx } else { xx };
            let c = &cost_row[x * nd..][..nd];
            let s = &mut sum[x * nd..(x + 1) * nd];
            let prev = [
                if xx > 0 { &lr[..] } else { &zero[..] },
                if yy > 0 {
                    &prev_v[xx * np..][..np]
                } else {
                    &zero[..]
                },
                if yy > 0 && xx > 0 {
                    &prev_a[(xx - 1) * np..][..np]
                } else {
                    &zero[..]
                },
                if yy > 0 && xx + 1 < w {
                    &prev_b[(xx + 1) * np..][..np]
                } else {
                    &zero[..]
                },
            ];
            let mins = [
                if xx > 0 { lr_min } else { 0 },
                if yy > 0 { min_v[xx] } else { 0 },
                if yy > 0 && xx > 0 { min_a[xx - 1] } else { 0 },
                if yy > 0 && xx + 1 < w { min_b[xx + 1] } else { 0 },
            ];
            let out = [
                &mut lr_next[..],
                &mut cur_v[xx * np..][..np],
                &mut cur_a[xx * np..][..np],
                &mut cur_b[xx * np..][..np],
            ];
            let [mh, mv, ma, mb] = step_paths::<N>(c, prev, mins, penalties, out, s, false);
            lr_min = mh;
            nmin_v[xx] = mv;
            nmin_a[xx] = ma;
            nmin_b[xx] = mb;
            std::mem::swap(&mut lr, &mut lr_next);
        }
        on_row(y, cost_row, &mut sum);
        std::mem::swap(&mut prev_v, &mut cur_v);
        std::mem::swap(&mut prev_a, &mut cur_a);
        std::mem::swap(&mut prev_b, &mut cur_b);
        std::mem::swap(&mut min_v, &mut nmin_v);
        std::mem::swap(&mut min_a, &mut nmin_a);
        std::mem::swap(&mut min_b, &mut nmin_b);
    }
}

/// `p1` and `p2` as signed 16-bit (validated: `p2` plus the largest window cost fits, so `p1 < p2` does too).
fn penalties(params: &SgmParams) -> (i16, i16) {
    (
        i16::try_from(params.p1).unwrap_or(i16::MAX),
        i16::try_from(params.p2).unwrap_or(i16::MAX),
    )
}

/// The previous costs of a path's first pixel: zeros (minimum 0) between `i16::MAX` sentinels, for which the
/// recurrence gives `L = C`.
fn zero_row(np: usize) -> Vec<i16> {
    let mut zero = vec![0i16; np];
    zero[0] = i16::MAX;
    zero[np - 1] = i16::MAX;
    zero
}

dispatch_avx2! {
    /// Adds the horizontal path of one row (right to left when `reverse`) into the row's sums.
    fn add_row_path => add_row_path_avx2 => add_row_path_impl(
        cost_row: &[i16],
        w: usize,
        params: &SgmParams,
        reverse: bool,
        sums: &mut [u16],
    )
}

#[inline(always)]
fn add_row_path_impl(cost_row: &[i16], w: usize, params: &SgmParams, reverse: bool, sums: &mut [u16]) {
    let nd = params.num_disparities;
    let np = nd + 2;
    let penalties = penalties(params);
    let (mut lr, mut next) = (vec![i16::MAX; np], vec![i16::MAX; np]);
    let zero = zero_row(np);
    // Lanes 1.. of `step_paths` are unused here: these rows stand in for them.
    let mut unused = [vec![i16::MAX; np], vec![i16::MAX; np], vec![i16::MAX; np]];
    let mut lr_min = 0i16;
    for xx in 0..w {
        let x = if reverse { w - 1 - xx } else { xx };
        let [u1, u2, u3] = &mut unused;
        let prev = [if xx > 0 { &lr[..] } else { &zero[..] }, &zero, &zero, &zero];
        let mins = [if xx > 0 { lr_min } else { 0 }, 0, 0, 0];
        let out = [&mut next[..], &mut u1[..], &mut u2[..], &mut u3[..]];
        [lr_min, ..] = step_paths::<1>(
            &cost_row[x * nd..][..nd],
            prev,
            mins,
            penalties,
            out,
            &mut sums[x * nd..][..nd],
            true,
        );
        std::mem::swap(&mut lr, &mut next);
    }
}
