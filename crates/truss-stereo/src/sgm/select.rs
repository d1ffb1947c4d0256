//! Step 4: winner-take-all with the uniqueness ratio, parabola sub-pixel fit and the left–right check, one
//! row at a time.

use super::simd::dispatch_avx2;
use super::{DISP_SCALE, SgmParams};

/// Lanes compared at once when locating the minimum cost.
const ARGMIN_BLOCK: usize = 16;

/// Disparity index `d < num_disparities` (validated to fit 11 bits) as a 16-bit lane.
#[inline(always)]
fn lane_index(d: usize) -> u16 {
    u16::try_from(d).unwrap_or(u16::MAX)
}

dispatch_avx2! {
    /// Step 4 for one row: best disparity with uniqueness and sub-pixel fit, then the left–right check.
    fn select_row => select_row_avx2 => select_row_impl(
        s_down: &[u16],
        s_up: Option<&[u16]>,
        w: usize,
        params: &SgmParams,
        invalid: i16,
        row: &mut [i16],
    )
}

#[inline(always)]
fn select_row_impl(
    s_down: &[u16],
    s_up: Option<&[u16]>,
    w: usize,
    params: &SgmParams,
    invalid: i16,
    row: &mut [i16],
) {
    let nd = params.num_disparities;
    let min_d = params.min_disparity;
    // Right-image disparity (integer) and its cost, from the best left match landing on each right pixel.
    let mut disp2 = vec![i32::MIN; w];
    let mut cost2 = vec![u16::MAX; w];
    // Sums of all paths, saturating in 16 bits (SIMD on every x86-64; the minimum is far below saturation).
    let mut total_buf = vec![0u16; nd];
    // The disparity indices as 16-bit lanes (nd < 2^11 by validation).
    let lanes: Vec<u16> = (0..nd).map(lane_index).collect();
    let lanes = &lanes[..nd];
    for x in 0..w {
        let down = &s_down[x * nd..][..nd];
        let total: &[u16] = match s_up {
            Some(up) => {
                for ((t, &a), &b) in total_buf.iter_mut().zip(down).zip(&up[x * nd..][..nd]) {
                    *t = a.saturating_add(b);
                }
                &total_buf
            }
            None => down,
        };
        // Minimum first (a vectorised fold), then its first position: the first block of lanes holding it
        // (vectorised compares), then the lane.
        let total = &total[..nd];
        let best_cost = total.iter().copied().fold(u16::MAX, u16::min);
        let block = total
            .chunks(ARGMIN_BLOCK)
            .position(|b| b.iter().fold(false, |hit, &v| hit | (v == best_cost)))
            .unwrap_or(0);
        let best = block * ARGMIN_BLOCK
            + total[block * ARGMIN_BLOCK..]
                .iter()
                .position(|&v| v == best_cost)
                .unwrap_or(0);
        let best16 = lane_index(best);
        // The match must land inside the right image.
        let d_abs = i64::try_from(best).unwrap_or(0) + i64::from(min_d);
        let xr = i64::try_from(x).unwrap_or(0) - d_abs;
        if xr < 0 || xr >= i64::try_from(w).unwrap_or(0) {
            continue;
        }
        let xr = usize::try_from(xr).unwrap_or(0);
        if best_cost < cost2[xr] {
            cost2[xr] = best_cost;
            disp2[xr] = i32::try_from(d_abs).unwrap_or(i32::MIN);
        }
        // Uniqueness: every disparity but the best and its neighbours must cost more by the ratio.
        if params.uniqueness_ratio > 0 {
            // The smallest cost at d < best − 1 or d > best + 1, in one masked vectorised pass.
            let (lo, hi) = (best16.saturating_sub(1), best16 + 1);
            let runner_up = lanes
                .iter()
                .zip(total)
                .map(|(&d, &v)| if d < lo || d > hi { v } else { u16::MAX })
                .fold(u16::MAX, u16::min);
            let keep = u64::from(100 - params.uniqueness_ratio.min(100));
            if u64::from(runner_up) * keep < u64::from(best_cost) * 100 {
                continue;
            }
        }
        // Parabola through the best cost and its neighbours, in OpenCV's fixed point.
        let mut d16 = i32::try_from(best).unwrap_or(0) * DISP_SCALE;
        if best > 0 && best + 1 < nd {
            let (l, c, r) = (
                i64::from(total[best - 1]),
                i64::from(best_cost),
                i64::from(total[best + 1]),
            );
            let denom2 = (l + r - 2 * c).max(1);
            let frac = ((l - r) * i64::from(DISP_SCALE) + denom2) / (denom2 * 2);
            d16 += i32::try_from(frac).unwrap_or(0);
        }
        row[x] = i16::try_from(d16 + min_d * DISP_SCALE).unwrap_or(invalid);
    }
    // Left–right check (as StereoSGBM: fail only if both neighbouring integer disparities disagree).
    if params.disp12_max_diff >= 0 {
        for (x, out) in row.iter_mut().enumerate() {
            let v = *out;
            if v == invalid {
                continue;
            }
            let d1 = i32::from(v);
            let (lo, hi) = (
                d1.div_euclid(DISP_SCALE),
                (d1 + DISP_SCALE - 1).div_euclid(DISP_SCALE),
            );
            let bad = |d: i32| {
                let xr = i64::try_from(x).unwrap_or(0) - i64::from(d);
                usize::try_from(xr)
                    .ok()
                    .filter(|&xr| xr < w)
                    .is_some_and(|xr| disp2[xr] != i32::MIN && (disp2[xr] - d).abs() > params.disp12_max_diff)
            };
            if bad(lo) && bad(hi) {
                *out = invalid;
            }
        }
    }
}
