//! sRGB ↔ CIELAB (D65) conversion, as used by the ripeness index of seed 000 (eq. 5) and seed 003.

/// A CIELAB colour: lightness `l` in `[0, 100]`, green–red `a`, blue–yellow `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lab {
    /// Lightness L*.
    pub l: f64,
    /// Green (−) to red (+) a*.
    pub a: f64,
    /// Blue (−) to yellow (+) b*.
    pub b: f64,
}

/// D65 reference white in XYZ (2° observer), the white point of sRGB.
const WHITE_D65: [f64; 3] = [0.950_47, 1.0, 1.088_83];
/// CIE ε = (6/29)³: below it the Lab cube root is replaced by a line.
const LAB_EPSILON: f64 = 216.0 / 24_389.0;
/// CIE κ = (29/3)³, the slope of that line.
const LAB_KAPPA: f64 = 24_389.0 / 27.0;
/// Linear sRGB → XYZ (IEC 61966-2-1, D65).
const XYZ_FROM_LINEAR: [[f64; 3]; 3] = [
    [0.412_456_4, 0.357_576_1, 0.180_437_5],
    [0.212_672_9, 0.715_152_2, 0.072_175_0],
    [0.019_333_9, 0.119_192_0, 0.950_304_1],
];
/// XYZ → linear sRGB, the inverse of [`XYZ_FROM_LINEAR`].
const LINEAR_FROM_XYZ: [[f64; 3]; 3] = [
    [3.240_454_2, -1.537_138_5, -0.498_531_4],
    [-0.969_266_0, 1.876_010_8, 0.041_556_0],
    [0.055_643_4, -0.204_025_9, 1.057_225_2],
];

/// sRGB transfer function: an encoded value in `[0, 1]` to linear light.
#[must_use]
pub fn linear_from_srgb(c: f64) -> f64 {
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Inverse sRGB transfer function: linear light in `[0, 1]` to an encoded value.
#[must_use]
pub fn srgb_from_linear(c: f64) -> f64 {
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

fn mul(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// Seed 000's ripeness index of a colour, eq. 5: k = (R + a*) / G (un-normalised; G floored at 1 so a
/// colour without green stays finite).
#[must_use]
pub fn ripeness_k(rgb: [u8; 3]) -> f64 {
    (f64::from(rgb[0]) + lab_from_srgb(rgb).a) / f64::from(rgb[1]).max(1.0)
}

/// Seed 000's eq. 5 on a fruit box: k of the mean colour of the box's central half (the pixels wholly inside
/// the half-size box at the same centre, every second row and column, the mean truncated to 8 bits), where
/// the fruit's own skin dominates over background and neighbours. `None` when the central half holds no
/// pixel of the image.
#[must_use]
pub fn box_ripeness_k(rgb: &crate::RgbImage, bbox: &crate::BBox) -> Option<f64> {
    let (cx, cy) = bbox.center();
    let inner = crate::BBox::from_cxcywh(cx, cy, bbox.width() / 2.0, bbox.height() / 2.0)
        .clipped(rgb.width(), rgb.height())?;
    let (x0, x1, y0, y1) = (
        (inner.x1 + 0.5).ceil().max(0.0) as u32,
        (inner.x2 - 0.5).floor().max(0.0) as u32,
        (inner.y1 + 0.5).ceil().max(0.0) as u32,
        (inner.y2 - 0.5).floor().max(0.0) as u32,
    );
    let (mut sum, mut n) = ([0u64; 3], 0u64);
    for y in (y0..=y1).step_by(2) {
        for x in (x0..=x1).step_by(2) {
            if let Some(p) = rgb.get(x, y) {
                for c in 0..3 {
                    sum[c] += u64::from(p[c]);
                }
                n += 1;
            }
        }
    }
    if n == 0 {
        return None;
    }
    let mean = sum.map(|s| (s / n) as u8);
    Some(ripeness_k(mean))
}

/// CIELAB of an 8-bit sRGB colour (D65 white).
#[must_use]
pub fn lab_from_srgb(rgb: [u8; 3]) -> Lab {
    let linear = rgb.map(|c| linear_from_srgb(f64::from(c) / 255.0));
    let xyz = mul(&XYZ_FROM_LINEAR, linear);
    let f = |t: f64| {
        if t > LAB_EPSILON {
            t.cbrt()
        } else {
            (LAB_KAPPA * t + 16.0) / 116.0
        }
    };
    let [fx, fy, fz] = [
        f(xyz[0] / WHITE_D65[0]),
        f(xyz[1] / WHITE_D65[1]),
        f(xyz[2] / WHITE_D65[2]),
    ];
    Lab {
        l: 116.0 * fy - 16.0,
        a: 500.0 * (fx - fy),
        b: 200.0 * (fy - fz),
    }
}

/// The 8-bit sRGB colour of a CIELAB value (D65 white), clamped to the sRGB gamut.
#[must_use]
pub fn srgb_from_lab(lab: Lab) -> [u8; 3] {
    let fy = (lab.l + 16.0) / 116.0;
    let fx = fy + lab.a / 500.0;
    let fz = fy - lab.b / 200.0;
    let finv = |f: f64| {
        let t = f * f * f;
        if t > LAB_EPSILON {
            t
        } else {
            (116.0 * f - 16.0) / LAB_KAPPA
        }
    };
    let xyz = [
        finv(fx) * WHITE_D65[0],
        finv(fy) * WHITE_D65[1],
        finv(fz) * WHITE_D65[2],
    ];
    mul(&LINEAR_FROM_XYZ, xyz).map(|c| {
        (srgb_from_linear(c.clamp(0.0, 1.0)) * 255.0)
            .round()
            .clamp(0.0, 255.0) as u8
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Published CIELAB values of sRGB colours (D65, 2°), as tabulated by Bruce Lindbloom's colour
    /// calculator and the CSS Color 4 reference code.
    const REFERENCE: [([u8; 3], [f64; 3]); 6] = [
        ([255, 255, 255], [100.0, 0.0, 0.0]),
        ([0, 0, 0], [0.0, 0.0, 0.0]),
        ([255, 0, 0], [53.2408, 80.0925, 67.2032]),
        ([0, 255, 0], [87.7347, -86.1827, 83.1793]),
        ([0, 0, 255], [32.2970, 79.1875, -107.8602]),
        ([128, 128, 128], [53.5850, 0.0, 0.0]),
    ];

    #[test]
    fn lab_matches_published_values() {
        for (rgb, [l, a, b]) in REFERENCE {
            let lab = lab_from_srgb(rgb);
            assert!(
                (lab.l - l).abs() < 0.01 && (lab.a - a).abs() < 0.01 && (lab.b - b).abs() < 0.01,
                "{rgb:?} -> {lab:?}, expected {l} {a} {b}"
            );
        }
    }

    #[test]
    fn lab_round_trip_is_exact_on_8_bit_colours() {
        for r in (0..=255).step_by(15) {
            for g in (0..=255).step_by(15) {
                for b in (0..=255).step_by(15) {
                    let rgb = [r as u8, g as u8, b as u8];
                    assert_eq!(srgb_from_lab(lab_from_srgb(rgb)), rgb);
                }
            }
        }
    }

    #[test]
    fn transfer_function_round_trip() {
        for i in 0..=100 {
            let c = f64::from(i) / 100.0;
            assert!((srgb_from_linear(linear_from_srgb(c)) - c).abs() < 1e-12);
        }
    }
}
