//! The picking truth (seed 001's keypoints, visibility, pedicel and cut point) against geometry built by hand
//! and against the rendered label image.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use std::path::PathBuf;

use truss_core::{Intrinsics, TOMATO_FLIP_IDX};
use truss_io::pick_truth::{self, GtFrameKeypoints};
use truss_sim::fruit::FruitGeometry;
use truss_sim::pick::{CLOSE_UP_DISTANCE_M, OVERVIEW_FRAMES, pick_frame};
use truss_sim::render::{Rendered, render};
use truss_sim::scene::{Kind, Scene, label};
use truss_sim::shape::{Material, Primitive, Shape};
use truss_sim::{LightingPreset, Preset, SimConfig, Simulation};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("truss-sim-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// An upright or tilted fruit at `center` with its pedicel straight up along the axis.
fn fruit(center: [f64; 3], axis: [f64; 3]) -> FruitGeometry {
    let (p, e) = (0.024, 0.03);
    let at = |d: f64| [0, 1, 2].map(|i| center[i] + axis[i] * d);
    FruitGeometry {
        center,
        axis,
        polar_radius_m: p,
        equatorial_radius_m: e,
        calyx_angle_rad: 0.35,
        sepal_reach_rad: 0.5,
        // Sepals 18 degrees either side of the left and right ends of the calyx ring, none on them.
        sepal_azimuth_rad: std::f64::consts::FRAC_PI_2,
        pedicel: [at(p), at(p + 0.01), at(p + 0.03)],
    }
}

/// The labels in a square window of half-size `r` around the pixel nearest `(u, v)`.
fn window(r: &Rendered, k: &Intrinsics, u: f64, v: f64, half: i64) -> Vec<u32> {
    let (cu, cv) = (u.round() as i64, v.round() as i64);
    let mut out = Vec::new();
    for y in cv - half..=cv + half {
        for x in cu - half..=cu + half {
            if x >= 0 && y >= 0 && x < i64::from(k.width) && y < i64::from(k.height) {
                out.push(r.labels[(y * i64::from(k.width) + x) as usize]);
            }
        }
    }
    out
}

fn vis(k: &GtFrameKeypoints) -> [u8; 5] {
    k.keypoints.map(|p| p.visibility)
}

#[test]
fn hand_built_keypoints_are_visible_hidden_or_outside() {
    let up = [0.0, -1.0, 0.0];
    // 60 degrees from the vertical, leaning away from the camera: the calyx is on the far side.
    let away = [0.0, -0.5, 3f64.sqrt() / 2.0];
    // Below the camera, which looks down on their tops (seen level, an upright fruit's calyx ring lies just
    // behind its outline).
    let a = fruit([0.0, 0.05, 0.3], up);
    let b = fruit([0.205, 0.05, 0.3], up); // its right side is beyond the image's right border
    let c = fruit([-0.12, 0.05, 0.3], away);
    let k = SimConfig::preset(Preset::Pick, 1);
    let k = Intrinsics::centered(k.width, k.height, k.focal_px, k.focal_px);
    let camera = [0.0, 0.0, 0.0];
    // A small leaf 10 cm in front of fruit A's bottom keypoint, facing the camera.
    let bottom = a.keypoints(camera).unwrap()[2];
    let s = 0.2 / bottom[2];
    let leaf = Primitive::new(
        Shape::Leaflet {
            center: [bottom[0] * s, bottom[1] * s, 0.2].map(|x| x as f32),
            along: [0.008, 0.0, 0.0],
            across: [0.0, 0.004, 0.0],
        },
        Material {
            albedo: [0.05, 0.15, 0.03],
            specular: 0.0,
            sharpness: 0,
        },
        label(Kind::Leaf, 0),
    );
    let scene = Scene::hand_built(0.35, &[(a, 0.9), (b, 0.2), (c, 0.6)], vec![leaf]);
    let light = LightingPreset::Noon.lighting();
    let (_, r) = render(&scene, &k, camera, &light, 1, 0);
    let truth = pick_frame(&scene, &r, &k, camera, 0);
    assert_eq!(truth.keypoints.len(), 3, "three fruit seen");
    let [ka, kb, kc] = [0, 1, 2].map(|i| truth.keypoints[i]);
    assert_eq!(vis(&ka), [2, 2, 1, 2, 2], "A: the leaf hides the bottom");
    assert_eq!(vis(&kb), [2, 2, 2, 2, 0], "B: the right vertex is outside");
    assert_eq!(vis(&kc), [1, 1, 2, 2, 2], "C: the calyx is behind the fruit");
    // The hidden bottom of A shows the leaf; its rim points lie on the fruit's edge, its calyx points on the
    // boundary of the calyx and the fruit.
    let fa = label(Kind::Fruit, 0);
    let p = ka.keypoints[2];
    assert_eq!(window(&r, &k, p.u, p.v, 0), vec![label(Kind::Leaf, 0)]);
    for p in &ka.keypoints[3..] {
        let w = window(&r, &k, p.u, p.v, 1);
        assert!(w.contains(&fa) && w.iter().any(|&l| l != fa), "{p:?}: {w:?}");
    }
    for p in &ka.keypoints[..2] {
        let w = window(&r, &k, p.u, p.v, 2);
        assert!(
            w.contains(&fa) && w.contains(&label(Kind::Calyx, 0)),
            "{p:?}: {w:?}"
        );
        // Above the fruit's centre and level with each other.
        assert!(p.v < 240.0 + k.fy * 0.05 / 0.3 - 10.0 && (p.v - ka.keypoints[1].v).abs() < 1e-9);
    }
    assert!(ka.keypoints[0].u < 320.0 && ka.keypoints[1].u > 320.0);
    // The camera-frame points are the projected ones: u = fx x / z + cx.
    for p in ka.keypoints.iter().chain(kc.keypoints.iter()) {
        let c = p.camera_m;
        assert!((k.fx * c[0] / c[2] + k.cx - p.u).abs() < 1e-9);
        assert!((k.fy * c[1] / c[2] + k.cy - p.v).abs() < 1e-9);
    }
    // A's cut point is inside its pedicel, seen as the pedicel.
    assert_eq!(ka.cut.visibility, 2);
    assert_eq!(
        window(&r, &k, ka.cut.u, ka.cut.v, 0),
        vec![label(Kind::Pedicel, 0)]
    );
    assert!(ka.pedicel_px > 20, "{} pedicel pixels", ka.pedicel_px);
    assert_eq!(
        truth.pedicels.iter().filter(|&&id| id == 1).count() as u32,
        ka.pedicel_px
    );
    // Without the leaf, the bottom is visible.
    let bare = Scene::hand_built(0.35, &[(a, 0.9)], Vec::new());
    let (_, r) = render(&bare, &k, camera, &light, 1, 0);
    assert_eq!(vis(&pick_frame(&bare, &r, &k, camera, 0).keypoints[0]), [2; 5]);
    // Flipping the scene left-right (the camera mirrored) permutes the keypoints by flip_idx.
    let (kl, kr) = (
        a.keypoints([0.02, 0.0, 0.0]).unwrap(),
        a.keypoints([-0.02, 0.0, 0.0]).unwrap(),
    );
    for (i, &j) in TOMATO_FLIP_IDX.iter().enumerate() {
        assert!((kl[i][0] + kr[j][0]).abs() < 1e-12);
    }
}

#[test]
fn cut_points_lie_on_the_pedicel_between_calyx_and_knuckle() {
    let scene = Scene::generate(5, 3.0, None);
    let truth = truss_sim::pick::fruit_truth(&scene);
    assert_eq!(truth.len(), scene.truth.fruits.len());
    let mut ratios = Vec::new();
    for (i, f) in truth.iter().enumerate() {
        let [c, kn, _] = f.pedicel_m;
        let d: [f64; 3] = [0, 1, 2].map(|j| kn[j] - c[j]);
        let w: [f64; 3] = [0, 1, 2].map(|j| f.cut_m[j] - c[j]);
        let dd = d.iter().map(|x| x * x).sum::<f64>();
        let t = d.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>() / dd;
        let off: f64 = (0..3).map(|j| (w[j] - t * d[j]).powi(2)).sum::<f64>().sqrt();
        assert!(
            off < 1e-12 && (t - 0.5).abs() < 1e-9,
            "fruit {}: t {t}, off {off}",
            f.id
        );
        // The calyx is the spheroid's pole; the knuckle is 8-14 mm further along the axis.
        let g = scene.fruit(i);
        for (j, cj) in c.iter().enumerate() {
            assert!((cj - (g.center[j] + g.axis[j] * g.polar_radius_m)).abs() < 1e-12);
        }
        assert!(
            (0.008..=0.014).contains(&dd.sqrt()),
            "distal pedicel {} m",
            dd.sqrt()
        );
        // Oblate fruit: vertical / transverse 0.8-1.0; the axis within 60 degrees of the vertical.
        let ratio = f.polar_radius_m / f.equatorial_radius_m;
        assert!((0.8..=1.0).contains(&ratio));
        assert!(-f.axis[1] >= 0.5 - 1e-12, "axis {:?}", f.axis);
        ratios.push(ratio);
        assert!((f.equatorial_radius_m * 2.0 - scene.truth.fruits[i].diameter_m).abs() < 1e-15);
    }
    // Axes vary from fruit to fruit: the tilt from the vertical spreads over tens of degrees.
    let tilts: Vec<f64> = truth.iter().map(|f| (-f.axis[1]).acos().to_degrees()).collect();
    let mean = tilts.iter().sum::<f64>() / tilts.len() as f64;
    let sd = (tilts.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / tilts.len() as f64).sqrt();
    assert!(
        (15.0..=45.0).contains(&mean) && sd > 5.0,
        "tilt mean {mean} sd {sd}"
    );
}

#[test]
fn the_pick_preset_writes_truth_that_matches_its_label_images() {
    let dir = temp_dir("pick");
    let sim = Simulation::new(SimConfig::preset(Preset::Pick, 7)).unwrap();
    let k = sim.camera().intrinsics;
    assert_eq!((k.width, k.height), (640, 480));
    sim.write_run(&dir, |_| {}).unwrap();
    let gt = dir.join("gt");
    let fruits = pick_truth::read_pick_fruits(&gt.join(pick_truth::files::PICK_FRUITS)).unwrap();
    assert_eq!(fruits.len(), sim.scene().truth.fruits.len());
    let rows = pick_truth::read_keypoints(&gt.join(pick_truth::files::TOMATO_KEYPOINTS)).unwrap();
    let cameras = pick_truth::read_pick_cameras(&gt.join(pick_truth::files::PICK_CAMERAS)).unwrap();
    let plan = sim.plan();
    assert_eq!(cameras.len(), plan.len());
    assert!(plan.len() > OVERVIEW_FRAMES, "close-ups follow the overview");
    // Close-ups: 0.20-0.30 m from a target truss's fruit centroid, level with it.
    for p in &plan[OVERVIEW_FRAMES..] {
        let cam = p.camera_m();
        let t = sim
            .scene()
            .truth
            .trusses
            .iter()
            .find(|t| t.ridge == 0 && (t.position_m[0] - cam[0]).abs() < 1e-12)
            .unwrap();
        let d = t.position_m[2] - cam[2];
        assert!((CLOSE_UP_DISTANCE_M.0..=CLOSE_UP_DISTANCE_M.1).contains(&d));
        assert!((t.position_m[1] - cam[1]).abs() < 1e-12);
    }
    let (mut rim, mut rim_ok, mut calyx, mut calyx_ok, mut cuts, mut hidden, mut outside) =
        (0, 0, 0, 0, 0, 0, 0);
    for p in plan {
        let f = sim.render(p);
        let pick = f.pick.as_ref().unwrap();
        let written: Vec<&GtFrameKeypoints> = rows.iter().filter(|r| r.frame == p.index).collect();
        assert_eq!(written.len(), pick.keypoints.len());
        let image = pick_truth::read_pedicel_image(&pick_truth::pedicel_image_path(&gt, p.index)).unwrap();
        assert_eq!(image.2, pick.pedicels);
        for row in &pick.keypoints {
            let i = (row.fruit_id - 1) as usize;
            let fl = label(Kind::Fruit, i);
            for (n, kp) in row.keypoints.iter().enumerate() {
                hidden += u32::from(kp.visibility == 1);
                outside += u32::from(kp.visibility == 0);
                if kp.visibility != 2 {
                    continue;
                }
                if n < 2 {
                    calyx += 1;
                    let w = window(&f.rendered, &k, kp.u, kp.v, 2);
                    calyx_ok += u32::from(w.contains(&fl) && w.contains(&label(Kind::Calyx, i)));
                } else {
                    rim += 1;
                    let w = window(&f.rendered, &k, kp.u, kp.v, 1);
                    rim_ok += u32::from(w.contains(&fl) && w.iter().any(|&l| l != fl));
                }
            }
            // Where the pedicel is over 2 px wide (3 mm at 0.6 m), the cut point's pixel is pedicel.
            if row.cut.visibility == 2 && row.cut.camera_m[2] < 0.6 {
                cuts += 1;
                let px = (row.cut.v.round() as usize) * k.width as usize + row.cut.u.round() as usize;
                assert_eq!(
                    pick.pedicels[px], row.fruit_id as u16,
                    "cut point of fruit {}",
                    row.fruit_id
                );
            }
        }
    }
    eprintln!(
        "rim {rim_ok}/{rim}, calyx {calyx_ok}/{calyx}, cut points {cuts}, hidden {hidden}, outside {outside}"
    );
    // Rim keypoints seen are on the fruit's edge; the calyx points on the calyx-fruit boundary (a sepal or a
    // neighbour's edge may cover the window of a few).
    assert!(
        rim > 300 && rim_ok * 100 >= rim * 98,
        "{rim_ok} of {rim} rim keypoints on the edge"
    );
    assert!(
        calyx > 50 && calyx_ok * 100 >= calyx * 90,
        "{calyx_ok} of {calyx} calyx keypoints"
    );
    assert!(
        cuts > 10 && hidden > 50 && outside > 10,
        "cuts {cuts}, hidden {hidden}, outside {outside}"
    );
}
