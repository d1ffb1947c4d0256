//! Semi-global matching (Hirschmüller 2008) on a rectified pair, with OpenCV StereoSGBM's parameters.
//!
//! The pipeline, per call of [`compute_disparity`]:
//! 1. prefilter both images with a horizontal Sobel clipped to `±pre_filter_cap` (as StereoSGBM);
//! 2. pixel cost: Birchfield–Tomasi dissimilarity on the prefiltered images, plus half of it on the raw
//!    intensities, plus twice the Hamming distance of 5x5 census strings, summed over a `block_size²` window
//!    (16-bit); the two weights were chosen on Motorcycle (census weight from 2, 4, 8; raw shift from 0–3);
//! 3. aggregation along 8, 5, 4 or 3 paths with penalties `p1` (one-level change) and `p2` (larger jumps):
//!    `L(p,d) = C(p,d) + min(L(p−r,d), L(p−r,d±1)+p1, min L(p−r)+p2) − min L(p−r)`; the paths that run down
//!    the image and those that run up are two independent sweeps (rayon);
//! 4. winner-take-all with the uniqueness ratio, parabola sub-pixel fit, left–right check against the
//!    right-image disparities taken from the same aggregated costs (`disp12_max_diff`), and the speckle filter.
//!
//! Where the upward sweep is the right-to-left path alone (`sgbm`, `3way`), steps 2–4 run as one pass over
//! the rows with the costs streamed row by row (no cost volume; on several threads the cost bands are
//! computed on one thread while another runs the pass). The hot loops are compiled twice, for the x86-64
//! baseline and with AVX2, and dispatched at run time once per row, band or sweep; both copies give the same
//! integers, so the output does not depend on the CPU or on the thread count.
//!
//! Output: fixed-point disparity × [`DISP_SCALE`] as OpenCV's `CV_16S` map; left-referenced,
//! `x_right = x_left − d`.

use rayon::prelude::*;

use crate::{GrayImage, StereoError};

/// Whether the running CPU has AVX2, detected once. The hot loops are compiled twice, for the x86-64 baseline
/// (SSE2: 8 lanes of 16 bits) and with AVX2 (16 lanes), and the wide copy runs where the CPU has it; both
/// copies compute the same integers, so the output does not depend on the CPU.
#[cfg(target_arch = "x86_64")]
fn has_avx2() -> bool {
    static AVX2: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVX2.get_or_init(|| std::is_x86_feature_detected!("avx2"))
}

/// Defines `$name` as a dispatcher to `$imp` (an `#[inline(always)]` function, so that all it inlines is
/// compiled for the caller's target features): on x86-64 CPUs with AVX2 it calls `$avx2`, a copy of `$imp`
/// compiled with AVX2 enabled, elsewhere `$imp` itself. Dispatch happens once per row, band or sweep.
macro_rules! dispatch_avx2 {
    ($(#[$meta:meta])* fn $name:ident => $avx2:ident => $imp:ident ($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)?) => {
        $(#[$meta])*
        fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            if has_avx2() {
                // SAFETY: `$avx2` only needs AVX2, which this CPU was detected to have.
                #[allow(unsafe_code)]
                return unsafe { $avx2($($arg),*) };
            }
            $imp($($arg),*)
        }

        /// The AVX2 copy of the dispatched function.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx2($($arg: $ty),*) $(-> $ret)? {
            $imp($($arg),*)
        }
    };
}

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
        match self {
            Self::Hh => (Paths::All, Paths::All),
            Self::Sgbm => (Paths::All, Paths::Horizontal),
            Self::Hh4 => (Paths::HorizontalVertical, Paths::HorizontalVertical),
            Self::ThreeWay => (Paths::HorizontalVertical, Paths::Horizontal),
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

/// The paths of one sweep: always a prefix of horizontal, vertical, the two diagonals (the order of
/// [`step_paths`]' lanes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Paths {
    /// Along the row only.
    Horizontal,
    /// Along the row and the column.
    HorizontalVertical,
    /// Row, column and both diagonals.
    All,
}

/// Largest per-pixel cost: BT on the prefiltered image (≤ 2·cap), the scaled BT on intensities, the census term.
fn max_pixel_cost(cap: u8) -> u32 {
    2 * u32::from(cap)
        + (u32::from(u8::MAX) >> RAW_COST_SHIFT)
        + CENSUS_BITS * u32::from(CENSUS_WEIGHT.unsigned_abs())
}

/// The raw-intensity BT term is scaled down by this shift (a half), so the prefiltered texture dominates.
const RAW_COST_SHIFT: u32 = 1;

/// Computes the left-referenced disparity of a rectified pair (one-off; [`SgmMatcher`] reuses its buffers
/// across frames).
///
/// # Errors
/// [`StereoError::SizeMismatch`] for images of different sizes, [`StereoError::InvalidParameter`] for an
/// even or zero block size, no disparities, `p2 <= p1`, or a window so large that 16-bit costs would overflow.
pub fn compute_disparity(
    left: &GrayImage,
    right: &GrayImage,
    params: &SgmParams,
) -> Result<Disparity, StereoError> {
    SgmMatcher::new(*params).compute(left, right)
}

/// A semi-global matcher that keeps its cost and aggregation buffers between frames (a stream of pairs of
/// one size allocates once).
#[derive(Debug, Clone, Default)]
pub struct SgmMatcher {
    params: SgmParams,
    cost: Vec<i16>,
    sum_down: Vec<u16>,
    sum_up: Vec<u16>,
}

impl SgmMatcher {
    /// A matcher with these settings.
    #[must_use]
    pub fn new(params: SgmParams) -> Self {
        Self {
            params,
            ..Self::default()
        }
    }

    /// The settings.
    #[must_use]
    pub fn params(&self) -> &SgmParams {
        &self.params
    }

    /// Computes the left-referenced disparity of a rectified pair.
    ///
    /// # Errors
    /// As [`compute_disparity`].
    pub fn compute(&mut self, left: &GrayImage, right: &GrayImage) -> Result<Disparity, StereoError> {
        let params = &self.params;
        validate(left, right, params)?;
        let (w, h) = (left.width() as usize, left.height() as usize);
        let nd = params.num_disparities;
        // 1-2. Matching costs C[y][x][d] (below: as a volume, or streamed row by row).
        let prepared = Prepared::new(left, right, params);
        let inputs = prepared.inputs(left, right, params);
        // 3-4. Aggregation and selection; the schedule below depends on the mode and the threads.
        let (down, up) = params.mode.sweeps();
        let invalid = i16::try_from((params.min_disparity - 1) * DISP_SCALE).unwrap_or(i16::MIN);
        let mut data = vec![invalid; w * h];
        let row_len = w * nd;
        // An upward sweep of the right-to-left path alone needs no sweep: it runs per row.
        let up_in_rows = up == Paths::Horizontal;
        // The schedule depends on the threads; the result does not (tested).
        let one_thread = rayon::current_num_threads() == 1;
        if up_in_rows && one_thread {
            // 2-4 in one pass (as StereoSGBM's single pass): per row the costs, the downward paths, the
            // right-to-left path, then selection; nothing image-sized, not even the cost volume.
            let rows = CostStream::new(inputs);
            sweep(rows, (w, h), params, down, false, |y, cost_row, sums| {
                add_row_path(cost_row, w, params, true, sums);
                select_row(sums, None, w, params, invalid, &mut data[y * w..(y + 1) * w]);
            });
            return Ok(finish(left, data, invalid, params));
        }
        if up_in_rows {
            // The same single pass on one thread, fed with cost bands computed on another (a two-stage
            // pipeline; nothing image-sized either).
            let (band_tx, band_rx) = std::sync::mpsc::channel::<Vec<i16>>();
            let (spare_tx, spare_rx) = std::sync::mpsc::channel::<Vec<i16>>();
            let (inputs, out) = (&inputs, &mut data);
            rayon::join(
                // The producer goes first: `join` runs it on this thread, so it never waits for the consumer
                // (it allocates a band when no spare one has come back yet). Bands of a few streamed rows
                // stay in cache between the two threads and recompute nothing.
                move || produce_cost_bands(inputs, &band_tx, &spare_rx),
                move || {
                    let rows = BandRows {
                        bands: band_rx,
                        spare: spare_tx,
                        band: Vec::new(),
                        row_len,
                    };
                    sweep(rows, (w, h), params, down, false, |y, cost_row, sums| {
                        add_row_path(cost_row, w, params, true, sums);
                        select_row(sums, None, w, params, invalid, &mut out[y * w..(y + 1) * w]);
                    });
                },
            );
            return Ok(finish(left, data, invalid, params));
        }
        cost_volume(&inputs, &mut self.cost);
        let cost = &self.cost;
        let volume = || VolumeRows { cost, row_len };
        if one_thread {
            // Downward sweep into a buffer, then the upward sweep fused with selection.
            let sum_down = &mut self.sum_down;
            sum_down.resize(w * h * nd, 0);
            sweep(volume(), (w, h), params, down, false, |y, _, sums| {
                sum_down[y * row_len..(y + 1) * row_len].copy_from_slice(sums);
            });
            let sd = &self.sum_down;
            sweep(volume(), (w, h), params, up, true, |y, _, sums| {
                select_row(
                    &sd[y * row_len..(y + 1) * row_len],
                    Some(sums),
                    w,
                    params,
                    invalid,
                    &mut data[y * w..(y + 1) * w],
                );
            });
        } else {
            // Both sweeps in parallel into their buffers, then selection by rows in parallel.
            let (sum_down, sum_up) = (&mut self.sum_down, &mut self.sum_up);
            sum_down.resize(w * h * nd, 0);
            sum_up.resize(w * h * nd, 0);
            rayon::join(
                || {
                    sweep(volume(), (w, h), params, down, false, |y, _, sums| {
                        sum_down[y * row_len..(y + 1) * row_len].copy_from_slice(sums);
                    });
                },
                || {
                    sweep(volume(), (w, h), params, up, true, |y, _, sums| {
                        sum_up[y * row_len..(y + 1) * row_len].copy_from_slice(sums);
                    });
                },
            );
            let (sd, su) = (&self.sum_down, &self.sum_up);
            data.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
                let rows = y * row_len..(y + 1) * row_len;
                select_row(&sd[rows.clone()], Some(&su[rows]), w, params, invalid, row);
            });
        }
        Ok(finish(left, data, invalid, params))
    }
}

/// The disparity map of `data`, speckles removed.
fn finish(left: &GrayImage, data: Vec<i16>, invalid: i16, params: &SgmParams) -> Disparity {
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
    disp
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
    if worst > u64::try_from(i16::MAX).unwrap_or(0) {
        return bad(
            "block_size",
            params.block_size.to_string(),
            "window cost plus p2 overflows signed 16 bits; use a smaller block, p2 or pre_filter_cap",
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
    let mut out = vec![0u8; w * h];
    out.par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| prefilter_row(src, (w, h), y, cap, row));
    out
}

dispatch_avx2! {
    /// Row `y` of [`prefilter`].
    fn prefilter_row => prefilter_row_avx2 => prefilter_row_impl(
        src: &[u8],
        size: (usize, usize),
        y: usize,
        cap: u8,
        row: &mut [u8],
    )
}

#[inline(always)]
fn prefilter_row_impl(src: &[u8], (w, h): (usize, usize), y: usize, cap: u8, row: &mut [u8]) {
    let cap = i16::from(cap);
    let up = &src[y.saturating_sub(1) * w..][..w];
    let mid = &src[y * w..][..w];
    let down = &src[(y + 1).min(h - 1) * w..][..w];
    // |Sobel| <= 4 * 255 fits i16; the clipped value fits u8.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let sobel = |xl: usize, xr: usize| -> u8 {
        let g = |r: &[u8]| i16::from(r[xr]) - i16::from(r[xl]);
        let s = g(up) + 2 * g(mid) + g(down);
        (s.clamp(-cap, cap) + cap) as u8
    };
    // Border columns with replicated neighbours, the interior over plain slices (vectorises).
    row[0] = sobel(0, 1.min(w - 1));
    if w > 1 {
        row[w - 1] = sobel(w - 2, w - 1);
    }
    if w > 2 {
        let n = w - 2;
        let (ul, ur, ml, mr, dl, dr) = (&up[..n], &up[2..], &mid[..n], &mid[2..], &down[..n], &down[2..]);
        for (i, o) in row[1..w - 1].iter_mut().enumerate() {
            let g = |l: &[u8], r: &[u8]| i16::from(r[i]) - i16::from(l[i]);
            let s = g(ul, ur) + 2 * g(ml, mr) + g(dl, dr);
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let v = (s.clamp(-cap, cap) + cap) as u8;
            *o = v;
        }
    }
}

/// Radius of the census window (5x5: 24 comparison bits).
const CENSUS_RADIUS: i64 = 2;
/// Weight of one differing census bit in the pixel cost (on the BT terms' scale).
const CENSUS_WEIGHT: i16 = 2;

/// Census transform: one bit per window neighbour, set where it is darker than the centre (replicated
/// borders).
fn census(img: &GrayImage) -> Vec<u32> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let src = img.as_bytes();
    let mut out = vec![0u32; w * h];
    out.par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| census_row(src, (w, h), y, row));
    out
}

dispatch_avx2! {
    /// Row `y` of [`census`].
    fn census_row => census_row_avx2 => census_row_impl(src: &[u8], size: (usize, usize), y: usize, row: &mut [u32])
}

#[inline(always)]
fn census_row_impl(src: &[u8], (w, h): (usize, usize), y: usize, row: &mut [u32]) {
    #[allow(clippy::cast_sign_loss, clippy::cast_possible_truncation)]
    let r = CENSUS_RADIUS as usize;
    // The window rows, replicated at the top and bottom borders.
    let rows: Vec<&[u8]> = (0..=2 * r)
        .map(|k| &src[(y + k).saturating_sub(r).min(h - 1) * w..][..w])
        .collect();
    let centre = rows[r];
    // Interior columns one neighbour at a time over the whole row (vectorises); border columns clamped.
    let interior = if w > 2 * r { r..w - r } else { 0..0 };
    for (k, line) in rows.iter().enumerate() {
        for dx in 0..=2 * r {
            if k == r && dx == r {
                continue;
            }
            let n = interior.len();
            let shifted = &line[interior.start + dx - r..][..n];
            for ((o, &v), &c) in row[interior.clone()]
                .iter_mut()
                .zip(shifted)
                .zip(&centre[interior.clone()])
            {
                *o = (*o << 1) | u32::from(v < c);
            }
            for x in (0..interior.start).chain(interior.end.max(interior.start)..w) {
                let xx = (x + dx).saturating_sub(r).min(w - 1);
                row[x] = (row[x] << 1) | u32::from(line[xx] < centre[x]);
            }
        }
    }
}

/// Birchfield–Tomasi interval of each pixel of a row: min and max of the pixel and its half-way neighbours.
#[inline(always)]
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
#[inline(always)]
fn bt(a: u8, alo: u8, ahi: u8, b: u8, blo: u8, bhi: u8) -> u8 {
    let c0 = a.saturating_sub(bhi).max(blo.saturating_sub(a));
    let c1 = b.saturating_sub(ahi).max(alo.saturating_sub(b));
    c0.min(c1)
}

/// Rows per parallel band of the cost volume; each band recomputes `block_size − 1` rows of its neighbours.
const COST_BAND_ROWS: usize = 32;

/// One image row prepared for matching: value, BT interval low and high.
struct BtRow {
    value: Vec<u8>,
    lo: Vec<u8>,
    hi: Vec<u8>,
}

impl BtRow {
    #[inline(always)]
    fn new(row: &[u8]) -> Self {
        let (lo, hi) = bt_interval(row);
        Self {
            value: row.to_vec(),
            lo,
            hi,
        }
    }

    /// The row extended with replicated borders over right-image x in `lo_x .. lo_x + len`, reversed, so the
    /// right pixels `x − min_d − d` of consecutive `d` are consecutive entries.
    #[inline(always)]
    fn reversed_extended(&self, lo_x: i64, len: usize) -> Self {
        Self {
            value: reversed_extended(&self.value, lo_x, len),
            lo: reversed_extended(&self.lo, lo_x, len),
            hi: reversed_extended(&self.hi, lo_x, len),
        }
    }
}

/// `src` (not empty) extended with replicated borders over x in `lo_x .. lo_x + len`, reversed: entry `e` is
/// `src[clamp(lo_x + len − 1 − e)]`.
#[inline(always)]
fn reversed_extended<T: Copy>(src: &[T], lo_x: i64, len: usize) -> Vec<T> {
    let w = i64::try_from(src.len()).unwrap_or(0);
    let hi_x = lo_x + i64::try_from(len).unwrap_or(0);
    let count = |n: i64| usize::try_from(n.max(0)).unwrap_or(0);
    let (mid_lo, mid_hi) = (
        usize::try_from(lo_x.clamp(0, w)).unwrap_or(0),
        usize::try_from(hi_x.clamp(0, w)).unwrap_or(0),
    );
    let mut out = Vec::with_capacity(len);
    out.extend(std::iter::repeat_n(src[0], count(hi_x.min(0) - lo_x)));
    out.extend_from_slice(&src[mid_lo..mid_hi.max(mid_lo)]);
    out.extend(std::iter::repeat_n(src[src.len() - 1], count(hi_x - lo_x.max(w))));
    out.reverse();
    out
}

/// The census strings and prefiltered images of a pair, from which the costs are computed.
struct Prepared {
    /// Census strings of the left and the right image.
    census: (Vec<u32>, Vec<u32>),
    /// Prefiltered left and right image.
    filtered: (Vec<u8>, Vec<u8>),
}

impl Prepared {
    fn new(left: &GrayImage, right: &GrayImage, params: &SgmParams) -> Self {
        Self {
            census: (census(left), census(right)),
            filtered: (
                prefilter(left, params.pre_filter_cap),
                prefilter(right, params.pre_filter_cap),
            ),
        }
    }

    fn inputs<'a>(
        &'a self,
        left: &'a GrayImage,
        right: &'a GrayImage,
        params: &'a SgmParams,
    ) -> CostInputs<'a> {
        CostInputs {
            filtered: (&self.filtered.0, &self.filtered.1),
            raw: (left.as_bytes(), right.as_bytes()),
            census: (&self.census.0, &self.census.1),
            size: (left.width() as usize, left.height() as usize),
            params,
        }
    }
}

/// Cost volume `C[y][x][d]`, the window sum of the per-pixel costs, in parallel row bands with a running
/// vertical sum over a ring of horizontally summed rows.
fn cost_volume(inputs: &CostInputs<'_>, cost: &mut Vec<i16>) {
    let (w, h) = inputs.size;
    let nd = inputs.params.num_disparities;
    // Every entry is overwritten below: no clearing between frames.
    cost.resize(w * h * nd, 0);
    cost.par_chunks_mut(COST_BAND_ROWS * w * nd)
        .enumerate()
        .for_each(|(band, out)| cost_band(inputs, band, out));
}

/// Rows of window costs as a sweep reads them.
trait CostRows {
    /// The costs of row `y`, `w · nd` entries.
    fn row(&mut self, y: usize) -> &[i16];
}

/// Rows of a cost volume.
struct VolumeRows<'a> {
    /// The volume.
    cost: &'a [i16],
    /// Entries per row.
    row_len: usize,
}

impl CostRows for VolumeRows<'_> {
    #[inline(always)]
    fn row(&mut self, y: usize) -> &[i16] {
        &self.cost[y * self.row_len..][..self.row_len]
    }
}

/// Rows per band handed from the cost thread to the pass in the pipeline: small enough that a band (about
/// 0.4 MB at 741 px and 64 disparities) stays in cache, large enough that messages are rare.
const PIPE_ROWS: usize = 4;

dispatch_avx2! {
    /// The producer of the pipeline: the streamed cost rows 0, 1, 2, … in bands of [`PIPE_ROWS`] rows, sent in
    /// order; spare bands that came back are reused.
    fn produce_cost_bands => produce_cost_bands_avx2 => produce_cost_bands_impl(
        inputs: &CostInputs<'_>,
        bands: &std::sync::mpsc::Sender<Vec<i16>>,
        spare: &std::sync::mpsc::Receiver<Vec<i16>>,
    )
}

#[inline(always)]
fn produce_cost_bands_impl(
    inputs: &CostInputs<'_>,
    bands: &std::sync::mpsc::Sender<Vec<i16>>,
    spare: &std::sync::mpsc::Receiver<Vec<i16>>,
) {
    let h = inputs.size.1;
    let mut stream = CostStream::new(*inputs);
    for start in (0..h).step_by(PIPE_ROWS) {
        let mut band = spare.try_recv().unwrap_or_default();
        band.clear();
        for y in start..(start + PIPE_ROWS).min(h) {
            band.extend_from_slice(stream.row(y));
        }
        if bands.send(band).is_err() {
            break;
        }
    }
}

/// Cost rows 0, 1, 2, … (in this order) from bands of [`PIPE_ROWS`] rows that arrive in order on a
/// channel; used bands go back for reuse.
struct BandRows {
    /// The bands, in order.
    bands: std::sync::mpsc::Receiver<Vec<i16>>,
    /// Where used bands go back.
    spare: std::sync::mpsc::Sender<Vec<i16>>,
    /// The band of the current row.
    band: Vec<i16>,
    /// Entries per row.
    row_len: usize,
}

impl CostRows for BandRows {
    #[inline(always)]
    fn row(&mut self, y: usize) -> &[i16] {
        let i = y % PIPE_ROWS;
        if i == 0 {
            // A closed channel means the producer panicked: `rayon::join` re-raises that panic, and these
            // zeros are never seen.
            let next = self
                .bands
                .recv()
                .unwrap_or_else(|_| vec![0; PIPE_ROWS * self.row_len]);
            let used = std::mem::replace(&mut self.band, next);
            // The producer may be done and gone; then the band is simply dropped.
            let _ = self.spare.send(used);
        }
        &self.band[i * self.row_len..][..self.row_len]
    }
}

/// The window costs of rows 0, 1, 2, … computed as they are asked for (rows must come in this order): the
/// running vertical sum of [`cost_band`] without the volume.
struct CostStream<'a> {
    inputs: CostInputs<'a>,
    /// Scratch for one row's per-pixel costs.
    pix: Vec<i16>,
    /// The horizontally summed rows of the window.
    ring: Vec<Vec<i16>>,
    /// The row entering the window.
    fresh: Vec<i16>,
    /// The window sum of the current row.
    acc: Vec<i16>,
}

impl<'a> CostStream<'a> {
    fn new(inputs: CostInputs<'a>) -> Self {
        Self {
            inputs,
            pix: Vec::new(),
            ring: Vec::new(),
            fresh: Vec::new(),
            acc: Vec::new(),
        }
    }
}

impl CostRows for CostStream<'_> {
    #[inline(always)]
    fn row(&mut self, y: usize) -> &[i16] {
        let (w, h) = self.inputs.size;
        let params = self.inputs.params;
        let len = w * params.num_disparities;
        let r = params.block_size / 2;
        let ring_len = 2 * r + 1;
        if y == 0 {
            // The window of row 0, replicated above the image.
            self.pix = vec![0; len];
            self.ring = vec![vec![0; len]; ring_len];
            self.fresh = vec![0; len];
            self.acc = vec![0; len];
            for (dy, slot) in self.ring.iter_mut().enumerate() {
                row_cost(
                    &self.inputs,
                    (dy.saturating_sub(r)).min(h - 1),
                    &mut self.pix,
                    slot,
                );
                add_i16(&mut self.acc, slot);
            }
        } else {
            row_cost(&self.inputs, (y + r).min(h - 1), &mut self.pix, &mut self.fresh);
            let oldest = &mut self.ring[(y - 1) % ring_len];
            for ((a, &gone), &new) in self.acc.iter_mut().zip(oldest.iter()).zip(self.fresh.iter()) {
                *a = *a - gone + new;
            }
            std::mem::swap(oldest, &mut self.fresh);
        }
        &self.acc
    }
}

/// What the cost of a row is computed from.
#[derive(Clone, Copy)]
struct CostInputs<'a> {
    /// Prefiltered left and right image.
    filtered: (&'a [u8], &'a [u8]),
    /// Raw left and right image.
    raw: (&'a [u8], &'a [u8]),
    /// Census strings of the left and the right image.
    census: (&'a [u32], &'a [u32]),
    /// Width and height.
    size: (usize, usize),
    /// Matcher settings.
    params: &'a SgmParams,
}

dispatch_avx2! {
    /// One band of [`cost_volume`]: output rows `band · COST_BAND_ROWS ..`.
    fn cost_band => cost_band_avx2 => cost_band_impl(inputs: &CostInputs<'_>, band: usize, out: &mut [i16])
}

#[inline(always)]
fn cost_band_impl(inputs: &CostInputs<'_>, band: usize, out: &mut [i16]) {
    let (w, h) = inputs.size;
    let params = inputs.params;
    let nd = params.num_disparities;
    let r = params.block_size / 2;
    let ring_len = 2 * r + 1;
    let clamp_row = |y: i64| usize::try_from(y.clamp(0, i64::try_from(h).unwrap_or(1) - 1)).unwrap_or(0);
    let y0 = i64::try_from(band * COST_BAND_ROWS).unwrap_or(0);
    let ri = i64::try_from(r).unwrap_or(0);
    let mut pix = vec![0i16; w * nd];
    let mut ring: Vec<Vec<i16>> = vec![vec![0i16; w * nd]; ring_len];
    let mut fresh = vec![0i16; w * nd];
    let mut acc = vec![0i16; w * nd];
    // Helpers are `#[inline(always)]` functions, not closures: a closure that is not inlined would be compiled
    // without the caller's target features.
    for (dy, slot) in ring.iter_mut().enumerate() {
        row_cost(
            inputs,
            clamp_row(y0 + i64::try_from(dy).unwrap_or(0) - ri),
            &mut pix,
            slot,
        );
        add_i16(&mut acc, slot);
    }
    for (i, o) in out.chunks_exact_mut(w * nd).enumerate() {
        if i == 0 {
            o.copy_from_slice(&acc);
            continue;
        }
        // The oldest row of the window leaves, the row r below this output row enters; the running
        // sum is written straight into the output row.
        row_cost(
            inputs,
            clamp_row(y0 + i64::try_from(i).unwrap_or(0) + ri),
            &mut pix,
            &mut fresh,
        );
        let oldest = &mut ring[(i - 1) % ring_len];
        for (((o, a), &gone), &new) in o
            .iter_mut()
            .zip(acc.iter_mut())
            .zip(oldest.iter())
            .zip(fresh.iter())
        {
            *a = *a - gone + new;
            *o = *a;
        }
        std::mem::swap(oldest, &mut fresh);
    }
}

/// Horizontally summed costs of row `y` into `dst` (`pix`: scratch for the per-pixel costs).
#[inline(always)]
fn row_cost(inputs: &CostInputs<'_>, y: usize, pix: &mut [i16], dst: &mut [i16]) {
    let params = inputs.params;
    let w = inputs.size.0;
    pixel_costs(inputs, y, pix);
    horizontal_sum(pix, w, params.num_disparities, params.block_size / 2, dst);
}

/// Per-pixel costs of row `y` for all disparities, in one pass: BT on the prefiltered pair, BT on the raw pair
/// shifted by [`RAW_COST_SHIFT`], and the weighted Hamming distance of the census strings.
#[inline(always)]
fn pixel_costs(inputs: &CostInputs<'_>, y: usize, pix: &mut [i16]) {
    let (w, _) = inputs.size;
    let params = inputs.params;
    let nd = params.num_disparities;
    let min_d = i64::from(params.min_disparity);
    let nd_i = i64::try_from(nd).unwrap_or(0);
    let wi = i64::try_from(w).unwrap_or(0);
    // Right x runs over lo_x ..= hi_x - 1 for x in 0..w and d in 0..nd.
    let lo_x = (-(min_d + nd_i - 1)).min(0);
    let hi_x = (wi - min_d).max(wi);
    let len = usize::try_from(hi_x - lo_x).unwrap_or(0);
    let (fl, fr) = inputs.filtered;
    let (il, ir) = inputs.raw;
    let fa = BtRow::new(&fl[y * w..][..w]);
    let fb = BtRow::new(&fr[y * w..][..w]).reversed_extended(lo_x, len);
    let ia = BtRow::new(&il[y * w..][..w]);
    let ib = BtRow::new(&ir[y * w..][..w]).reversed_extended(lo_x, len);
    // Census on the same reversed right row layout; the 24 bits as three byte planes (byte-wise popcounts
    // vectorise).
    let (census_l, census_r) = inputs.census;
    let cl = &census_l[y * w..][..w];
    let cr = reversed_extended(&census_r[y * w..][..w], lo_x, len);
    #[allow(clippy::cast_possible_truncation)]
    let plane = |k: u32| -> Vec<u8> { cr.iter().map(|&v| (v >> (8 * k)) as u8).collect() };
    let (r0, r1, r2) = (plane(0), plane(1), plane(2));
    let (mut filtered_term, mut other_terms) = (vec![0u8; nd], vec![0u8; nd]);
    for x in 0..w {
        // Entry of right x − min_d − d in the reversed rows: start + d.
        let start = usize::try_from(
            i64::try_from(len).unwrap_or(0) - 1 - i64::try_from(x).unwrap_or(0) + min_d + lo_x,
        )
        .unwrap_or(0);
        let lanes = start..start + nd;
        let (fv, flo, fhi) = (
            &fb.value[lanes.clone()],
            &fb.lo[lanes.clone()],
            &fb.hi[lanes.clone()],
        );
        let (iv, ilo, ihi) = (
            &ib.value[lanes.clone()],
            &ib.lo[lanes.clone()],
            &ib.hi[lanes.clone()],
        );
        let (b0, b1, b2) = (&r0[lanes.clone()], &r1[lanes.clone()], &r2[lanes]);
        let (fav, falo, fahi) = (fa.value[x], fa.lo[x], fa.hi[x]);
        let (iav, ialo, iahi) = (ia.value[x], ia.lo[x], ia.hi[x]);
        let [a0, a1, a2, _] = cl[x].to_le_bytes();
        // Two 8-bit terms first (byte lanes: twice as many per vector), then their 16-bit sum.
        let (tf, tg) = (&mut filtered_term[..nd], &mut other_terms[..nd]);
        for d in 0..nd {
            tf[d] = bt(fav, falo, fahi, fv[d], flo[d], fhi[d]);
            let raw = bt(iav, ialo, iahi, iv[d], ilo[d], ihi[d]) >> RAW_COST_SHIFT;
            // At most 24 differing bits; a byte's popcount fits u8.
            #[allow(clippy::cast_possible_truncation)]
            let bits = (a0 ^ b0[d]).count_ones() as u8
                + (a1 ^ b1[d]).count_ones() as u8
                + (a2 ^ b2[d]).count_ones() as u8;
            tg[d] = raw + bits * CENSUS_WEIGHT_U8;
        }
        let cell = &mut pix[x * nd..][..nd];
        for d in 0..nd {
            cell[d] = i16::from(tf[d]) + i16::from(tg[d]);
        }
    }
}

/// [`CENSUS_WEIGHT`] for the byte lanes of [`pixel_costs`], where the raw BT term plus the weighted census
/// term must fit a byte (checked at compile time).
#[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
const CENSUS_WEIGHT_U8: u8 = CENSUS_WEIGHT as u8;
const _: () =
    assert!((u8::MAX as u32 >> RAW_COST_SHIFT) + CENSUS_BITS * CENSUS_WEIGHT_U8 as u32 <= u8::MAX as u32);

/// Comparison bits of the census window.
const CENSUS_BITS: u32 = 24;

/// Running horizontal window sum of per-pixel costs (replicated borders).
#[inline(always)]
fn horizontal_sum(pix: &[i16], w: usize, nd: usize, r: usize, out: &mut [i16]) {
    let mut acc = vec![0i16; nd];
    for dx in 0..=2 * r {
        let xx = dx.saturating_sub(r).min(w - 1);
        add_i16(&mut acc, &pix[xx * nd..][..nd]);
    }
    for x in 0..w {
        out[x * nd..][..nd].copy_from_slice(&acc);
        let (add_x, sub_x) = ((x + r + 1).min(w - 1), x.saturating_sub(r));
        for ((a, &p), &q) in acc
            .iter_mut()
            .zip(&pix[add_x * nd..][..nd])
            .zip(&pix[sub_x * nd..][..nd])
        {
            *a = *a - q + p;
        }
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
            #[allow(clippy::cast_sign_loss)]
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

/// Adds bounded window costs (no overflow by validation).
#[inline(always)]
fn add_i16(s: &mut [i16], l: &[i16]) {
    for (a, &b) in s.iter_mut().zip(l) {
        *a += b;
    }
}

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

/// Removes connected regions (4-neighbours whose disparities differ by at most `max_diff`) of at most
/// `max_size` pixels, as OpenCV's `filterSpeckles`.
fn filter_speckles(disp: &mut Disparity, max_size: usize, max_diff: i32) {
    let (w, h) = (disp.width as usize, disp.height as usize);
    let invalid = disp.invalid;
    let data = &mut disp.data;
    // Whether a pixel belongs to a region already traced.
    let mut seen = vec![false; w * h];
    let mut stack = Vec::new();
    let mut region = Vec::new();
    for start in 0..w * h {
        if data[start] == invalid || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        region.clear();
        while let Some(p) = stack.pop() {
            region.push(p);
            let (x, y) = (p % w, p / w);
            let v = i32::from(data[p]);
            let mut visit = |q: usize| {
                if !seen[q] && data[q] != invalid && (i32::from(data[q]) - v).abs() <= max_diff {
                    seen[q] = true;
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
    fn result_does_not_depend_on_the_thread_count() {
        let truth = |x: usize, y: usize| {
            if (x / 20 + y / 20).is_multiple_of(2) {
                12
            } else {
                20
            }
        };
        let (l, r) = synthetic(120, 90, truth);
        for mode in [SgmMode::Hh, SgmMode::Sgbm, SgmMode::Hh4, SgmMode::ThreeWay] {
            let params = SgmParams {
                num_disparities: 32,
                mode,
                ..SgmParams::default()
            };
            let run = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                pool.install(|| compute_disparity(&l, &r, &params).unwrap())
            };
            assert_eq!(run(1), run(3), "{mode:?}");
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
