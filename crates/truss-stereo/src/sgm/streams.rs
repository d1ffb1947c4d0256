//! Step 2's window costs as the sweeps read them, row by row: from a cost volume computed in parallel bands,
//! streamed as the rows are asked for (no volume), or streamed on another thread in small bands.

use rayon::prelude::*;

use super::cost::{CostInputs, add_i16, row_cost};
use super::simd::dispatch_avx2;

/// Rows per parallel band of the cost volume; each band recomputes `block_size − 1` rows of its neighbours.
const COST_BAND_ROWS: usize = 32;

/// Cost volume `C[y][x][d]`, the window sum of the per-pixel costs, in parallel row bands with a running
/// vertical sum over a ring of horizontally summed rows.
pub(super) fn cost_volume(inputs: &CostInputs<'_>, cost: &mut Vec<i16>) {
    let (w, h) = inputs.size;
    let nd = inputs.params.num_disparities;
    // Every entry is overwritten below: no clearing between frames.
    cost.resize(w * h * nd, 0);
    cost.par_chunks_mut(COST_BAND_ROWS * w * nd)
        .enumerate()
        .for_each(|(band, out)| cost_band(inputs, band, out));
}

/// Rows of window costs as a sweep reads them.
pub(super) trait CostRows {
    /// The costs of row `y`, `w · nd` entries.
    fn row(&mut self, y: usize) -> &[i16];
}

/// Rows of a cost volume.
pub(super) struct VolumeRows<'a> {
    /// The volume.
    pub(super) cost: &'a [i16],
    /// Entries per row.
    pub(super) row_len: usize,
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
pub(super) struct BandRows {
    /// The bands, in order.
    bands: std::sync::mpsc::Receiver<Vec<i16>>,
    /// Where used bands go back.
    spare: std::sync::mpsc::Sender<Vec<i16>>,
    /// The band of the current row.
    band: Vec<i16>,
    /// Entries per row.
    row_len: usize,
}

impl BandRows {
    /// Rows from the bands arriving on `bands`, of `row_len` entries each; used bands go back on `spare`.
    pub(super) fn new(
        bands: std::sync::mpsc::Receiver<Vec<i16>>,
        spare: std::sync::mpsc::Sender<Vec<i16>>,
        row_len: usize,
    ) -> Self {
        Self {
            bands,
            spare,
            band: Vec::new(),
            row_len,
        }
    }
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
pub(super) struct CostStream<'a> {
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
    /// A stream starting at row 0.
    pub(super) fn new(inputs: CostInputs<'a>) -> Self {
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
