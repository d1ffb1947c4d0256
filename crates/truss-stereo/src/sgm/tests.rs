//! The matcher end to end: known disparities, thread-count independence, refused settings.

use super::*;

/// A random-texture pair where the right image is the left shifted by a known disparity per region.
fn synthetic(w: usize, h: usize, disp: impl Fn(usize, usize) -> usize) -> (GrayImage, GrayImage) {
    let tex = |x: i64, y: i64| -> u8 {
        let mut z =
            (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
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
