//! Step 2's pixel and window costs: the Sobel prefilter, the 5x5 census transform, Birchfield–Tomasi
//! dissimilarity, and their sum over the matching window.

use rayon::prelude::*;

use super::SgmParams;
use super::simd::dispatch_avx2;
use crate::GrayImage;

/// Largest per-pixel cost: BT on the prefiltered image (≤ 2·cap), the scaled BT on intensities, the census term.
pub(super) fn max_pixel_cost(cap: u8) -> u32 {
    2 * u32::from(cap)
        + (u32::from(u8::MAX) >> RAW_COST_SHIFT)
        + CENSUS_BITS * u32::from(CENSUS_WEIGHT.unsigned_abs())
}

/// The raw-intensity BT term is scaled down by this shift (a half), so the prefiltered texture dominates.
const RAW_COST_SHIFT: u32 = 1;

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
pub(super) struct Prepared {
    /// Census strings of the left and the right image.
    census: (Vec<u32>, Vec<u32>),
    /// Prefiltered left and right image.
    filtered: (Vec<u8>, Vec<u8>),
}

impl Prepared {
    /// Step 1: census strings and prefiltered images of both views.
    pub(super) fn new(left: &GrayImage, right: &GrayImage, params: &SgmParams) -> Self {
        Self {
            census: (census(left), census(right)),
            filtered: (
                prefilter(left, params.pre_filter_cap),
                prefilter(right, params.pre_filter_cap),
            ),
        }
    }

    /// What the costs of the pair are computed from.
    pub(super) fn inputs<'a>(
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

/// What the cost of a row is computed from.
#[derive(Clone, Copy)]
pub(super) struct CostInputs<'a> {
    /// Prefiltered left and right image.
    filtered: (&'a [u8], &'a [u8]),
    /// Raw left and right image.
    raw: (&'a [u8], &'a [u8]),
    /// Census strings of the left and the right image.
    census: (&'a [u32], &'a [u32]),
    /// Width and height.
    pub(super) size: (usize, usize),
    /// Matcher settings.
    pub(super) params: &'a SgmParams,
}

/// Horizontally summed costs of row `y` into `dst` (`pix`: scratch for the per-pixel costs).
#[inline(always)]
pub(super) fn row_cost(inputs: &CostInputs<'_>, y: usize, pix: &mut [i16], dst: &mut [i16]) {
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

/// Adds bounded window costs (no overflow by validation).
#[inline(always)]
pub(super) fn add_i16(s: &mut [i16], l: &[i16]) {
    for (a, &b) in s.iter_mut().zip(l) {
        *a += b;
    }
}
