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
//!
//! The files, in pipeline order: `params` (the settings), `cost` (prefilter, census, Birchfield–Tomasi and
//! the per-pixel and window costs), `streams` (the cost volume and the row streamers that replace it),
//! `simd` (the AVX2 dispatch of the hot loops), `aggregate` (the path sweeps), `select` (winner-take-all,
//! sub-pixel, left–right check), `speckle` (the speckle filter) and `disparity` (the output).

mod aggregate;
mod cost;
mod disparity;
mod params;
mod select;
mod simd;
mod speckle;
mod streams;

use rayon::prelude::*;

use aggregate::{Paths, add_row_path, sweep, sweeps};
use cost::Prepared;
use select::select_row;
use speckle::filter_speckles;
use streams::{BandRows, CostStream, VolumeRows, cost_volume, produce_cost_bands};

use crate::{GrayImage, StereoError};

pub use disparity::{DISP_SCALE, Disparity};
pub use params::{
    MAX_ABS_MIN_DISPARITY, MAX_NUM_DISPARITIES, NUM_DISPARITIES_STEP, SgmMode, SgmParamError, SgmParams,
};

/// Computes the left-referenced disparity of a rectified pair (one-off; [`SgmMatcher`] reuses its buffers
/// across frames).
///
/// # Errors
/// [`StereoError::SizeMismatch`] for images of different sizes, [`StereoError::InvalidParameter`] for empty
/// images or settings that [`SgmParams::validate`] refuses.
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
        let (down, up) = sweeps(params.mode);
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
                    let rows = BandRows::new(band_rx, spare_tx, row_len);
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

/// Step 0: the pair and the settings are usable.
fn validate(left: &GrayImage, right: &GrayImage, params: &SgmParams) -> Result<(), StereoError> {
    if left.width() != right.width() || left.height() != right.height() {
        return Err(StereoError::size_mismatch(
            (left.width(), left.height()),
            (right.width(), right.height()),
        ));
    }
    params.validate()?;
    if left.width() == 0 || left.height() == 0 {
        return Err(StereoError::InvalidParameter {
            name: "image",
            value: "0 pixels".to_string(),
            reason: "images must not be empty",
        });
    }
    // A disparity d matches column x of the left image with column x - d of the right one, which must
    // lie in the image for some x: the whole range must fall inside (-width, width).
    let width = i64::from(left.width());
    let lowest = i64::from(params.min_disparity);
    let highest = lowest + params.num_disparities as i64 - 1;
    if lowest <= -width || highest >= width {
        return Err(StereoError::InvalidParameter {
            name: "min_disparity + num_disparities",
            value: format!("{lowest}..={highest} on an image {width} px wide"),
            reason: "every disparity must be smaller than the image width (and min_disparity larger than \
                     minus it): lower --min-disparity or --num-disparities",
        });
    }
    let bytes = volume_bytes(left.width() as usize, left.height() as usize, params);
    if bytes > MAX_VOLUME_BYTES {
        return Err(StereoError::InvalidParameter {
            name: "num_disparities",
            value: format!(
                "{} on {}x{} ({:.1} GiB of cost volumes)",
                params.num_disparities,
                left.width(),
                left.height(),
                bytes as f64 / f64::from(1u32 << 30)
            ),
            reason: "the matcher's buffers would exceed 4 GiB: lower --num-disparities, shrink the images, or \
                     use a streaming mode (sgbm, sgbm3way)",
        });
    }
    Ok(())
}

/// The most memory the matcher's image-sized cost buffers may take: a quarter of a 16 GiB machine, so a
/// setting a user mistyped is refused with its estimate instead of meeting the kernel's OOM killer.
const MAX_VOLUME_BYTES: u64 = 4 << 30;

/// The bytes of the image-sized buffers `params.mode` needs on a `w` x `h` pair: the modes whose upward
/// sweep needs more than one row keep the cost volume and two path sums (`i16` each); the others stream
/// rows and need a few rows only.
fn volume_bytes(w: usize, h: usize, params: &SgmParams) -> u64 {
    let (_, up) = sweeps(params.mode);
    if up == Paths::Horizontal {
        return 0;
    }
    let cells = (w as u64) * (h as u64) * (params.num_disparities as u64);
    3 * cells * std::mem::size_of::<i16>() as u64
}

#[cfg(test)]
mod tests;
