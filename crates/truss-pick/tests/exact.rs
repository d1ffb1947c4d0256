//! The pipeline on hand-built RGB-D frames whose answers are known in closed form: a fruit disc on a
//! fronto-parallel plane, a pedicel strip on the same plane, the background far behind. With depth
//! constant on the plane, eq. 2 is linear in the pixel, so P3, P4, P, q1, the centre line and the cut
//! point follow from the pixel coordinates alone. A flat stem has no depth to move from its surface to
//! its axis, so these frames run with `cut_on_axis` off; a cylindrical stem checks that step.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests fail loudly

use truss_core::{BBox, DepthImage, Intrinsics, RgbImage};
use truss_pick::depth::depth_direct_m;
use truss_pick::{
    CameraPose, FruitDetection, FruitPick, Keypoint, PedicelMask, PickError, PickInput, PickSettings,
    PickStatus, pick_frame,
};

const W: u32 = 200;
const H: u32 = 160;
/// Focal length and principal point, pixels.
const F: f64 = 500.0;
const CX: f64 = 100.0;
const CY: f64 = 80.0;
/// Depths, millimetres: the fruit and pedicel plane, the background.
const PLANE_MM: u16 = 400;
const FAR_MM: u16 = 900;
const Z: f64 = 0.4;
const RED: [u8; 3] = [200, 30, 30];
const GREEN: [u8; 3] = [40, 140, 40];
const GREY: [u8; 3] = [90, 90, 90];
const EPS: f64 = 1e-12;

fn k() -> Intrinsics {
    Intrinsics::new(W, H, F, F, CX, CY)
}

/// The camera-frame point at pixel `(u, v)` on the plane.
fn on_plane(u: f64, v: f64) -> [f64; 3] {
    [Z * (u - CX) / F, Z * (v - CY) / F, Z]
}

struct Scene {
    rgb: Vec<u8>,
    depth: Vec<u16>,
    /// Metres per depth unit.
    scale_m: f64,
    settings: PickSettings,
    fruits: Vec<FruitDetection>,
    pedicels: Vec<PedicelMask>,
}

impl Scene {
    fn new() -> Self {
        Self {
            rgb: [GREY].repeat((W * H) as usize).concat(),
            depth: vec![FAR_MM; (W * H) as usize],
            scale_m: 0.001,
            settings: PickSettings {
                cut_on_axis: false,
                ..PickSettings::default()
            },
            fruits: Vec::new(),
            pedicels: Vec::new(),
        }
    }

    fn paint(&mut self, x: u32, y: u32, colour: [u8; 3], mm: u16) {
        let i = (y * W + x) as usize;
        self.rgb[3 * i..3 * i + 3].copy_from_slice(&colour);
        self.depth[i] = mm;
    }

    /// A red fruit disc of radius `r` px at `(cx, cy)` on the plane, growing up the image, with its five
    /// keypoints (calyx points `r/4` either side of the top) and box.
    fn fruit(&mut self, cx: u32, cy: u32, r: u32) {
        for y in cy - r..=cy + r {
            for x in cx - r..=cx + r {
                let (dx, dy) = (f64::from(x) - f64::from(cx), f64::from(y) - f64::from(cy));
                if dx.hypot(dy) <= f64::from(r) {
                    self.paint(x, y, RED, PLANE_MM);
                }
            }
        }
        let (x, y, r) = (f64::from(cx), f64::from(cy), f64::from(r));
        let kp = |x, y| Keypoint {
            x,
            y,
            confidence: 0.9,
        };
        self.fruits.push(FruitDetection {
            class_id: 1,
            class: "ripe".into(),
            score: 0.8,
            bbox: BBox::new((x - r) as f32, (y - r) as f32, (x + r) as f32, (y + r) as f32),
            keypoints: vec![
                kp(x - r / 4.0, y - r),
                kp(x + r / 4.0, y - r),
                kp(x, y + r),
                kp(x - r, y),
                kp(x + r, y),
            ],
        });
    }

    /// A green pedicel of columns `x0..=x1`, rows `y0..=y1` on the plane, and its mask (the same pixels).
    fn pedicel(&mut self, (x0, x1): (u32, u32), (y0, y1): (u32, u32)) {
        for y in y0..=y1 {
            for x in x0..=x1 {
                self.paint(x, y, GREEN, PLANE_MM);
            }
        }
        let (width, height) = ((x1 - x0 + 1) as usize, (y1 - y0 + 1) as usize);
        self.pedicels.push(PedicelMask {
            score: 0.7,
            x: i64::from(x0),
            y: i64::from(y0),
            width,
            height,
            bits: vec![true; width * height],
        });
    }

    fn run(&self, pose: CameraPose) -> Result<Vec<FruitPick>, PickError> {
        let rgb = RgbImage::new(W, H, self.rgb.clone()).unwrap();
        let depth = DepthImage::new(W, H, self.depth.clone(), self.scale_m).unwrap();
        let input = PickInput {
            frame: 7,
            rgb: &rgb,
            depth: &depth,
            intrinsics: k(),
            pose,
            fruits: &self.fruits,
            pedicels: &self.pedicels,
        };
        pick_frame(&input, &self.settings)
    }
}

/// The fruit centre the pipeline places behind a flat disc of radius `r` px at `(u, v)` on the plane:
/// one radius (× 0.935, `truss_pick::depth::FRONT_TO_CENTRE`) behind the plane, the radius in metres
/// at the centre's depth.
fn centre(u: f64, v: f64, r: f64) -> [f64; 3] {
    let z = Z / (1.0 - truss_pick::depth::FRONT_TO_CENTRE * r / F);
    [z * (u - CX) / F, z * (v - CY) / F, z]
}

/// The unit vector from `b` to `a`.
fn unit(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    d.map(|x| x / n)
}

/// truss's growth vector for an outline whose axis lies across the view (the bottom as far from the
/// outline's centre as P3 or farther, so the outline rule finds no tilt): the direction from the centre
/// `c` to P3's pixel, taken at the centre's depth, without its part along the ray to the centre.
fn across_view(p3: (f64, f64), c: [f64; 3]) -> [f64; 3] {
    let w = [c[2] * (p3.0 - CX) / F - c[0], c[2] * (p3.1 - CY) / F - c[1], 0.0];
    let n = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
    let v = c.map(|x| x / n);
    let along = w[0] * v[0] + w[1] * v[1] + w[2] * v[2];
    unit([0, 1, 2].map(|i| w[i] - along * v[i]), [0.0; 3])
}

fn close(what: &str, got: Option<[f64; 3]>, want: [f64; 3]) {
    let got = got.unwrap_or_else(|| panic!("{what}: none"));
    for i in 0..3 {
        assert!((got[i] - want[i]).abs() < EPS, "{what}: {got:?}, want {want:?}");
    }
}

/// The standard frame: a fruit of radius 20 px at (100, 100) with P3 at (100, 80), its pedicel three
/// columns wide (99..=101) from row 50 to 79.
fn standard() -> Scene {
    let mut s = Scene::new();
    s.fruit(100, 100, 20);
    s.pedicel((99, 101), (50, 79));
    s
}

#[test]
fn a_fruit_and_its_pedicel_on_a_plane_give_the_closed_form_points() {
    let mut s = standard();
    // The mask bleeds onto the background right of the stem (grey, 0.9 m) and onto the fruit below it
    // (red): the fusion drops both, so P4 stays the stem's own centroid.
    let m = &mut s.pedicels[0];
    let (w, h) = (m.width + 2, m.height + 3);
    m.bits = vec![true; w * h];
    m.width = w;
    m.height = h;
    let picks = s.run(CameraPose::along_track(1.5)).unwrap();
    let p = &picks[0];
    assert_eq!(p.status, PickStatus::Pickable, "{p:?}");
    assert_eq!(
        (p.frame, p.fruit, p.pedicel, p.class.as_str()),
        (7, 0, Some(0), "ripe")
    );
    // P3 = (P1 + P2) / 2 = (100, 80); q1 from the bottom (100, 120) up: -y.
    assert_eq!(p.p3_px, [100.0, 80.0]);
    close("P3", p.camera.p3_m, on_plane(100.0, 80.0));
    close("the seed's q1", p.camera.q1_seed, [0.0, -1.0, 0.0]);
    // truss's q1 from the outline: P3 and the bottom both 20 px from its centre (100, 100), as far as
    // its radius, so the axis lies across the view ray (sin² e = (20² − (20 / 0.96)²) / 20² < 0 → 0).
    close("centre", p.camera.centre_m, centre(100.0, 100.0, 20.0));
    close(
        "q1",
        p.camera.q1,
        across_view((100.0, 80.0), centre(100.0, 100.0, 20.0)),
    );
    // P4: the centroid of the 3 x 30 stem, (100, 64.5).
    assert_eq!(p.p4_px, Some([100.0, 64.5]));
    close("P4", p.camera.p4_m, on_plane(100.0, 64.5));
    // The seed's P: the midpoint in the image, (100, 72.25), lifted with the map's depth there.
    assert_eq!(p.p_px, Some([100.0, 72.25]));
    close("P", p.camera.p_seed_m, on_plane(100.0, 72.25));
    // truss's cut: 10 mm above P3 along the stem's centre line (the line x = 0 on the plane).
    let p3 = on_plane(100.0, 80.0);
    close("cut", p.camera.cut_m, [p3[0], p3[1] - 0.01, Z]);
    close("pedicel direction", p.camera.pedicel_dir, [0.0, -1.0, 0.0]);
    // The camera looks at the cut from straight in front of it (the cut is on the optical axis's plane x = 0),
    // and the approach is the view ray minus its part along the stem: +z.
    close("approach", p.camera.approach, [0.0, 0.0, 1.0]);
    // The track frame: the camera 1.5 m along the travel.
    close(
        "cut in the track frame",
        p.track.cut_m,
        [1.5 + p3[0], p3[1] - 0.01, Z],
    );
    close("q1 in the track frame", p.track.q1_seed, [0.0, -1.0, 0.0]);
}

/// A stem one pixel wide running up and to the right at 45°: the centre line, the foot of P3 on it and
/// the cut 10 mm further, all on the plane.
#[test]
fn a_slanted_pedicel_gives_its_direction_and_the_cut_along_it() {
    let mut s = Scene::new();
    s.fruit(100, 100, 20);
    let n = 30;
    for i in 0..n {
        s.paint(101 + i, 79 - i, GREEN, PLANE_MM);
    }
    let (x0, y0, side) = (101u32, 79 - (n - 1), n as usize);
    let mut bits = vec![false; side * side];
    for i in 0..side {
        bits[(side - 1 - i) * side + i] = true;
    }
    s.pedicels.push(PedicelMask {
        score: 0.9,
        x: i64::from(x0),
        y: i64::from(y0),
        width: side,
        height: side,
        bits,
    });
    let p = &s.run(CameraPose::identity()).unwrap()[0];
    assert_eq!(p.status, PickStatus::Pickable, "{p:?}");
    let r = std::f64::consts::FRAC_1_SQRT_2;
    close("pedicel direction", p.camera.pedicel_dir, [r, -r, 0.0]);
    // The line passes through the stem's centroid pixel (115.5, 64.5); P3's foot on it, then 10 mm on.
    let c = on_plane(115.5, 64.5);
    let p3 = on_plane(100.0, 80.0);
    let t = (p3[0] - c[0]) * r - (p3[1] - c[1]) * r + 0.01;
    close("cut", p.camera.cut_m, [c[0] + t * r, c[1] - t * r, Z]);
    close("P4", p.camera.p4_m, c);
}

/// A round stem: a vertical cylinder of radius 2 mm whose axis runs up from P3 in the fruit's plane
/// (x = 0, z = 0.4 m), its depth the front surface each pixel's ray meets (0.1 mm units). The depth map
/// sees the surface, 1.2–2 mm in front of the axis; truss's cut is on the axis, 10 mm above P3, to within
/// 0.3 mm (the depth's quantisation and the stem's five pixels across), and 1.5 mm nearer without the
/// axis step.
#[test]
fn a_round_pedicel_is_cut_on_its_axis_not_its_surface() {
    let mut s = Scene::new();
    s.fruit(100, 100, 20);
    s.depth.iter_mut().for_each(|d| *d *= 10);
    s.scale_m = 0.0001;
    s.settings = PickSettings::default();
    let (r, z_axis) = (0.002, Z);
    let mut columns = Vec::new();
    for u in 90..=110u32 {
        let a = (f64::from(u) - CX) / F;
        // The ray (a t, ., t) meets (x, z) on the circle x² + (z − z_axis)² = r² at its nearer root.
        let disc = z_axis * z_axis - (1.0 + a * a) * (z_axis * z_axis - r * r);
        if disc < 0.0 {
            continue;
        }
        let t = (z_axis - disc.sqrt()) / (1.0 + a * a);
        columns.push(u);
        for v in 50..=79u32 {
            s.paint(u, v, GREEN, (t * 1e4).round() as u16);
        }
    }
    assert_eq!(columns, vec![98, 99, 100, 101, 102]);
    let (width, height) = (columns.len(), 30);
    s.pedicels.push(PedicelMask {
        score: 0.9,
        x: 98,
        y: 50,
        width,
        height,
        bits: vec![true; width * height],
    });
    let want = [0.0, -0.01, z_axis];
    let err = |c: [f64; 3]| (0..3).map(|i| (c[i] - want[i]).powi(2)).sum::<f64>().sqrt();
    let p = &s.run(CameraPose::identity()).unwrap()[0];
    assert_eq!(p.status, PickStatus::Pickable, "{p:?}");
    let on_axis = err(p.camera.cut_m.unwrap());
    assert!(
        on_axis < 3e-4,
        "cut {:?} is {on_axis} m from the axis point",
        p.camera.cut_m
    );
    s.settings.cut_on_axis = false;
    let surface = err(s.run(CameraPose::identity()).unwrap()[0].camera.cut_m.unwrap());
    assert!(surface > 1.5e-3, "on the surface: {surface} m");
}

/// A fruit whose calyx faces the camera: P1 and P2 either side of the outline's centre, so P3 is at the
/// centre in the image and truss's growth vector points straight back along that pixel's ray; the seed's
/// (bottom keypoint to P3) lies in the image plane.
#[test]
fn a_fruit_facing_the_camera_grows_toward_it() {
    let mut s = standard();
    let kp = &mut s.fruits[0].keypoints;
    kp[0].x = 96.0;
    kp[0].y = 100.0;
    kp[1].x = 104.0;
    kp[1].y = 100.0;
    let p = &s.run(CameraPose::identity()).unwrap()[0];
    let toward = unit([0.0; 3], on_plane(100.0, 100.0));
    close("q1", p.camera.q1, toward);
    close("the seed's q1", p.camera.q1_seed, [0.0, -1.0, 0.0]);
}

#[test]
fn a_hole_at_the_keypoints_and_at_p_is_survived_by_the_neighbourhood_rule_only() {
    let mut s = standard();
    // Holes (no depth) of 3 x 3 pixels on P1 (95, 80) and on the seed's P (100, 72.25 -> pixel (100, 72)).
    for (cx, cy) in [(95u32, 80u32), (100, 72)] {
        for y in cy - 1..=cy + 1 {
            for x in cx - 1..=cx + 1 {
                s.depth[(y * W + x) as usize] = 0;
            }
        }
    }
    let depth = DepthImage::new(W, H, s.depth.clone(), 0.001).unwrap();
    assert_eq!(
        depth_direct_m(&depth, 95.0, 80.0),
        None,
        "the seed reads the hole at P1"
    );
    let p = &s.run(CameraPose::identity()).unwrap()[0];
    assert_eq!(p.status, PickStatus::Pickable, "{p:?}");
    close("P3", p.camera.p3_m, on_plane(100.0, 80.0));
    assert_eq!(p.camera.p_seed_m, None, "the seed's P falls in the hole");
    let p3 = on_plane(100.0, 80.0);
    close("cut", p.camera.cut_m, [p3[0], p3[1] - 0.01, Z]);
}

#[test]
fn a_keypoint_below_the_confidence_is_not_confident() {
    let mut s = standard();
    s.fruits[0].keypoints[0].confidence = 0.3; // P1
    let p = &s.run(CameraPose::identity()).unwrap()[0];
    assert_eq!(
        (p.status, p.camera.q1_seed, p.pedicel),
        (PickStatus::KeypointsNotConfident, None, None)
    );
    // The bottom is the seed's q1's alone: truss's q1 and the pedicel's side come from the centre.
    let mut s = standard();
    s.fruits[0].keypoints[2].confidence = 0.3;
    let p = &s.run(CameraPose::identity()).unwrap()[0];
    assert_eq!((p.status, p.camera.q1_seed), (PickStatus::Pickable, None));
    close("q1", p.camera.q1, [0.0, -1.0, 0.0]);
    let p3 = on_plane(100.0, 80.0);
    close("cut", p.camera.cut_m, [p3[0], p3[1] - 0.01, Z]);
    // A side keypoint is not needed.
    let mut s = standard();
    s.fruits[0].keypoints[4].confidence = 0.1;
    assert_eq!(
        s.run(CameraPose::identity()).unwrap()[0].status,
        PickStatus::Pickable
    );
}

#[test]
fn no_depth_around_a_calyx_point_places_p3_on_the_fruit_shape() {
    let mut s = standard();
    for y in 74..=86 {
        for x in 89..=98 {
            s.depth[(y * W + x) as usize] = 0;
        }
    }
    let p = &s.run(CameraPose::identity()).unwrap()[0];
    assert_eq!(p.status, PickStatus::Pickable, "{p:?}");
    // P3 on its pixel's ray, which passes outside the calyx sphere (P3 sits on the outline): its point
    // nearest the fruit's centre, straight above it. q1 comes from the outline, which P3's depth does not
    // touch.
    let (p3, c) = (p.camera.p3_m.unwrap(), p.camera.centre_m.unwrap());
    let (u, v) = k().project(p3).unwrap();
    assert!((u - 100.0).abs() < 1e-9 && (v - 80.0).abs() < 1e-9, "{u} {v}");
    let d = [p3[0] - c[0], p3[1] - c[1], p3[2] - c[2]];
    let ray = on_plane(100.0, 80.0).map(|x| x / Z);
    let along = d[0] * ray[0] + d[1] * ray[1] + d[2] * ray[2];
    assert!(along.abs() < 1e-12, "P3 - centre is not across the ray: {along}");
    assert!(
        d[0].abs() < 1e-12 && d[1] < 0.0,
        "P3 is not straight above the centre: {d:?}"
    );
    let up = across_view((100.0, 80.0), c);
    close("q1", p.camera.q1, up);
    // No depth around the bottom keypoint: only the seed's q1 is lost.
    let mut s = standard();
    for y in 113..=126 {
        for x in 93..=107 {
            s.depth[(y * W + x) as usize] = 0;
        }
    }
    let p = &s.run(CameraPose::identity()).unwrap()[0];
    assert_eq!((p.status, p.camera.q1_seed), (PickStatus::Pickable, None));
    close("q1", p.camera.q1, up);
    // No depth on the fruit at all.
    let mut s = standard();
    s.depth
        .iter_mut()
        .filter(|d| **d == PLANE_MM)
        .for_each(|d| *d = 0);
    assert_eq!(
        s.run(CameraPose::identity()).unwrap()[0].status,
        PickStatus::DepthMissing
    );
}

#[test]
fn no_pedicel_near_p3_is_no_pedicel() {
    let mut s = Scene::new();
    s.fruit(100, 100, 20);
    // A stem starting 45 px (36 mm) beside P3 is beyond the search radius (the fruit's 16 mm radius plus
    // 15 mm); one 10 px (8 mm) away is within it.
    s.pedicel((145, 147), (50, 79));
    let p = &s.run(CameraPose::identity()).unwrap()[0];
    assert_eq!(
        (p.status, p.pedicel, p.camera.cut_m),
        (PickStatus::NoPedicel, None, None)
    );
    s.pedicel((110, 112), (50, 79));
    assert_eq!(s.run(CameraPose::identity()).unwrap()[0].pedicel, Some(1));
    // A stem below P3 (on the fruit's body side) passes by: not this fruit's.
    let mut s = Scene::new();
    s.fruit(100, 100, 20);
    s.pedicel((99, 101), (82, 110));
    assert_eq!(
        s.run(CameraPose::identity()).unwrap()[0].status,
        PickStatus::NoPedicel
    );
}

#[test]
fn a_pedicel_mostly_covered_is_hidden() {
    let mut s = standard();
    // A grey leaf covers all but the lowest row (3 green pixels, fewer than 6).
    for y in 50..=78 {
        for x in 99..=101 {
            s.paint(x, y, GREY, PLANE_MM - 20);
        }
    }
    let p = &s.run(CameraPose::identity()).unwrap()[0];
    assert_eq!(
        (p.status, p.pedicel, p.p4_px),
        (PickStatus::PedicelHidden, Some(0), None)
    );
}

#[test]
fn a_pedicel_in_the_depth_cameras_shadow_takes_p3s_depth() {
    // The stem's pixels have no depth; the fill gives them P3's, on the plane: the standard's cut.
    let shadowed = |fill: bool| {
        let mut s = standard();
        s.settings.fill_pedicel_depth = fill;
        for y in 50..=79 {
            for x in 99..=101 {
                s.depth[(y * W + x) as usize] = 0;
            }
        }
        s.run(CameraPose::identity()).unwrap().remove(0)
    };
    let p = shadowed(true);
    assert_eq!(p.status, PickStatus::Pickable, "{p:?}");
    let p3 = on_plane(100.0, 80.0);
    close("cut", p.camera.cut_m, [p3[0], p3[1] - 0.01, Z]);
    close("pedicel direction", p.camera.pedicel_dir, [0.0, -1.0, 0.0]);
    // The seed's fusion has no pixel left.
    let p = shadowed(false);
    assert_eq!((p.status, p.camera.cut_m), (PickStatus::PedicelHidden, None));
}

#[test]
fn another_fruit_within_the_clearance_of_the_cut_is_crowded() {
    // A second fruit of radius 15 px beside the stem: at (130, 72) its centre is 27.5 mm from the cut at
    // (0, -0.01, 0.4) m, within the 30 mm clearance; at (140, 72), 34.8 mm: clear.
    let cut = [0.0, -0.01, Z];
    let dist = |c: [f64; 3]| (0..3).map(|i| (c[i] - cut[i]).powi(2)).sum::<f64>().sqrt();
    let clearance = PickSettings::default().gripper_clearance_m;
    let (near, far) = (centre(130.0, 72.0, 15.0), centre(140.0, 72.0, 15.0));
    assert!(
        dist(near) < clearance && dist(far) > clearance,
        "{} {}",
        dist(near),
        dist(far)
    );
    let mut s = standard();
    s.fruit(130, 72, 15);
    let picks = s.run(CameraPose::identity()).unwrap();
    assert_eq!(picks[0].status, PickStatus::Crowded);
    close("the neighbour's centre", picks[1].camera.centre_m, near);
    assert!(picks[0].camera.cut_m.is_some());
    assert_eq!(picks[1].status, PickStatus::NoPedicel);
    let mut s = standard();
    s.fruit(140, 72, 15);
    assert_eq!(
        s.run(CameraPose::identity()).unwrap()[0].status,
        PickStatus::Pickable
    );
}

#[test]
fn each_fruit_keeps_its_own_pedicel() {
    let mut s = Scene::new();
    s.fruit(50, 100, 20);
    s.fruit(150, 100, 20);
    s.pedicel((149, 151), (50, 79)); // the right fruit's, listed first
    s.pedicel((49, 51), (50, 79));
    let picks = s.run(CameraPose::identity()).unwrap();
    assert_eq!((picks[0].pedicel, picks[1].pedicel), (Some(1), Some(0)));
    assert!(
        picks.iter().all(|p| p.status == PickStatus::Pickable),
        "{picks:?}"
    );
    let p3 = on_plane(150.0, 80.0);
    close("right cut", picks[1].camera.cut_m, [p3[0], p3[1] - 0.01, Z]);
}

#[test]
fn bad_input_is_a_clear_error() {
    let mut s = standard();
    s.fruits[0].keypoints.pop();
    let e = s.run(CameraPose::identity()).unwrap_err().to_string();
    assert!(e.contains("fruit 0") && e.contains("4 keypoints"), "{e}");
    let mut s = standard();
    s.pedicels[0].bits.pop();
    assert!(matches!(
        s.run(CameraPose::identity()),
        Err(PickError::MaskSize { pedicel: 0, .. })
    ));
    let mut s = standard();
    s.fruits[0].keypoints[1].x = f64::NAN;
    assert!(matches!(
        s.run(CameraPose::identity()),
        Err(PickError::NotFinite { .. })
    ));
    let s = standard();
    let rgb = RgbImage::black(W, H - 1);
    let depth = DepthImage::new(W, H, s.depth.clone(), 0.001).unwrap();
    let input = PickInput {
        frame: 0,
        rgb: &rgb,
        depth: &depth,
        intrinsics: k(),
        pose: CameraPose::identity(),
        fruits: &s.fruits,
        pedicels: &s.pedicels,
    };
    let e = pick_frame(&input, &PickSettings::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("colour image is 200x159"), "{e}");
}
