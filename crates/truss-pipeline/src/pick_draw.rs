//! The annotated frames of `truss pick`: pedicel masks, keypoints, the P1–P2–bottom triangle, the growth
//! arrow, the seed's picking point and truss's cut point.

use truss_core::{RgbImage, TomatoKeypoint};
use truss_pick::{FruitPick, PedicelMask, PickStatus};

/// Colour of a pickable fruit's drawing.
const PICKABLE: [u8; 3] = [40, 230, 60];
/// Colour of a fruit that cannot be picked.
const NOT_PICKABLE: [u8; 3] = [255, 150, 0];
/// Colour of P1, P2 and the triangle.
const CALYX: [u8; 3] = [0, 200, 255];
/// Colour of the pedicel masks' tint.
const PEDICEL_TINT: [u8; 3] = [255, 0, 255];
/// Colour of truss's cut point.
const CUT: [u8; 3] = [255, 30, 30];
/// Colour of the seed's picking point P.
const SEED_P: [u8; 3] = [255, 255, 0];
/// Keypoint dots' radius as a share of the fruit box's longer side, and its bounds in pixels: small enough
/// that the five dots of a far fruit stay apart, large enough to see on a close-up.
const DOT_SHARE: f64 = 0.04;
/// See [`DOT_SHARE`].
const DOT_PX: (f64, f64) = (1.5, 5.0);
/// The growth arrow's length in fruit radii (from the centre, past P3).
const ARROW_RADII: f64 = 1.6;

/// Draws one frame's picks: the pedicel masks tinted, each fruit's keypoints, the P1–P2–bottom triangle,
/// the growth arrow (truss's q1 from the fruit's centre; the seed's bottom-to-P3 where truss's is
/// missing), the seed's P (yellow) and truss's cut point (red), in green for pickable fruit and orange
/// otherwise.
pub fn annotate(
    img: &mut RgbImage,
    k: &truss_core::Intrinsics,
    picks: &[FruitPick],
    pedicels: &[PedicelMask],
) {
    for m in pedicels {
        for (x, y) in m.pixels(img.width(), img.height()) {
            blend(img, x, y, PEDICEL_TINT);
        }
    }
    for p in picks {
        let colour = if p.status == PickStatus::Pickable {
            PICKABLE
        } else {
            NOT_PICKABLE
        };
        // The fruit's size in the image: its keypoints' extent (the outline's axes).
        let (xs, ys) = (p.keypoints.map(|q| q.x), p.keypoints.map(|q| q.y));
        let extent = |v: [f64; truss_core::TOMATO_KEYPOINTS]| {
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                - v.iter().copied().fold(f64::INFINITY, f64::min)
        };
        let size = extent(xs).max(extent(ys));
        let r = (DOT_SHARE * size).clamp(DOT_PX.0, DOT_PX.1);
        let at = |kp: TomatoKeypoint| {
            let q = p.keypoints[kp.index()];
            [q.x, q.y]
        };
        let (p1, p2, bottom) = (
            at(TomatoKeypoint::P1),
            at(TomatoKeypoint::P2),
            at(TomatoKeypoint::Bottom),
        );
        for (a, b) in [(p1, p2), (p2, bottom), (bottom, p1)] {
            draw_line(img, a, b, CALYX);
        }
        // The growth arrow.
        let arrow = match (p.camera.centre_m, p.camera.q1) {
            (Some(c), Some(q)) => {
                let r = (at(TomatoKeypoint::Left)[0] - at(TomatoKeypoint::Right)[0])
                    .hypot(at(TomatoKeypoint::Left)[1] - at(TomatoKeypoint::Right)[1])
                    / 2.0
                    * c[2]
                    / k.fx.max(f64::MIN_POSITIVE);
                let tip = [0, 1, 2].map(|i| c[i] + ARROW_RADII * r * q[i]);
                k.project(c)
                    .zip(k.project(tip))
                    .map(|(a, b)| ([a.0, a.1], [b.0, b.1]))
            }
            _ => Some((bottom, p.p3_px)),
        };
        if let Some((a, b)) = arrow {
            draw_arrow(img, a, b, colour);
        }
        for (i, q) in p.keypoints.iter().enumerate() {
            let c = if i < 2 { CALYX } else { colour };
            dot(img, q.x, q.y, r, c);
        }
        if let Some(pp) = p.p_px {
            dot(img, pp[0], pp[1], r, SEED_P);
        }
        if let Some((u, v)) = p.camera.cut_m.and_then(|c| k.project(c)) {
            dot(img, u, v, r + 1.0, CUT);
        }
    }
}

/// A filled dot of radius `r` with a one-pixel black rim.
fn dot(img: &mut RgbImage, u: f64, v: f64, r: f64, colour: [u8; 3]) {
    if !(u.is_finite() && v.is_finite()) {
        return;
    }
    let reach = (r + 1.0).ceil() as i64;
    for dy in -reach..=reach {
        for dx in -reach..=reach {
            let (x, y) = (u.round() + dx as f64, v.round() + dy as f64);
            let d = (x - u).hypot(y - v);
            if d <= r {
                set(img, x, y, colour);
            } else if d <= r + 1.0 {
                set(img, x, y, [0, 0, 0]);
            }
        }
    }
}

/// Blends `colour` half over pixel (x, y).
fn blend(img: &mut RgbImage, x: u32, y: u32, colour: [u8; 3]) {
    let i = (y as usize * img.width() as usize + x as usize) * 3;
    if let Some(p) = img.as_bytes_mut().get_mut(i..i + 3) {
        for c in 0..3 {
            p[c] = ((u16::from(p[c]) + u16::from(colour[c])) / 2) as u8;
        }
    }
}

/// Sets pixel (x, y) when it lies in the image.
fn set(img: &mut RgbImage, x: f64, y: f64, colour: [u8; 3]) {
    let (xi, yi) = (x.round(), y.round());
    if xi < 0.0 || yi < 0.0 || xi >= f64::from(img.width()) || yi >= f64::from(img.height()) {
        return;
    }
    let i = (yi as usize * img.width() as usize + xi as usize) * 3;
    if let Some(p) = img.as_bytes_mut().get_mut(i..i + 3) {
        p.copy_from_slice(&colour);
    }
}

/// The part of the segment `a`–`b` inside the box `[lo, hi]²` per axis (Liang–Barsky), if any.
fn clip(a: [f64; 2], b: [f64; 2], hi: [f64; 2]) -> Option<([f64; 2], [f64; 2])> {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let d = [b[0] - a[0], b[1] - a[1]];
    for axis in 0..2 {
        for (p, q) in [(-d[axis], a[axis] + 1.0), (d[axis], hi[axis] - a[axis])] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
                continue;
            }
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then(|| {
        let at = |t: f64| [a[0] + t * d[0], a[1] + t * d[1]];
        (at(t0), at(t1))
    })
}

/// A 2 px line from `a` to `b`, clipped to the image.
fn draw_line(img: &mut RgbImage, a: [f64; 2], b: [f64; 2], colour: [u8; 3]) {
    if !(a.iter().chain(&b).all(|v| v.is_finite())) {
        return;
    }
    let hi = [f64::from(img.width()), f64::from(img.height())];
    let Some((a, b)) = clip(a, b, hi) else { return };
    let len = (b[0] - a[0]).hypot(b[1] - a[1]);
    let steps = len.max(1.0).ceil() as usize;
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let (x, y) = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]));
        set(img, x, y, colour);
        set(img, x + 1.0, y, colour);
        set(img, x, y + 1.0, colour);
    }
}

/// An arrow from `a` to `b` with a head of two short strokes.
fn draw_arrow(img: &mut RgbImage, a: [f64; 2], b: [f64; 2], colour: [u8; 3]) {
    draw_line(img, a, b, colour);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy);
    if !(len > 0.0 && len.is_finite()) {
        return;
    }
    let head = (0.3 * len).min(12.0);
    let (ux, uy) = (dx / len, dy / len);
    for side in [-1.0, 1.0] {
        // 30 degrees off the shaft: cos 30 = 0.866, sin 30 = 0.5.
        let (hx, hy) = (-ux * 0.866 - side * uy * 0.5, -uy * 0.866 + side * ux * 0.5);
        draw_line(img, b, [b[0] + head * hx, b[1] + head * hy], colour);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_outside_the_image_are_clipped() {
        let mut img = RgbImage::black(8, 8);
        draw_arrow(&mut img, [-100.0, 4.0], [1e9, 4.0], [255, 0, 0]);
        draw_line(&mut img, [f64::NAN, 0.0], [3.0, 3.0], [255, 0, 0]);
        // Row 4 is drawn across the image.
        assert!((0..8).all(|x| img.get(x, 4) == Some([255, 0, 0])));
        assert_eq!(img.get(0, 0), Some([0, 0, 0]));
    }
}
