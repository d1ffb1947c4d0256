//! The whole locate path on a synthetic stereo scene with exact 3D truth: textured fruit-sized spheres at
//! 0.3 m before a textured wall, a 60 mm baseline (issue 6's bar: median 3D error <= 3 mm), rendered by
//! ray casting in both cameras; SGM, then the 3D point of each fruit's box.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly

use truss_core::{BBox, Intrinsics};
use truss_stereo::{GrayImage, SgmParams, box_centre_point, compute_disparity};

const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;
const FOCAL_PX: f64 = 600.0;
const BASELINE_M: f64 = 0.06;
const WALL_Z_M: f64 = 0.5;

/// Fruit: centre (camera frame, metres) and radius.
const FRUIT: [([f64; 3], f64); 8] = [
    ([-0.08, -0.05, 0.30], 0.025),
    ([0.00, -0.06, 0.29], 0.022),
    ([0.08, -0.04, 0.31], 0.028),
    ([-0.07, 0.05, 0.30], 0.024),
    ([0.02, 0.04, 0.28], 0.026),
    ([0.09, 0.06, 0.32], 0.020),
    ([-0.02, 0.00, 0.31], 0.018),
    ([0.05, -0.01, 0.30], 0.015),
];

/// A texture fixed to the surfaces: hashed noise on 1.5 mm cells, blended bilinearly so it is smooth at
/// pixel scale.
fn texture(p: [f64; 3]) -> f64 {
    const CELL_M: f64 = 0.0015;
    let hash = |i: i64, j: i64, k: i64| -> f64 {
        let mut z = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ (k as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
        z ^= z >> 31;
        z = z.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z ^= z >> 29;
        (z >> 40) as f64 / (1u64 << 24) as f64
    };
    let q = p.map(|v| v / CELL_M);
    let f = q.map(f64::floor);
    let t = [q[0] - f[0], q[1] - f[1], q[2] - f[2]];
    let (i, j, k) = (f[0] as i64, f[1] as i64, f[2] as i64);
    let mut v = 0.0;
    for (di, wi) in [(0, 1.0 - t[0]), (1, t[0])] {
        for (dj, wj) in [(0, 1.0 - t[1]), (1, t[1])] {
            for (dk, wk) in [(0, 1.0 - t[2]), (1, t[2])] {
                v += wi * wj * wk * hash(i + di, j + dj, k + dk);
            }
        }
    }
    40.0 + 180.0 * v
}

/// Nearest surface hit of the ray `origin + s·dir`: (distance parameter, point).
fn cast(origin: [f64; 3], dir: [f64; 3]) -> [f64; 3] {
    let mut best = (WALL_Z_M - origin[2]) / dir[2];
    for (c, r) in FRUIT {
        let oc = [origin[0] - c[0], origin[1] - c[1], origin[2] - c[2]];
        let b = oc[0] * dir[0] + oc[1] * dir[1] + oc[2] * dir[2];
        let cc = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - r * r;
        let aa = dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2];
        let disc = b * b - aa * cc;
        if disc >= 0.0 {
            let s = (-b - disc.sqrt()) / aa;
            if s > 0.0 && s < best {
                best = s;
            }
        }
    }
    [
        origin[0] + best * dir[0],
        origin[1] + best * dir[1],
        origin[2] + best * dir[2],
    ]
}

fn render(k: &Intrinsics, camera_x_m: f64) -> GrayImage {
    let mut data = Vec::with_capacity((WIDTH * HEIGHT) as usize);
    for v in 0..HEIGHT {
        for u in 0..WIDTH {
            let ray = k.ray(f64::from(u), f64::from(v));
            let p = cast([camera_x_m, 0.0, 0.0], ray);
            data.push(texture(p).round().clamp(0.0, 255.0) as u8);
        }
    }
    GrayImage::new(WIDTH, HEIGHT, data).unwrap()
}

#[test]
fn fruit_points_within_3_mm_at_0_3_m_with_60_mm_baseline() {
    let k = Intrinsics::centered(WIDTH, HEIGHT, FOCAL_PX, FOCAL_PX);
    let left = render(&k, 0.0);
    let right = render(&k, BASELINE_M);
    // Disparities: 72 px at the wall, up to about 130 px on the nearest fruit.
    let params = SgmParams {
        min_disparity: 48,
        num_disparities: 112,
        ..SgmParams::default()
    };
    let disp = compute_disparity(&left, &right, &params).unwrap();
    let mut errors_mm = Vec::new();
    for (c, r) in FRUIT {
        // The box a detector would give: the projected sphere's extent.
        let (u, v) = k.project(c).unwrap();
        let r_px = (FOCAL_PX * r / c[2]) as f32;
        let bbox = BBox::new(u as f32 - r_px, v as f32 - r_px, u as f32 + r_px, v as f32 + r_px);
        let p = box_centre_point(&disp, &k, BASELINE_M, &bbox).unwrap();
        // Truth: the fruit surface seen through the box centre.
        let (bu, bv) = bbox.center();
        let truth = cast([0.0, 0.0, 0.0], k.ray(f64::from(bu), f64::from(bv)));
        let e = ((p[0] - truth[0]).powi(2) + (p[1] - truth[1]).powi(2) + (p[2] - truth[2]).powi(2)).sqrt();
        errors_mm.push(1000.0 * e);
    }
    errors_mm.sort_by(f64::total_cmp);
    let median = errors_mm[errors_mm.len() / 2];
    eprintln!("3D errors (mm): {errors_mm:.2?}; median {median:.2}");
    assert!(median <= 3.0, "median 3D error {median} mm");
    assert!(
        errors_mm[errors_mm.len() - 1] <= 10.0,
        "worst 3D error {} mm",
        errors_mm[errors_mm.len() - 1]
    );
}
