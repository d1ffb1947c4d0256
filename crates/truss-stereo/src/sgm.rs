//! Semi-global matching (Hirschmüller 2008) on a rectified pair, with OpenCV StereoSGBM's parameters.
//!
//! The pipeline, per call of [`compute_disparity`]:
//! 1. prefilter both images with a horizontal Sobel clipped to `±pre_filter_cap` (as StereoSGBM);
//! 2. pixel cost: Birchfield–Tomasi dissimilarity on the prefiltered images plus a quarter of it on the raw
//!    intensities, summed over a `block_size²` window (16-bit);
//! 3. aggregation along 8, 5, 4 or 3 paths with penalties `p1` (one-level change) and `p2` (larger jumps):
//!    `L(p,d) = C(p,d) + min(L(p−r,d), L(p−r,d±1)+p1, min L(p−r)+p2) − min L(p−r)`; the paths that run down
//!    the image and those that run up are two independent sweeps (rayon);
//! 4. winner-take-all with the uniqueness ratio, parabola sub-pixel fit, left–right check against the
//!    right-image disparities taken from the same aggregated costs (`disp12_max_diff`), and the speckle filter.
//!
//! Output: fixed-point disparity × [`DISP_SCALE`] as OpenCV's `CV_16S` map; left-referenced,
//! `x_right = x_left − d`.

use rayon::prelude::*;

use crate::{GrayImage, StereoError};

/// Fixed-point scale of disparities (OpenCV's `StereoMatcher::DISP_SCALE`: 4 fractional bits).
pub const DISP_SCALE: i32 = 16;

/// Which aggregation paths are used (OpenCV's `StereoSGBM` modes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SgmMode {
    /// Five paths in one downward sweep plus right-to-left (OpenCV's default `MODE_SGBM`).
    Sgbm,
    /// All eight paths (OpenCV's `MODE_HH`, Hirschmüller's full method).
    #[default]
    Hh,
    /// Four paths: left, right, up, down (OpenCV's `MODE_HH4`).
    Hh4,
    /// Three paths: left-to-right, right-to-left and top-to-bottom (the fastest; OpenCV's `MODE_SGBM_3WAY`
    /// also trades paths for speed).
    ThreeWay,
}

impl SgmMode {
    /// Parses `sgbm`, `hh`, `hh4` or `3way`.
    ///
    /// # Errors
    /// [`StereoError::InvalidParameter`] for any other name.
    pub fn from_name(name: &str) -> Result<Self, StereoError> {
        match name {
            "sgbm" => Ok(Self::Sgbm),
            "hh" => Ok(Self::Hh),
            "hh4" => Ok(Self::Hh4),
            "3way" => Ok(Self::ThreeWay),
            _ => Err(StereoError::InvalidParameter {
                name: "mode",
                value: name.to_string(),
                reason: "expected sgbm, hh, hh4 or 3way",
            }),
        }
    }

    /// Paths of the downward and of the upward sweep.
    fn sweeps(self) -> (Paths, Paths) {
        let all = Paths {
            horizontal: true,
            vertical: true,
            diagonals: true,
        };
        let hv = Paths {
            diagonals: false,
            ..all
        };
        let h = Paths {
            vertical: false,
            ..hv
        };
        match self {
            Self::Hh => (all, all),
            Self::Sgbm => (all, h),
            Self::Hh4 => (hv, hv),
            Self::ThreeWay => (hv, h),
        }
    }
}

/// Semi-global matching settings, named and scaled as OpenCV's `StereoSGBM` so settings carry across.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SgmParams {
    /// Smallest disparity searched, pixels.
    pub min_disparity: i32,
    /// Number of disparities searched (`min_disparity .. min_disparity + num_disparities`).
    pub num_disparities: usize,
    /// Side of the matching window, odd.
    pub block_size: usize,
    /// Penalty for a disparity change of one level between neighbours (OpenCV's rule: 8·cn·block_size²).
    pub p1: u16,
    /// Penalty for larger changes, > `p1` (OpenCV's rule: 32·cn·block_size²).
    pub p2: u16,
    /// Largest left–right disagreement kept, pixels; negative disables the check.
    pub disp12_max_diff: i32,
    /// Clip of the prefiltered Sobel image (OpenCV sample: 63).
    pub pre_filter_cap: u8,
    /// Percent by which the best cost must beat every other (except its neighbours); 0 disables.
    pub uniqueness_ratio: u32,
    /// Connected regions of at most this many pixels are removed as speckles; 0 disables.
    pub speckle_window_size: usize,
    /// Largest disparity step inside one region, pixels.
    pub speckle_range: i32,
    /// Aggregation paths.
    pub mode: SgmMode,
}

impl Default for SgmParams {
    /// The settings of `tools/golden/stereo_golden.py` and `truss bench stereo`: OpenCV's stereo_match
    /// sample for a gray 5x5 window, 64 disparities.
    fn default() -> Self {
        /// Block size of the sample settings.
        const BLOCK: usize = 5;
        /// OpenCV's penalty rule, per channel and window pixel.
        const P1_PER_PIXEL: u16 = 8;
        /// OpenCV's penalty rule, per channel and window pixel.
        const P2_PER_PIXEL: u16 = 32;
        #[allow(clippy::cast_possible_truncation)]
        let area = (BLOCK * BLOCK) as u16;
        Self {
            min_disparity: 0,
            num_disparities: 64,
            block_size: BLOCK,
            p1: P1_PER_PIXEL * area,
            p2: P2_PER_PIXEL * area,
            disp12_max_diff: 1,
            pre_filter_cap: 63,
            uniqueness_ratio: 10,
            speckle_window_size: 100,
            speckle_range: 2,
            mode: SgmMode::Hh,
        }
    }
}

/// A disparity map in OpenCV's fixed point (disparity × [`DISP_SCALE`]), invalid pixels at
/// `(min_disparity − 1) × DISP_SCALE`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Disparity {
    width: u32,
    height: u32,
    invalid: i16,
    data: Vec<i16>,
}

impl Disparity {
    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The fixed-point values, row-major.
    #[must_use]
    pub fn as_raw(&self) -> &[i16] {
        &self.data
    }

    /// The value marking invalid pixels.
    #[must_use]
    pub fn invalid_value(&self) -> i16 {
        self.invalid
    }

    /// Disparity in pixels at `(x, y)`, or `None` outside the image or where matching failed.
    #[must_use]
    pub fn get(&self, x: u32, y: u32) -> Option<f32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let v = self.data[y as usize * self.width as usize + x as usize];
        #[allow(clippy::cast_precision_loss)]
        (v != self.invalid).then(|| f32::from(v) / DISP_SCALE as f32)
    }

    /// The map as `disparity.png` stores it: 16-bit disparity × 16, 0 = invalid (and negative disparities).
    #[must_use]
    pub fn to_png_u16(&self) -> Vec<u16> {
        self.data
            .iter()
            .map(|&v| {
                if v == self.invalid {
                    0
                } else {
                    u16::try_from(v).unwrap_or(0)
                }
            })
            .collect()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Paths {
    horizontal: bool,
    vertical: bool,
    diagonals: bool,
}

/// Largest per-pixel cost: BT on the prefiltered image (≤ 2·cap) plus a quarter of BT on intensities.
fn max_pixel_cost(cap: u8) -> u32 {
    2 * u32::from(cap) + (u32::from(u8::MAX) >> RAW_COST_SHIFT)
}

/// The raw-intensity BT term is scaled down by this shift (a quarter), so texture dominates.
const RAW_COST_SHIFT: u32 = 2;

/// Computes the left-referenced disparity of a rectified pair.
///
/// # Errors
/// [`StereoError::SizeMismatch`] for images of different sizes, [`StereoError::InvalidParameter`] for an
/// even or zero block size, no disparities, `p2 <= p1`, or a window so large that 16-bit costs would overflow.
pub fn compute_disparity(
    left: &GrayImage,
    right: &GrayImage,
    params: &SgmParams,
) -> Result<Disparity, StereoError> {
    validate(left, right, params)?;
    let (w, h) = (left.width() as usize, left.height() as usize);
    let nd = params.num_disparities;
    // 1-2. Matching cost volume C[y][x][d].
    let cost = cost_volume(left, right, params);
    // 3. Aggregation: the downward and upward sweeps run in parallel into their own sums.
    let (down, up) = params.mode.sweeps();
    let (s_down, s_up) = rayon::join(
        || sweep(&cost, w, h, nd, params, down, false),
        || sweep(&cost, w, h, nd, params, up, true),
    );
    drop(cost);
    // 4. Winner-take-all, uniqueness, sub-pixel, left-right check per row; then speckles.
    let invalid = i16::try_from((params.min_disparity - 1) * DISP_SCALE).unwrap_or(i16::MIN);
    let mut data = vec![invalid; w * h];
    data.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        select_row(
            &s_down[y * w * nd..(y + 1) * w * nd],
            &s_up[y * w * nd..(y + 1) * w * nd],
            w,
            params,
            invalid,
            row,
        );
    });
    let mut disp = Disparity {
        width: left.width(),
        height: left.height(),
        invalid,
        data,
    };
    if params.speckle_window_size > 0 {
        filter_speckles(
            &mut disp,
            params.speckle_window_size,
            params.speckle_range * DISP_SCALE,
        );
    }
    Ok(disp)
}

fn validate(left: &GrayImage, right: &GrayImage, params: &SgmParams) -> Result<(), StereoError> {
    if left.width() != right.width() || left.height() != right.height() {
        return Err(StereoError::SizeMismatch {
            left_width: left.width(),
            left_height: left.height(),
            right_width: right.width(),
            right_height: right.height(),
        });
    }
    let bad = |name: &'static str, value: String, reason: &'static str| {
        Err(StereoError::InvalidParameter { name, value, reason })
    };
    if params.block_size == 0 || params.block_size.is_multiple_of(2) {
        return bad(
            "block_size",
            params.block_size.to_string(),
            "must be odd and >= 1",
        );
    }
    if params.num_disparities == 0 || params.num_disparities > i16::MAX as usize / 16 {
        return bad(
            "num_disparities",
            params.num_disparities.to_string(),
            "must be in 1..=2047",
        );
    }
    if params.p2 <= params.p1 {
        return bad("p2", params.p2.to_string(), "must be larger than p1");
    }
    if params.pre_filter_cap == 0 {
        return bad("pre_filter_cap", "0".to_string(), "must be >= 1");
    }
    let area = u64::try_from(params.block_size * params.block_size).unwrap_or(u64::MAX);
    let worst = area.saturating_mul(u64::from(max_pixel_cost(params.pre_filter_cap))) + u64::from(params.p2);
    if worst > u64::from(u16::MAX) {
        return bad(
            "block_size",
            params.block_size.to_string(),
            "window cost plus p2 overflows 16 bits; use a smaller block or pre_filter_cap",
        );
    }
    if left.width() == 0 || left.height() == 0 {
        return bad("image", "0 pixels".to_string(), "images must not be empty");
    }
    Ok(())
}

/// Horizontal Sobel clipped to `±cap`, shifted to `0..=2·cap` (replicated borders).
fn prefilter(img: &GrayImage, cap: u8) -> Vec<u8> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let src = img.as_bytes();
    let cap = i32::from(cap);
    let mut out = vec![0u8; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let up = &src[y.saturating_sub(1) * w..][..w];
        let mid = &src[y * w..][..w];
        let down = &src[(y + 1).min(h - 1) * w..][..w];
        for (x, o) in row.iter_mut().enumerate() {
            let (xl, xr) = (x.saturating_sub(1), (x + 1).min(w - 1));
            let g = |r: &[u8]| i32::from(r[xr]) - i32::from(r[xl]);
            let s = g(up) + 2 * g(mid) + g(down);
            *o = u8::try_from(s.clamp(-cap, cap) + cap).unwrap_or(u8::MAX);
        }
    });
    out
}

/// Birchfield–Tomasi interval of each pixel of a row: min and max of the pixel and its half-way neighbours.
fn bt_interval(row: &[u8]) -> (Vec<u8>, Vec<u8>) {
    let w = row.len();
    let mut lo = vec![0u8; w];
    let mut hi = vec![0u8; w];
    for x in 0..w {
        let v = u16::from(row[x]);
        let l = (v + u16::from(row[x.saturating_sub(1)])) / 2;
        let r = (v + u16::from(row[(x + 1).min(w - 1)])) / 2;
        lo[x] = u8::try_from(v.min(l).min(r)).unwrap_or(u8::MAX);
        hi[x] = u8::try_from(v.max(l).max(r)).unwrap_or(0);
    }
    (lo, hi)
}

/// BT dissimilarity of left pixel value `a` (interval `alo..=ahi`) and right pixel `b` (`blo..=bhi`).
#[inline]
fn bt(a: u8, alo: u8, ahi: u8, b: u8, blo: u8, bhi: u8) -> u16 {
    let c0 = a.saturating_sub(bhi).max(blo.saturating_sub(a));
    let c1 = b.saturating_sub(ahi).max(alo.saturating_sub(b));
    u16::from(c0.min(c1))
}

/// Cost volume `C[y][x][d]`, the window sum of the per-pixel BT costs.
fn cost_volume(left: &GrayImage, right: &GrayImage, params: &SgmParams) -> Vec<u16> {
    let (w, h) = (left.width() as usize, left.height() as usize);
    let nd = params.num_disparities;
    let r = params.block_size / 2;
    let (fl, fr) = (
        prefilter(left, params.pre_filter_cap),
        prefilter(right, params.pre_filter_cap),
    );
    // 1. Per row: pixel costs, summed horizontally over the window.
    let mut hsum = vec![0u16; w * h * nd];
    hsum.par_chunks_mut(w * nd).enumerate().for_each(|(y, out)| {
        let rows = [
            (&fl[y * w..][..w], &fr[y * w..][..w], 0u32),
            (
                &left.as_bytes()[y * w..][..w],
                &right.as_bytes()[y * w..][..w],
                RAW_COST_SHIFT,
            ),
        ];
        let mut pix = vec![0u16; w * nd];
        for (a, b, shift) in rows {
            let (alo, ahi) = bt_interval(a);
            let (blo, bhi) = bt_interval(b);
            for x in 0..w {
                let cell = &mut pix[x * nd..][..nd];
                for (k, c) in cell.iter_mut().enumerate() {
                    // Right pixel x - d, replicated at the left border.
                    let d = i64::try_from(k).unwrap_or(0) + i64::from(params.min_disparity);
                    let xr = usize::try_from(
                        (i64::try_from(x).unwrap_or(0) - d).clamp(0, i64::try_from(w - 1).unwrap_or(0)),
                    )
                    .unwrap_or(0);
                    *c += bt(a[x], alo[x], ahi[x], b[xr], blo[xr], bhi[xr]) >> shift;
                }
            }
        }
        // Running horizontal window sum (replicated borders).
        let mut acc = vec![0u16; nd];
        for dx in 0..=2 * r {
            let xx = dx.saturating_sub(r).min(w - 1);
            for (a, p) in acc.iter_mut().zip(&pix[xx * nd..][..nd]) {
                *a += p;
            }
        }
        for x in 0..w {
            out[x * nd..][..nd].copy_from_slice(&acc);
            let add = (x + r + 1).min(w - 1);
            let sub = x.saturating_sub(r);
            for k in 0..nd {
                acc[k] = acc[k] - pix[sub * nd + k] + pix[add * nd + k];
            }
        }
    });
    if r == 0 {
        return hsum;
    }
    // 2. Vertical window sum, rows in parallel.
    let mut cost = vec![0u16; w * h * nd];
    cost.par_chunks_mut(w * nd).enumerate().for_each(|(y, out)| {
        for dy in 0..=2 * r {
            let yy = (y + dy).saturating_sub(r).min(h - 1);
            for (o, s) in out.iter_mut().zip(&hsum[yy * w * nd..][..w * nd]) {
                *o += s;
            }
        }
    });
    cost
}

/// One aggregation step along a path: `out[1..=nd]` from the previous pixel's padded costs `prev`
/// (`prev[0]` and `prev[nd+1]` are `u16::MAX` sentinels) and its minimum; returns the new minimum.
#[inline]
fn step(c: &[u16], prev: &[u16], prev_min: u16, p1: u16, p2: u16, out: &mut [u16]) -> u16 {
    let nd = c.len();
    let jump = prev_min.saturating_add(p2);
    let (same, lower, upper) = (&prev[1..=nd], &prev[..nd], &prev[2..nd + 2]);
    let dst = &mut out[1..=nd];
    for d in 0..nd {
        let near = lower[d].min(upper[d]).saturating_add(p1);
        let best = same[d].min(near).min(jump);
        dst[d] = c[d].saturating_add(best - prev_min);
    }
    dst.iter().copied().fold(u16::MAX, u16::min)
}

/// Starts a path: the padded costs are the matching costs.
#[inline]
fn start(c: &[u16], out: &mut [u16]) -> u16 {
    out[1..=c.len()].copy_from_slice(c);
    c.iter().copied().fold(u16::MAX, u16::min)
}

/// Aggregates the paths of one sweep and returns their sum per pixel and disparity. The upward sweep is the
/// downward one on the image turned by 180 degrees (indices mirrored).
fn sweep(
    cost: &[u16],
    w: usize,
    h: usize,
    nd: usize,
    params: &SgmParams,
    paths: Paths,
    upward: bool,
) -> Vec<u16> {
    let np = nd + 2;
    let mut sum = vec![0u16; w * h * nd];
    let (p1, p2) = (params.p1, params.p2);
    let padded = || vec![u16::MAX; w * np];
    // Previous and current rows of the vertical and the two diagonal paths, and the horizontal running one.
    let (mut prev_v, mut cur_v) = (padded(), padded());
    let (mut prev_a, mut cur_a) = (padded(), padded());
    let (mut prev_b, mut cur_b) = (padded(), padded());
    let (mut min_v, mut min_a, mut min_b) = (vec![0u16; w], vec![0u16; w], vec![0u16; w]);
    let (mut nmin_v, mut nmin_a, mut nmin_b) = (vec![0u16; w], vec![0u16; w], vec![0u16; w]);
    let mut lr = vec![u16::MAX; np];
    let mut lr_next = vec![u16::MAX; np];
    let any = paths.horizontal || paths.vertical || paths.diagonals;
    if !any {
        return sum;
    }
    for yy in 0..h {
        let y = if upward { h - 1 - yy } else { yy };
        let mut lr_min = 0u16;
        for xx in 0..w {
            let x = if upward { w - 1 - xx } else { xx };
            let at = (y * w + x) * nd;
            let c = &cost[at..at + nd];
            let s = &mut sum[at..at + nd];
            // 1. Horizontal: from the previous pixel in the row.
            if paths.horizontal {
                lr_min = if xx == 0 {
                    start(c, &mut lr_next)
                } else {
                    step(c, &lr, lr_min, p1, p2, &mut lr_next)
                };
                std::mem::swap(&mut lr, &mut lr_next);
                add(s, &lr[1..=nd]);
            }
            // 2. Vertical: from the same column of the previous row.
            if paths.vertical {
                let out = &mut cur_v[xx * np..][..np];
                nmin_v[xx] = if yy == 0 {
                    start(c, out)
                } else {
                    step(c, &prev_v[xx * np..][..np], min_v[xx], p1, p2, out)
                };
                add(s, &out[1..=nd]);
            }
            // 3. Diagonals: from the previous row, one column back and one column ahead.
            if paths.diagonals {
                let out = &mut cur_a[xx * np..][..np];
                nmin_a[xx] = if yy == 0 || xx == 0 {
                    start(c, out)
                } else {
                    step(c, &prev_a[(xx - 1) * np..][..np], min_a[xx - 1], p1, p2, out)
                };
                add(s, &out[1..=nd]);
                let out = &mut cur_b[xx * np..][..np];
                nmin_b[xx] = if yy == 0 || xx + 1 == w {
                    start(c, out)
                } else {
                    step(c, &prev_b[(xx + 1) * np..][..np], min_b[xx + 1], p1, p2, out)
                };
                add(s, &out[1..=nd]);
            }
        }
        std::mem::swap(&mut prev_v, &mut cur_v);
        std::mem::swap(&mut prev_a, &mut cur_a);
        std::mem::swap(&mut prev_b, &mut cur_b);
        std::mem::swap(&mut min_v, &mut nmin_v);
        std::mem::swap(&mut min_a, &mut nmin_a);
        std::mem::swap(&mut min_b, &mut nmin_b);
    }
    sum
}

#[inline]
fn add(s: &mut [u16], l: &[u16]) {
    for (a, b) in s.iter_mut().zip(l) {
        *a = a.saturating_add(*b);
    }
}

/// Step 4 for one row: best disparity with uniqueness and sub-pixel fit, then the left–right check.
fn select_row(s_down: &[u16], s_up: &[u16], w: usize, params: &SgmParams, invalid: i16, row: &mut [i16]) {
    let nd = params.num_disparities;
    let min_d = params.min_disparity;
    // Right-image disparity (integer) and its cost, from the best left match landing on each right pixel.
    let mut disp2 = vec![i32::MIN; w];
    let mut cost2 = vec![u32::MAX; w];
    let mut total = vec![0u32; nd];
    for x in 0..w {
        for (d, t) in total.iter_mut().enumerate() {
            *t = u32::from(s_down[x * nd + d]) + u32::from(s_up[x * nd + d]);
        }
        let (best, &best_cost) = total
            .iter()
            .enumerate()
            .min_by_key(|&(_, &v)| v)
            .unwrap_or((0, &0));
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
        let unique = params.uniqueness_ratio == 0
            || total.iter().enumerate().all(|(d, &v)| {
                d.abs_diff(best) <= 1
                    || u64::from(v) * u64::from(100 - params.uniqueness_ratio.min(100))
                        >= u64::from(best_cost) * 100
            });
        if !unique {
            continue;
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

/// Removes connected regions (4-neighbours whose disparities differ by at most `max_diff`) of at most
/// `max_size` pixels, as OpenCV's `filterSpeckles`.
fn filter_speckles(disp: &mut Disparity, max_size: usize, max_diff: i32) {
    let (w, h) = (disp.width as usize, disp.height as usize);
    let invalid = disp.invalid;
    let data = &mut disp.data;
    let mut label = vec![0u32; w * h];
    let mut next = 0u32;
    let mut stack = Vec::new();
    let mut region = Vec::new();
    for start in 0..w * h {
        if data[start] == invalid || label[start] != 0 {
            continue;
        }
        next += 1;
        label[start] = next;
        stack.push(start);
        region.clear();
        while let Some(p) = stack.pop() {
            region.push(p);
            let (x, y) = (p % w, p / w);
            let v = i32::from(data[p]);
            let mut visit = |q: usize| {
                if label[q] == 0 && data[q] != invalid && (i32::from(data[q]) - v).abs() <= max_diff {
                    label[q] = next;
                    stack.push(q);
                }
            };
            if x > 0 {
                visit(p - 1);
            }
            if x + 1 < w {
                visit(p + 1);
            }
            if y > 0 {
                visit(p - w);
            }
            if y + 1 < h {
                visit(p + w);
            }
        }
        if region.len() <= max_size {
            for &p in &region {
                data[p] = invalid;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random-texture pair where the right image is the left shifted by a known disparity per region.
    fn synthetic(w: usize, h: usize, disp: impl Fn(usize, usize) -> usize) -> (GrayImage, GrayImage) {
        let tex = |x: i64, y: i64| -> u8 {
            let mut z = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
            z ^= z >> 29;
            z = z.wrapping_mul(0xBF58_476D_1CE4_E5B9);
            (z >> 56) as u8
        };
        let mut l = vec![0u8; w * h];
        let mut r = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                l[y * w + x] = tex(x as i64, y as i64);
            }
        }
        // Right pixel xr shows the left pixel xr + d (forward warp, nearer surface wins).
        for y in 0..h {
            let mut depth = vec![0usize; w];
            for x in 0..w {
                let d = disp(x, y);
                if x >= d && d >= depth[x - d] {
                    r[y * w + x - d] = l[y * w + x];
                    depth[x - d] = d;
                }
            }
        }
        (
            GrayImage::new(w as u32, h as u32, l).unwrap(),
            GrayImage::new(w as u32, h as u32, r).unwrap(),
        )
    }

    #[test]
    fn recovers_known_disparities() {
        let (w, h) = (160, 120);
        let truth = |x: usize, y: usize| {
            if (40..110).contains(&x) && (30..90).contains(&y) {
                24
            } else {
                9
            }
        };
        let (l, r) = synthetic(w, h, truth);
        for mode in [SgmMode::Hh, SgmMode::Sgbm, SgmMode::Hh4, SgmMode::ThreeWay] {
            let params = SgmParams {
                num_disparities: 32,
                mode,
                ..SgmParams::default()
            };
            let d = compute_disparity(&l, &r, &params).unwrap();
            let (mut good, mut valid, mut total) = (0, 0, 0);
            for y in 0..h {
                for x in 40..w {
                    total += 1;
                    if let Some(v) = d.get(x as u32, y as u32) {
                        valid += 1;
                        if (v - truth(x, y) as f32).abs() <= 0.5 {
                            good += 1;
                        }
                    }
                }
            }
            let share = f64::from(good) / f64::from(total);
            assert!(
                share > 0.9,
                "{mode:?}: {good} of {total} within 0.5 px ({valid} valid)"
            );
        }
    }

    #[test]
    fn rejects_bad_parameters() {
        let img = GrayImage::new(8, 8, vec![0; 64]).unwrap();
        let even = SgmParams {
            block_size: 4,
            ..SgmParams::default()
        };
        assert!(compute_disparity(&img, &img, &even).is_err());
        let small = GrayImage::new(4, 8, vec![0; 32]).unwrap();
        assert!(matches!(
            compute_disparity(&img, &small, &SgmParams::default()),
            Err(StereoError::SizeMismatch { .. })
        ));
        let huge = SgmParams {
            block_size: 31,
            ..SgmParams::default()
        };
        assert!(compute_disparity(&img, &img, &huge).is_err());
    }

    #[test]
    fn speckles_are_removed() {
        let mut d = Disparity {
            width: 10,
            height: 10,
            invalid: -16,
            data: vec![160; 100],
        };
        d.data[55] = 800;
        filter_speckles(&mut d, 4, 32);
        assert_eq!(d.data[55], -16);
        assert_eq!(d.data[0], 160);
    }
}
