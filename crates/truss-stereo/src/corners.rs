//! Chessboard inner-corner detection and sub-pixel refinement.
//!
//! The detector does not follow OpenCV's quad-based `findChessboardCorners`; it finds X-junctions directly:
//! 1. saddle response `Ixy² − Ixx·Iyy` of the Gaussian-smoothed image (positive only at saddles);
//! 2. non-maximum suppression, sub-pixel refinement ([`corner_subpix`], OpenCV's `cornerSubPix`), and an
//!    X-junction test (four alternating dark/bright sectors on a small circle);
//! 3. a lattice grown from a seed corner by linear extrapolation along grid lines, accepted only when it has
//!    exactly the board's `cols x rows` corners;
//! 4. OpenCV's ordering: row by row, `cols` corners per row, right-handed (next row clockwise from the row
//!    direction), and the first cell (between corners 0, 1, cols, cols+1) dark.

use std::collections::HashMap;

use crate::{GrayImage, StereoError};

/// Inner-corner count of a chessboard: corners per row and rows (OpenCV's `patternSize`, e.g. 9x6).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardSize {
    /// Inner corners per row.
    pub cols: usize,
    /// Rows of inner corners.
    pub rows: usize,
}

impl BoardSize {
    /// Parses `"9x6"`.
    ///
    /// # Errors
    /// [`StereoError::InvalidParameter`] for anything but two integers >= 2 around an `x`.
    pub fn parse(text: &str) -> Result<Self, StereoError> {
        let bad = || StereoError::InvalidParameter {
            name: "board",
            value: text.to_string(),
            reason: "expected COLSxROWS inner corners, both >= 2, e.g. 9x6",
        };
        let (c, r) = text.split_once(['x', 'X']).ok_or_else(bad)?;
        let cols: usize = c.trim().parse().map_err(|_| bad())?;
        let rows: usize = r.trim().parse().map_err(|_| bad())?;
        if cols < 2 || rows < 2 {
            return Err(bad());
        }
        Ok(Self { cols, rows })
    }

    /// Number of inner corners.
    #[must_use]
    pub fn count(&self) -> usize {
        self.cols * self.rows
    }

    /// Board-frame corner positions (z = 0), row by row, `square_m` apart.
    #[must_use]
    pub fn object_points(&self, square_m: f64) -> Vec<[f64; 3]> {
        let mut out = Vec::with_capacity(self.count());
        for r in 0..self.rows {
            for c in 0..self.cols {
                out.push([c as f64 * square_m, r as f64 * square_m, 0.0]);
            }
        }
        out
    }
}

/// Settings of the corner detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CornerParams {
    /// Half size of the `cornerSubPix` window: OpenCV's `winSize` (stereo_calib.cpp: 11, a 23x23 window).
    pub subpix_half_window: usize,
    /// `cornerSubPix` iteration limit (OpenCV sample: 30).
    pub subpix_max_iter: usize,
    /// `cornerSubPix` stop when the update is below this many pixels (OpenCV sample: 0.01).
    pub subpix_eps: f64,
    /// Gaussian sigma of the saddle response, pixels: about a tenth of the smallest square expected.
    pub smoothing_sigma: f64,
}

impl Default for CornerParams {
    fn default() -> Self {
        Self {
            subpix_half_window: 11,
            subpix_max_iter: 30,
            subpix_eps: 0.01,
            smoothing_sigma: 2.0,
        }
    }
}

/// `cornerSubPix` half window while detecting: small, so candidates do not drift onto neighbours.
const DETECTION_HALF_WINDOW: usize = 5;
/// Candidates weaker than this share of the strongest saddle response are ignored.
const MIN_RELATIVE_RESPONSE: f32 = 0.02;
/// Non-maximum suppression radius, pixels.
const NMS_RADIUS: i64 = 4;
/// Radius of the X-junction test circle, pixels (inside the smallest squares, outside the blur).
const XTEST_RADIUS_PX: f64 = 5.0;
/// Samples on the X-junction circle.
const XTEST_SAMPLES: usize = 24;
/// Minimum dark/bright contrast on the X-junction circle, gray levels.
const XTEST_MIN_CONTRAST: f64 = 20.0;
/// Largest mean difference between opposite circle samples, as a share of the contrast.
const XTEST_MAX_ASYMMETRY: f64 = 0.3;
/// Refined corners closer than this are one corner, pixels.
const DUPLICATE_PX: f64 = 2.0;
/// A predicted lattice position accepts the nearest candidate within this share of the local spacing.
const GROW_TOLERANCE: f64 = 0.35;
/// Extra lattice lines tolerated while growing (edge junctions that passed the X test), cut off later.
const LATTICE_SLACK: usize = 2;
/// Lattice corners outside the board window at least this share of the board's median saddle response
/// count as real corners of a larger board.
const STRONG_SHARE: f32 = 0.5;
/// Seeds tried (strongest first) before giving up.
const MAX_SEEDS: usize = 40;
/// Angle test for the seed's second axis: |cos| between the two first steps must be below this.
const SEED_MAX_ABS_COS: f64 = 0.6;

/// Finds the inner corners of a `board` chessboard, refined to sub-pixel accuracy, in OpenCV's order.
///
/// # Errors
/// [`StereoError::BoardNotFound`] when no lattice of exactly `board.cols x board.rows` corners is found; the
/// message says the largest lattice seen.
pub fn find_chessboard(
    img: &GrayImage,
    board: BoardSize,
    params: &CornerParams,
) -> Result<Vec<[f64; 2]>, StereoError> {
    let not_found = |reason: String| StereoError::BoardNotFound {
        expected_cols: board.cols,
        expected_rows: board.rows,
        reason,
    };
    // 1. Saddle response and its local maxima.
    let (w, h) = (img.width() as usize, img.height() as usize);
    let smooth = gaussian_blur(img, params.smoothing_sigma);
    let response = saddle_response(&smooth, w, h);
    let mut peaks = local_maxima(&response, w, h);
    // 2. Refine, deduplicate, keep X-junctions.
    let mut points: Vec<[f64; 2]> = peaks
        .iter()
        .map(|&(x, y, _)| [f64::from(x), f64::from(y)])
        .collect();
    corner_subpix(
        img,
        &mut points,
        DETECTION_HALF_WINDOW,
        params.subpix_max_iter,
        params.subpix_eps,
    );
    let mut kept: Vec<[f64; 2]> = Vec::new();
    let mut kept_order: Vec<f32> = Vec::new();
    for (p, peak) in points.iter().zip(peaks.drain(..)) {
        let dup = kept
            .iter()
            .any(|q| (q[0] - p[0]).hypot(q[1] - p[1]) < DUPLICATE_PX);
        if !dup && is_x_junction(&smooth, w, h, *p) {
            kept.push(*p);
            kept_order.push(peak.2);
        }
    }
    if kept.len() < board.count() {
        return Err(not_found(format!(
            "only {} chessboard-like corners in the image",
            kept.len()
        )));
    }
    // 3. Grow lattices from the strongest seeds; a lattice that picked up edge junctions too is cut down to
    //    the complete board-sized window with the strongest saddle response.
    let mut best = (0usize, 0usize, 0usize);
    for seed in 0..kept.len().min(MAX_SEEDS) {
        let Some(grid) = grow_lattice(&kept, seed, board) else {
            continue;
        };
        let (ni, nj) = extent(&grid);
        if grid.len() > best.2 {
            best = (ni, nj, grid.len());
        }
        if let Some(window) = best_window(&grid, &kept_order, board) {
            // Whole extra lines of X-junctions as strong as the board's mean a larger board than the one
            // asked for: never cut one out of it (weak edge junctions outside the window are fine).
            let mut strengths: Vec<f32> = window.values().map(|&k| kept_order[k]).collect();
            strengths.sort_by(f32::total_cmp);
            let typical = strengths[strengths.len() / 2];
            let strong_extra = grid
                .iter()
                .filter(|(c, k)| !window.contains_key(c) && kept_order[**k] >= STRONG_SHARE * typical)
                .count();
            if 2 * strong_extra >= board.cols.min(board.rows) {
                return Err(not_found(format!(
                    "the image shows a larger board: {} corners spanning {ni}x{nj}",
                    grid.len()
                )));
            }
            // 4. Order, then the final refinement with the caller's window.
            let mut corners = order(&window, &kept, board, &smooth, w, h);
            corner_subpix(
                img,
                &mut corners,
                params.subpix_half_window,
                params.subpix_max_iter,
                params.subpix_eps,
            );
            return Ok(corners);
        }
    }
    Err(not_found(format!(
        "the largest lattice found has {} corners spanning {}x{}",
        best.2, best.0, best.1
    )))
}

/// The complete `cols x rows` (or `rows x cols`) window of the lattice with the largest summed response.
fn best_window(
    grid: &HashMap<Cell, usize>,
    strength: &[f32],
    board: BoardSize,
) -> Option<HashMap<Cell, usize>> {
    let i0 = grid.keys().map(|c| c.0).min()?;
    let i1 = grid.keys().map(|c| c.0).max()?;
    let j0 = grid.keys().map(|c| c.1).min()?;
    let j1 = grid.keys().map(|c| c.1).max()?;
    let cols = i32::try_from(board.cols).ok()?;
    let rows = i32::try_from(board.rows).ok()?;
    let mut best: Option<(f32, HashMap<Cell, usize>)> = None;
    for (wi, wj) in [(cols, rows), (rows, cols)] {
        for si in i0..=i1 - wi + 1 {
            for sj in j0..=j1 - wj + 1 {
                let mut window = HashMap::new();
                let mut total = 0.0f32;
                for i in si..si + wi {
                    for j in sj..sj + wj {
                        if let Some(&k) = grid.get(&(i, j)) {
                            window.insert((i, j), k);
                            total += strength[k];
                        }
                    }
                }
                if window.len() == board.count() && best.as_ref().is_none_or(|b| total > b.0) {
                    best = Some((total, window));
                }
            }
        }
    }
    best.map(|b| b.1)
}

/// OpenCV's `cornerSubPix`: moves each corner to the point where the image gradients in a
/// `(2·half_window+1)²` Gaussian-weighted window are orthogonal to the offsets from it.
pub fn corner_subpix(
    img: &GrayImage,
    corners: &mut [[f64; 2]],
    half_window: usize,
    max_iter: usize,
    eps: f64,
) {
    let win = half_window as i64;
    let side = 2 * half_window + 1;
    // Window weights exp(-(x² + y²) / win²), as OpenCV's mask.
    let coeff = 1.0 / (win * win).max(1) as f64;
    let weights: Vec<f64> = (-win..=win)
        .flat_map(|y| (-win..=win).map(move |x| (-((x * x + y * y) as f64) * coeff).exp()))
        .collect();
    let sub_side = side + 2;
    let mut sub = vec![0.0f64; sub_side * sub_side];
    for corner in corners.iter_mut() {
        let start = *corner;
        let mut c = start;
        for _ in 0..max_iter.max(1) {
            // 1. Bilinear sub-window centred on c (getRectSubPix), one pixel wider on each side.
            let origin = [c[0] - (win + 1) as f64, c[1] - (win + 1) as f64];
            for (k, row) in sub.chunks_exact_mut(sub_side).enumerate() {
                for (l, v) in row.iter_mut().enumerate() {
                    let (x, y) = (origin[0] + l as f64, origin[1] + k as f64);
                    *v = img.bilinear(x, y);
                }
            }
            // 2. Normal equations of the gradient-orthogonality condition.
            let (mut a, mut b, mut cc, mut bb1, mut bb2) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for i in 0..side {
                let py = (i as i64 - win) as f64;
                for j in 0..side {
                    let px = (j as i64 - win) as f64;
                    let m = weights[i * side + j];
                    let gx = sub[(i + 1) * sub_side + j + 2] - sub[(i + 1) * sub_side + j];
                    let gy = sub[(i + 2) * sub_side + j + 1] - sub[i * sub_side + j + 1];
                    let (gxx, gxy, gyy) = (gx * gx * m, gx * gy * m, gy * gy * m);
                    a += gxx;
                    b += gxy;
                    cc += gyy;
                    bb1 += gxx * px + gxy * py;
                    bb2 += gxy * px + gyy * py;
                }
            }
            // 3. Solve and step.
            let det = a * cc - b * b;
            if det.abs() <= f64::EPSILON * f64::EPSILON {
                break;
            }
            let s = 1.0 / det;
            let next = [c[0] + s * (cc * bb1 - b * bb2), c[1] + s * (a * bb2 - b * bb1)];
            let step2 = (next[0] - c[0]).powi(2) + (next[1] - c[1]).powi(2);
            c = next;
            let outside =
                c[0] < 0.0 || c[1] < 0.0 || c[0] >= f64::from(img.width()) || c[1] >= f64::from(img.height());
            if outside || step2 <= eps * eps {
                break;
            }
        }
        // 4. A corner that ran out of its window is left where it was (as OpenCV).
        let limit = win as f64;
        if (c[0] - start[0]).abs() > limit
            || (c[1] - start[1]).abs() > limit
            || !c[0].is_finite()
            || !c[1].is_finite()
        {
            c = start;
        }
        *corner = c;
    }
}

/// Separable Gaussian blur to f32, replicated borders.
fn gaussian_blur(img: &GrayImage, sigma: f64) -> Vec<f32> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let r = (3.0 * sigma).ceil().max(1.0) as usize;
    let kernel: Vec<f32> = {
        let k: Vec<f64> = (0..=2 * r)
            .map(|i| (-((i as f64 - r as f64).powi(2)) / (2.0 * sigma * sigma)).exp())
            .collect();
        let sum: f64 = k.iter().sum();
        k.iter().map(|v| (v / sum) as f32).collect()
    };
    let src = img.as_bytes();
    let mut tmp = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (i, k) in kernel.iter().enumerate() {
                let xx = (x + i).saturating_sub(r).min(w - 1);
                acc += k * f32::from(src[y * w + xx]);
            }
            tmp[y * w + x] = acc;
        }
    }
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (i, k) in kernel.iter().enumerate() {
                let yy = (y + i).saturating_sub(r).min(h - 1);
                acc += k * tmp[yy * w + x];
            }
            out[y * w + x] = acc;
        }
    }
    out
}

/// `Ixy² − Ixx·Iyy` by central differences; zero on the one-pixel border.
fn saddle_response(s: &[f32], w: usize, h: usize) -> Vec<f32> {
    let mut r = vec![0.0f32; w * h];
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let i = y * w + x;
            let ixx = s[i - 1] - 2.0 * s[i] + s[i + 1];
            let iyy = s[i - w] - 2.0 * s[i] + s[i + w];
            let ixy = (s[i + w + 1] - s[i + w - 1] - s[i - w + 1] + s[i - w - 1]) / 4.0;
            r[i] = (ixy * ixy - ixx * iyy).max(0.0);
        }
    }
    r
}

/// Strict local maxima above [`MIN_RELATIVE_RESPONSE`] of the peak, strongest first.
fn local_maxima(r: &[f32], w: usize, h: usize) -> Vec<(u32, u32, f32)> {
    let max = r.iter().copied().fold(0.0f32, f32::max);
    let threshold = max * MIN_RELATIVE_RESPONSE;
    let mut out = Vec::new();
    let (wi, hi) = (w as i64, h as i64);
    for y in NMS_RADIUS..hi - NMS_RADIUS {
        for x in NMS_RADIUS..wi - NMS_RADIUS {
            let v = r[(y * wi + x) as usize];
            if v <= threshold || v <= 0.0 {
                continue;
            }
            let mut is_max = true;
            'win: for dy in -NMS_RADIUS..=NMS_RADIUS {
                for dx in -NMS_RADIUS..=NMS_RADIUS {
                    let u = r[((y + dy) * wi + x + dx) as usize];
                    // Ties broken by scan order so a plateau yields one maximum.
                    if u > v || (u == v && (dy, dx) < (0, 0)) {
                        is_max = false;
                        break 'win;
                    }
                }
            }
            if is_max {
                out.push((x as u32, y as u32, v));
            }
        }
    }
    out.sort_by(|a, b| b.2.total_cmp(&a.2));
    out
}

/// Bilinear sample of a float image, clamped.
fn sample(s: &[f32], w: usize, h: usize, x: f64, y: f64) -> f64 {
    let (xm, ym) = ((w - 1) as f64, (h - 1) as f64);
    let (x, y) = (x.clamp(0.0, xm), y.clamp(0.0, ym));
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let p = |xx: usize, yy: usize| f64::from(s[yy * w + xx]);
    (1.0 - fy) * ((1.0 - fx) * p(x0, y0) + fx * p(x1, y0)) + fy * ((1.0 - fx) * p(x0, y1) + fx * p(x1, y1))
}

/// Four alternating dark / bright sectors around `p` with enough contrast.
fn is_x_junction(s: &[f32], w: usize, h: usize, p: [f64; 2]) -> bool {
    let values: Vec<f64> = (0..XTEST_SAMPLES)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / XTEST_SAMPLES as f64;
            sample(
                s,
                w,
                h,
                p[0] + XTEST_RADIUS_PX * a.cos(),
                p[1] + XTEST_RADIUS_PX * a.sin(),
            )
        })
        .collect();
    let (lo, hi) = values
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    if hi - lo < XTEST_MIN_CONTRAST {
        return false;
    }
    // Point symmetry: an X-junction looks the same turned by 180 degrees and inverted turned by 90; a
    // T-junction on the board's edge does not.
    let half = XTEST_SAMPLES / 2;
    let quarter = XTEST_SAMPLES / 4;
    let n = XTEST_SAMPLES as f64;
    let opposite = (0..XTEST_SAMPLES)
        .map(|k| (values[k] - values[(k + half) % XTEST_SAMPLES]).abs())
        .sum::<f64>()
        / n;
    let turned = (0..XTEST_SAMPLES)
        .map(|k| (values[k] - values[(k + quarter) % XTEST_SAMPLES]).abs())
        .sum::<f64>()
        / n;
    if opposite > XTEST_MAX_ASYMMETRY * (hi - lo) || turned < 2.0 * opposite {
        return false;
    }
    let mid = (lo + hi) / 2.0;
    let changes = (0..XTEST_SAMPLES)
        .filter(|&k| (values[k] > mid) != (values[(k + 1) % XTEST_SAMPLES] > mid))
        .count();
    changes == 4
}

type Cell = (i32, i32);

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Grows a lattice of candidate indices from `seed`; `None` when the seed has no two grid neighbours or
/// the lattice outgrows the board.
fn grow_lattice(points: &[[f64; 2]], seed: usize, board: BoardSize) -> Option<HashMap<Cell, usize>> {
    let p0 = points[seed];
    // 1. The seed's two axis neighbours: the nearest point, then the nearest one off that line.
    let mut by_dist: Vec<usize> = (0..points.len()).filter(|&i| i != seed).collect();
    by_dist.sort_by(|&a, &b| dist(points[a], p0).total_cmp(&dist(points[b], p0)));
    let &first = by_dist.first()?;
    let u = [points[first][0] - p0[0], points[first][1] - p0[1]];
    let nu = u[0].hypot(u[1]);
    let second = by_dist.iter().copied().skip(1).find(|&i| {
        let v = [points[i][0] - p0[0], points[i][1] - p0[1]];
        let nv = v[0].hypot(v[1]);
        nv < 2.0 * nu && ((u[0] * v[0] + u[1] * v[1]) / (nu * nv)).abs() < SEED_MAX_ABS_COS
    })?;
    let mut grid: HashMap<Cell, usize> = HashMap::new();
    let mut used = vec![false; points.len()];
    for (cell, i) in [((0, 0), seed), ((1, 0), first), ((0, 1), second)] {
        grid.insert(cell, i);
        used[i] = true;
    }
    // 2. Repeatedly fill frontier cells whose position can be predicted from filled neighbours.
    let max_extent = i32::try_from(board.cols.max(board.rows) + LATTICE_SLACK).ok()?;
    let dirs: [Cell; 4] = [(1, 0), (-1, 0), (0, 1), (0, -1)];
    loop {
        let mut frontier: Vec<Cell> = grid
            .keys()
            .flat_map(|&(i, j)| dirs.iter().map(move |&(di, dj)| (i + di, j + dj)))
            .filter(|c| !grid.contains_key(c))
            .collect();
        frontier.sort_unstable();
        frontier.dedup();
        let mut added = false;
        for c in frontier {
            let Some((pred, spacing)) = predict(&grid, points, c) else {
                continue;
            };
            let nearest = (0..points.len())
                .filter(|&i| !used[i])
                .min_by(|&a, &b| dist(points[a], pred).total_cmp(&dist(points[b], pred)));
            let Some(n) = nearest else { continue };
            if dist(points[n], pred) < GROW_TOLERANCE * spacing {
                grid.insert(c, n);
                used[n] = true;
                added = true;
                let (ni, nj) = extent(&grid);
                if i32::try_from(ni.max(nj)).ok()? > max_extent {
                    return None;
                }
            }
        }
        if !added {
            return Some(grid);
        }
    }
}

/// Predicted position of `c` and the local grid spacing: the mean of linear extrapolations along grid lines,
/// else of parallelogram completions.
fn predict(grid: &HashMap<Cell, usize>, points: &[[f64; 2]], c: Cell) -> Option<([f64; 2], f64)> {
    let at = |cell: Cell| grid.get(&cell).map(|&i| points[i]);
    let dirs: [Cell; 4] = [(1, 0), (-1, 0), (0, 1), (0, -1)];
    let mut preds = Vec::new();
    for &(di, dj) in &dirs {
        if let (Some(a), Some(b)) = (at((c.0 - di, c.1 - dj)), at((c.0 - 2 * di, c.1 - 2 * dj))) {
            preds.push(([2.0 * a[0] - b[0], 2.0 * a[1] - b[1]], dist(a, b)));
        }
    }
    if preds.is_empty() {
        for &(di, dj) in &dirs {
            for &(ei, ej) in &dirs {
                if di * ei + dj * ej != 0 {
                    continue;
                }
                let a = at((c.0 - di, c.1 - dj));
                let b = at((c.0 + ei, c.1 + ej));
                let d = at((c.0 - di + ei, c.1 - dj + ej));
                if let (Some(a), Some(b), Some(d)) = (a, b, d) {
                    preds.push((
                        [a[0] + b[0] - d[0], a[1] + b[1] - d[1]],
                        dist(a, d).min(dist(b, d)),
                    ));
                }
            }
        }
    }
    if preds.is_empty() {
        return None;
    }
    let n = preds.len() as f64;
    let x = preds.iter().map(|p| p.0[0]).sum::<f64>() / n;
    let y = preds.iter().map(|p| p.0[1]).sum::<f64>() / n;
    let s = preds.iter().map(|p| p.1).sum::<f64>() / n;
    Some(([x, y], s))
}

/// Number of distinct i and j values of the lattice.
fn extent(grid: &HashMap<Cell, usize>) -> (usize, usize) {
    let (mut i0, mut i1, mut j0, mut j1) = (i32::MAX, i32::MIN, i32::MAX, i32::MIN);
    for &(i, j) in grid.keys() {
        i0 = i0.min(i);
        i1 = i1.max(i);
        j0 = j0.min(j);
        j1 = j1.max(j);
    }
    ((i1 - i0 + 1) as usize, (j1 - j0 + 1) as usize)
}

/// OpenCV's corner order for a complete lattice (see the module docs, step 4).
fn order(
    grid: &HashMap<Cell, usize>,
    points: &[[f64; 2]],
    board: BoardSize,
    smooth: &[f32],
    w: usize,
    h: usize,
) -> Vec<[f64; 2]> {
    let i0 = grid.keys().map(|c| c.0).min().unwrap_or(0);
    let j0 = grid.keys().map(|c| c.1).min().unwrap_or(0);
    let (ni, _) = extent(grid);
    let transpose = ni != board.cols;
    let mut out = vec![[0.0; 2]; board.count()];
    for (&(i, j), &k) in grid {
        let (a, b) = ((i - i0) as usize, (j - j0) as usize);
        let (col, row) = if transpose { (b, a) } else { (a, b) };
        out[row * board.cols + col] = points[k];
    }
    let cols = board.cols;
    // Right-handed: the next row lies clockwise (image y down) from the row direction.
    let a = [out[1][0] - out[0][0], out[1][1] - out[0][1]];
    let b = [out[cols][0] - out[0][0], out[cols][1] - out[0][1]];
    if a[0] * b[1] - a[1] * b[0] < 0.0 {
        let mut flipped = out.clone();
        for r in 0..board.rows {
            flipped[r * cols..(r + 1) * cols]
                .copy_from_slice(&out[(board.rows - 1 - r) * cols..(board.rows - r) * cols]);
        }
        out = flipped;
    }
    // The first cell is dark: otherwise turn the board by 180 degrees (reverse).
    let cell_centre = |k: usize| {
        let q = [out[k], out[k + 1], out[k + cols], out[k + cols + 1]];
        let x = q.iter().map(|p| p[0]).sum::<f64>() / 4.0;
        let y = q.iter().map(|p| p[1]).sum::<f64>() / 4.0;
        sample(smooth, w, h, x, y)
    };
    let last = (board.rows - 2) * cols + cols - 2;
    if cell_centre(0) > cell_centre(last) {
        out.reverse();
    }
    out
}
