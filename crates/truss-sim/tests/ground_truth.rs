//! The simulator against its own exact scene, checked with geometry computed here independently of the
//! renderer: ray–spheroid depth, tangent-plane projections of spheroids, and the robot's true path.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use std::path::{Path, PathBuf};

use truss_core::Intrinsics;
use truss_io::{FrameSource, RunReader};
use truss_sim::render::DEPTH_NOISE_PER_M;
use truss_sim::scene::{Kind, label};
use truss_sim::{
    BOUNDED_NORMAL_MAX, LightingPreset, MATURE_RIPENESS, OdometryNoise, Preset, SimConfig, Simulation,
};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("truss-sim-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A fruit's spheroid in a camera frame, f64: centre, unit axis, polar and equatorial semi-axes.
struct Spheroid {
    c: [f64; 3],
    a: [f64; 3],
    p: f64,
    e: f64,
}

impl Spheroid {
    /// Fruit `i` seen from the camera at `camera` (track frame).
    fn of(scene: &truss_sim::Scene, i: usize, camera: [f64; 3]) -> Self {
        let g = scene.fruit(i);
        Self {
            c: [0, 1, 2].map(|k| g.center[k] - camera[k]),
            a: g.axis,
            p: g.polar_radius_m,
            e: g.equatorial_radius_m,
        }
    }

    /// The shape matrix `A = e² I + (p² - e²) a aᵀ` (the spheroid is `(x - c)ᵀ A⁻¹ (x - c) = 1`).
    fn shape(&self, i: usize, j: usize) -> f64 {
        let id = if i == j { 1.0 } else { 0.0 };
        self.e * self.e * id + (self.p * self.p - self.e * self.e) * self.a[i] * self.a[j]
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Depth (z) where the ray through pixel `(u, v)` first meets a spheroid, in f64: with `w = t d - c`,
/// `|w|²/e² + k (w·a)² = 1`, `k = 1/p² - 1/e²`.
fn ray_spheroid_z(k: &Intrinsics, u: f64, v: f64, s: &Spheroid) -> Option<f64> {
    let d = [(u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0];
    let (ie2, kk) = (1.0 / (s.e * s.e), 1.0 / (s.p * s.p) - 1.0 / (s.e * s.e));
    let (da, ca) = (dot(d, s.a), dot(s.c, s.a));
    let a = dot(d, d) * ie2 + kk * da * da;
    let b = dot(d, s.c) * ie2 + kk * da * ca;
    let cc = dot(s.c, s.c) * ie2 + kk * ca * ca - 1.0;
    let disc = b * b - a * cc;
    (disc >= 0.0).then(|| (b - disc.sqrt()) / a)
}

/// Exact pixel extent `(u_min, u_max, v_min, v_max)` of a spheroid's image: the planes through the camera's
/// y axis (for u) and x axis (for v) tangent to it. The plane `x = t z` (normal `n = (1, 0, -t)`) is tangent
/// where `(n·c)² = nᵀ A n`, a quadratic in `t`.
fn spheroid_extent(k: &Intrinsics, s: &Spheroid) -> (f64, f64, f64, f64) {
    let along = |i: usize, f: f64, centre: f64| {
        let (ci, cz) = (s.c[i], s.c[2]);
        let qa = cz * cz - s.shape(2, 2);
        let qb = ci * cz - s.shape(i, 2);
        let qc = ci * ci - s.shape(i, i);
        let r = (qb * qb - qa * qc).sqrt();
        let (t0, t1) = ((qb - r) / qa, (qb + r) / qa);
        (centre + f * t0.min(t1), centre + f * t0.max(t1))
    };
    let (u0, u1) = along(0, k.fx, k.cx);
    let (v0, v1) = along(1, k.fy, k.cy);
    (u0, u1, v0, v1)
}

fn sim(seed: u64, lighting: LightingPreset, length_m: f64) -> Simulation {
    let mut c = SimConfig::preset(Preset::RowShort, seed);
    c.lighting = lighting;
    c.length_m = length_m;
    Simulation::new(c).unwrap()
}

#[test]
fn unoccluded_fruit_centres_show_their_colour_class_and_surface_depth() {
    let (mut colour_checked, mut depth_checked, mut depth_valid, mut background_checked) = (0, 0, 0, 0);
    for (seed, lighting) in [
        (11, LightingPreset::Morning),
        (12, LightingPreset::Noon),
        (13, LightingPreset::Evening),
    ] {
        let s = sim(seed, lighting, 1.2);
        let k = s.camera().intrinsics;
        let scene = s.scene();
        for plan in s.plan().iter().step_by(15) {
            let f = s.render(plan);
            let depth = f.frame.depth.as_ref().unwrap();
            for (i, fruit) in scene.truth.fruits.iter().enumerate() {
                let c = [
                    fruit.position_m[0] - plan.true_x_m,
                    fruit.position_m[1],
                    fruit.position_m[2],
                ];
                let (u, v) = (k.fx * c[0] / c[2] + k.cx, k.fy * c[1] / c[2] + k.cy);
                let (pu, pv) = (u.round(), v.round());
                if pu < 0.0 || pv < 0.0 || pu >= f64::from(k.width) || pv >= f64::from(k.height) {
                    continue;
                }
                let (x, y) = (pu as u32, pv as u32);
                let pixel = (y * k.width + x) as usize;
                if f.rendered.labels[pixel] != label(Kind::Fruit, i) {
                    continue; // something is in front of this fruit's centre
                }
                // Colour class: red-dominant exactly for mature fruit (away from the threshold, where noise
                // and the light's colour cast may tip a yellow fruit either way).
                if (fruit.ripeness - MATURE_RIPENESS).abs() > 0.1 {
                    let [r, g, _] = f.frame.rgb.get(x, y).unwrap();
                    assert_eq!(
                        r > g,
                        fruit.mature,
                        "fruit {} ripeness {} shows rgb ({r}, {g}) in {lighting:?}",
                        fruit.id,
                        fruit.ripeness
                    );
                    colour_checked += 1;
                }
                // Depth: the sensor's reading at the pixel is the true surface within the noise model's
                // hard bound (3.46 sigma) plus half a quantisation step.
                let z = ray_spheroid_z(&k, pu, pv, &Spheroid::of(scene, i, plan.camera_m())).unwrap();
                let ridge = scene.truth.trusses[scene.fruit_truss[i]].ridge;
                depth_checked += u32::from(ridge == 0);
                if let Some(d) = depth.depth_m(x, y) {
                    depth_valid += u32::from(ridge == 0);
                    let bound = f64::from(DEPTH_NOISE_PER_M * BOUNDED_NORMAL_MAX) * z * z + 0.0005 + 1e-5;
                    assert!(
                        (d - z).abs() <= bound,
                        "fruit {}: depth {d} vs surface {z} (bound {bound})",
                        fruit.id
                    );
                    if ridge != 0 {
                        assert!(
                            d > 0.70,
                            "background fruit {} reads {d} m, inside the 70 cm gate",
                            fruit.id
                        );
                        background_checked += 1;
                    }
                }
            }
        }
    }
    assert!(
        colour_checked >= 100,
        "only {colour_checked} fruit centres checked for colour"
    );
    assert!(
        background_checked >= 5,
        "only {background_checked} background fruit checked"
    );
    // Target-ridge fruit face the camera; holes come from dropouts, highlights and infrared shadows.
    assert!(
        f64::from(depth_valid) >= 0.85 * f64::from(depth_checked),
        "{depth_valid} of {depth_checked} target fruit centres have depth"
    );
}

#[test]
fn truss_boxes_are_tight_around_visible_fruit() {
    let s = sim(21, LightingPreset::Noon, 3.0);
    let k = s.camera().intrinsics;
    let scene = s.scene();
    let (mut full_checked, mut boxes, mut fruits_checked) = (0, 0, 0);
    for plan in s.plan().iter().step_by(6) {
        let f = s.render(plan);
        // The visible pixels of each target truss, read off the label image with the fruit-to-truss links
        // of gt/fruits.csv.
        let mut seen = std::collections::BTreeMap::<u64, (u32, u32, u32, u32)>::new();
        for (i, &l) in f.rendered.labels.iter().enumerate() {
            let (kind, fruit) = truss_sim::scene::unlabel(l);
            let truss_id = scene.truth.fruits[fruit].truss_id;
            if kind != Kind::Fruit || scene.truth.trusses[(truss_id - 1) as usize].ridge != 0 {
                continue;
            }
            let (x, y) = ((i % k.width as usize) as u32, (i / k.width as usize) as u32);
            let e = seen.entry(truss_id).or_insert((x, x, y, y));
            *e = (e.0.min(x), e.1.max(x), e.2.min(y), e.3.max(y));
        }
        assert_eq!(seen.len(), f.boxes.len(), "one box per truss with visible fruit");
        // gt/boxes.csv: every fully visible fruit's box is its exact projected extent.
        for o in f.objects.iter().filter(|o| o.class.is_fruit()) {
            let fruit = &scene.truth.fruits[(o.id - 1) as usize];
            assert_eq!(o.class == truss_core::Class::FruitMature, fruit.mature);
            if o.visibility >= 0.999 && !o.cut {
                let (u0, u1, v0, v1) =
                    spheroid_extent(&k, &Spheroid::of(scene, (o.id - 1) as usize, plan.camera_m()));
                let bb = o.bbox;
                let err = [
                    f64::from(bb.x1) - u0,
                    f64::from(bb.x2) - u1,
                    f64::from(bb.y1) - v0,
                    f64::from(bb.y2) - v1,
                ];
                assert!(
                    err.iter().all(|e| e.abs() <= 1.5),
                    "fruit {} box {bb:?} vs exact {u0} {u1} {v0} {v1}",
                    o.id
                );
                fruits_checked += 1;
            }
        }
        for b in &f.boxes {
            let (px0, px1, py0, py1) = seen[&b.id];
            let tight = [
                f64::from(b.bbox.x1) - (f64::from(px0) - 0.5),
                f64::from(b.bbox.x2) - (f64::from(px1) + 0.5),
                f64::from(b.bbox.y1) - (f64::from(py0) - 0.5),
                f64::from(b.bbox.y2) - (f64::from(py1) + 0.5),
            ];
            assert!(
                tight.iter().all(|e| e.abs() <= 2.0),
                "box {:?} vs visible pixels {px0}..{px1} x {py0}..{py1}",
                b.bbox
            );
            boxes += 1;
            let t = (b.id - 1) as usize;
            assert_eq!(
                scene.truth.trusses[t].ridge, 0,
                "boxes are only for the target ridge"
            );
            // The exact extent of the truss's fruit with nothing in front and no border.
            let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for fruit in scene.truth.fruits.iter().filter(|fr| fr.truss_id == b.id) {
                let e = spheroid_extent(&k, &Spheroid::of(scene, (fruit.id - 1) as usize, plan.camera_m()));
                (u0, u1, v0, v1) = (u0.min(e.0), u1.max(e.1), v0.min(e.2), v1.max(e.3));
            }
            let bb = b.bbox;
            let (x1, y1, x2, y2) = (
                f64::from(bb.x1),
                f64::from(bb.y1),
                f64::from(bb.x2),
                f64::from(bb.y2),
            );
            assert!(
                x1 >= u0 - 2.0 && x2 <= u1 + 2.0 && y1 >= v0 - 2.0 && y2 <= v1 + 2.0,
                "box {bb:?} outside extent {u0} {u1} {v0} {v1}"
            );
            assert!(b.visibility > 0.0 && b.visibility <= 1.0);
            let (w, h) = (f64::from(k.width), f64::from(k.height));
            let inside = u0 >= -0.5 && v0 >= -0.5 && u1 <= w - 0.5 && v1 <= h - 0.5;
            let cut = u0 < -2.5 || v0 < -2.5 || u1 > w + 1.5 || v1 > h + 1.5;
            if cut {
                assert_eq!(b.mark, 0.0, "truss {} is cut by the border but scored", b.id);
            }
            if b.mark > 0.0 {
                assert!(b.visibility >= 0.5);
            }
            // The renderer's own unoccluded extent (used for visibility and border cuts) is the exact one.
            let full = truss_sim::render::unoccluded_box(scene, t, &k, plan.camera_m()).unwrap();
            let (fx1, fx2, fy1, fy2) = (
                f64::from(full.x1),
                f64::from(full.x2),
                f64::from(full.y1),
                f64::from(full.y2),
            );
            let err = [
                (fx1 - u0).abs(),
                (fx2 - u1).abs(),
                (fy1 - v0).abs(),
                (fy2 - v1).abs(),
            ];
            assert!(
                err.iter().all(|&e| e <= 1.5),
                "truss {} unoccluded box {full:?} vs exact {u0} {u1} {v0} {v1}",
                b.id
            );
            full_checked += 1;
            if inside && b.visibility >= 0.999 {
                let err = [(x1 - u0).abs(), (x2 - u1).abs(), (y1 - v0).abs(), (y2 - v1).abs()];
                assert!(
                    err.iter().all(|&e| e <= 2.0),
                    "unoccluded truss {} box {bb:?} vs exact {u0} {u1} {v0} {v1}",
                    b.id
                );
            }
        }
    }
    assert!(boxes >= 50, "only {boxes} boxes");
    assert!(
        full_checked >= 50,
        "only {full_checked} unoccluded extents checked"
    );
    assert!(
        fruits_checked >= 50,
        "only {fruits_checked} fully visible fruit checked"
    );
}

#[test]
fn odometry_without_noise_is_the_true_displacement() {
    let dir = temp_dir("odometry");
    let mut c = SimConfig::preset(Preset::RowShort, 5).with_size(160, 90);
    c.length_m = 0.2;
    c.drop_rate = 0.3;
    let s = Simulation::new(c.clone()).unwrap();
    s.write_run(&dir, |_| {}).unwrap();
    let poses = truss_io::read_poses(&dir.join("gt/poses.csv")).unwrap();
    let mut reader = RunReader::open(&dir).unwrap();
    let mut n = 0;
    let mut last_index = None;
    while let Some(frame) = reader.next_frame() {
        let frame = frame.unwrap();
        let pose = poses.iter().find(|p| p.frame == frame.index).unwrap();
        // The robot drives at 0.1 m/s and films at 5 frames/s: 2 cm per frame.
        let expected = frame.index as f64 * 0.02;
        assert!((pose.x_m - expected).abs() < 1e-6);
        assert!((frame.timestamp_s - frame.index as f64 * 0.2).abs() < 1e-6);
        let odo = frame.odometry.unwrap();
        assert!((odo.x_m - pose.x_m).abs() < 1e-6 && odo.y_m == 0.0 && odo.yaw_rad == 0.0);
        if let Some(last) = last_index {
            assert!(frame.index > last);
        }
        last_index = Some(frame.index);
        n += 1;
    }
    assert!(n > 0 && n < 10, "{n} of 10 frames kept at a 30% drop rate");

    // With noise the reading departs from the truth, mostly by the scale error.
    c.drop_rate = 0.0;
    c.length_m = 6.0;
    c.odometry_noise = OdometryNoise::from_level(0.02);
    let noisy = Simulation::new(c).unwrap();
    let last = noisy.plan().last().unwrap();
    let ratio = last.odometry.x_m / last.true_x_m;
    assert!((ratio - 1.02).abs() < 0.01, "odometry reads {ratio} of the truth");
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() { stack.push(p) } else { out.push(p) }
        }
    }
    out.sort();
    out
}

#[test]
fn same_seed_gives_byte_identical_runs() {
    let run_of = |seed: u64, name: &str, length_m: f64| {
        let dir = temp_dir(name);
        let mut c = SimConfig::preset(Preset::RowShort, seed).with_size(320, 180);
        c.length_m = length_m;
        c.odometry_noise = OdometryNoise::from_level(0.05);
        c.lighting = LightingPreset::Evening;
        Simulation::new(c).unwrap().write_run(&dir, |_| {}).unwrap();
        dir
    };
    let run = |seed: u64, name: &str| run_of(seed, name, 0.08);
    let (a, b, other) = (run(9, "det-a"), run(9, "det-b"), run(10, "det-c"));
    let (fa, fb) = (files(&a), files(&b));
    assert_eq!(fa.len(), fb.len());
    assert!(
        fa.len() >= 13,
        "camera, frames, 4 gt files, 4 rgb and 4 depth expected, got {}",
        fa.len()
    );
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(x.strip_prefix(&a).unwrap(), y.strip_prefix(&b).unwrap());
        assert!(
            std::fs::read(x).unwrap() == std::fs::read(y).unwrap(),
            "{} differs between runs",
            x.display()
        );
    }
    assert_ne!(
        std::fs::read(a.join("rgb/000000.png")).unwrap(),
        std::fs::read(other.join("rgb/000000.png")).unwrap()
    );
    // A longer run of the same seed drives through the same greenhouse.
    let longer = run_of(9, "det-d", 0.5);
    for f in ["rgb/000003.png", "depth/000003.png"] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(longer.join(f)).unwrap(),
            "{f} differs"
        );
    }
}

#[test]
fn the_right_view_is_the_left_view_one_baseline_further() {
    // With the baseline equal to one frame's travel and exact odometry, frame n's right camera stands where
    // frame n + 1's left camera does: same scene, same true depth; only the sensor noise differs.
    let mut c = SimConfig::preset(Preset::RowShort, 3).with_size(320, 180);
    c.length_m = 0.2;
    let step = c.step_m();
    c.stereo_baseline_m = Some(step);
    let s = Simulation::new(c).unwrap();
    let stereo = s.camera().stereo.unwrap();
    assert_eq!(stereo.translation_m, [-step, 0.0, 0.0]);
    let plan = s.plan();
    let (f0, f1) = (s.render(&plan[3]), s.render(&plan[4]));
    let (right, disparity) = s.render_right(&plan[3], &f0).unwrap();
    let mean_diff = |a: &[u8], b: &[u8]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| f64::from(x.abs_diff(*y)))
            .sum::<f64>()
            / a.len() as f64
    };
    let same_place = mean_diff(right.as_bytes(), f1.frame.rgb.as_bytes());
    let left_vs_right = mean_diff(right.as_bytes(), f0.frame.rgb.as_bytes());
    assert!(same_place < 3.0, "right view vs next left view: {same_place}");
    assert!(
        left_vs_right > 3.0 * same_place,
        "the views differ: {left_vs_right} vs {same_place}"
    );
    // The disparity is fx * b / z of the left view's true depth, and maps each left pixel to its right
    // pixel: a left pixel's true depth reappears in the next left view (= this right view) at x - d.
    let k = s.camera().intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let (mut checked, mut total) = (0, 0);
    for y in (10..h - 10).step_by(7) {
        for x in (40..w - 10).step_by(7) {
            let i = y * w + x;
            let z = f0.rendered.depth_m[i];
            let d = disparity[i];
            assert!((f64::from(d) - k.fx * step / f64::from(z)).abs() < 1e-3);
            let xr = (x as f32 - d).round();
            // Near pixels on a surface wider than the rounding of x - d (not a thin stem, not an edge).
            let flat = (x - 2..=x + 2).all(|xx| (f0.rendered.depth_m[y * w + xx] - z).abs() < 0.002);
            if xr < 1.0 || z > 0.7 || !flat {
                continue;
            }
            total += 1;
            let zr = f1.rendered.depth_m[y * w + xr as usize];
            checked += usize::from((zr - z).abs() < 0.002);
        }
    }
    assert!(total > 100, "{total} near pixels checked");
    assert!(
        checked * 100 >= total * 95,
        "{checked} of {total} near pixels land on the same surface"
    );
}
