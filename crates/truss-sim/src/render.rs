//! The renderer: a z-buffer rasteriser that ray-casts each primitive inside its projected bounds, a
//! RealSense-like depth model, and the per-frame ground-truth boxes.

use std::collections::BTreeMap;

use truss_core::{BBox, Class, DepthImage, Intrinsics, RgbImage, srgb_from_linear};
use truss_io::{GtBox, MotRecord};

use crate::config::{Lighting, WHITE_BALANCE_STRENGTH};
use crate::scene::{Kind, Material, Primitive, Scene, Shape, label, unlabel};
use crate::shape::{Prepared, dot, normalize, scale};
use truss_core::rng::{bounded_normal, hash3};

/// Distance of the greenhouse's end wall and roof behind the crop, metres.
const WALL_Z_M: f32 = 4.0;
/// Height of the camera above the floor, metres (the floor is at `y = +this`).
const CAMERA_HEIGHT_M: f32 = 1.0;
/// Primitives nearer than this to the camera plane are not drawn (none are in the generated scene).
const NEAR_PLANE_M: f32 = 0.05;

/// RealSense D435 depth noise: standard deviation `DEPTH_NOISE_PER_M * z²` (about 1.2 mm at 0.45 m,
/// 10 mm at 1.3 m), the quadratic growth of stereo depth error.
pub const DEPTH_NOISE_PER_M: f32 = 0.006;
/// Nearest depth the sensor reports, metres (D435 minimum range at 1280x720).
pub const MIN_SENSOR_DEPTH_M: f32 = 0.16;
/// Farthest depth the sensor reports, metres.
pub const MAX_SENSOR_DEPTH_M: f32 = 6.0;
/// Baseline of the D435's infrared stereo pair, metres: background just left of a near object is seen by
/// only one infrared camera and gets no depth.
const IR_BASELINE_M: f32 = 0.05;
/// Probability that a pixel has no depth for no visible reason (speckle dropouts).
const DEPTH_DROPOUT: f64 = 0.004;
/// Probability that a saturated (specular) pixel has no depth.
const SPECULAR_DROPOUT: f64 = 0.5;
/// A pixel whose every channel is at least this is saturated.
const SATURATED_LEVEL: u8 = 250;
/// Peak amplitude of the colour sensor's noise, in 8-bit levels (triangular distribution).
const COLOR_NOISE_LEVELS: f32 = 3.0;

/// Hash streams, so that different noises of one frame are independent.
const STREAM_COLOR: u64 = 1;
const STREAM_DEPTH: u64 = 2;
const STREAM_TEXTURE: u64 = 3;

/// The exact scene behind each pixel of a rendered view.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// True depth (z) of the surface seen at each pixel, metres.
    pub depth_m: Vec<f32>,
    /// Label of the surface seen at each pixel ([`crate::scene::label`]).
    pub labels: Vec<u32>,
}

/// Pixel rays: `x / z` per column and `y / z` per row.
struct Rays {
    x: Vec<f32>,
    y: Vec<f32>,
}

impl Rays {
    fn new(k: &Intrinsics) -> Self {
        let x = (0..k.width)
            .map(|u| ((f64::from(u) - k.cx) / k.fx) as f32)
            .collect();
        let y = (0..k.height)
            .map(|v| ((f64::from(v) - k.cy) / k.fy) as f32)
            .collect();
        Self { x, y }
    }
}

/// The pixel rectangle `(u0, u1, v0, v1)` (inclusive) that a camera-frame box may cover, clipped to the
/// image when `clip`; `None` when it is off-image or crosses the near plane.
pub(crate) fn pixel_bounds(
    lo: [f32; 3],
    hi: [f32; 3],
    k: &Intrinsics,
    clip: bool,
) -> Option<(i32, i32, i32, i32)> {
    if lo[2] <= NEAR_PLANE_M {
        return None;
    }
    let (fx, fy, cx, cy) = (k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32);
    let (mut u_lo, mut u_hi, mut v_lo, mut v_hi) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
    // The box's projection is the hull of its corners' projections.
    for x in [lo[0], hi[0]] {
        for z in [lo[2], hi[2]] {
            let u = fx * x / z + cx;
            u_lo = u_lo.min(u);
            u_hi = u_hi.max(u);
        }
    }
    for y in [lo[1], hi[1]] {
        for z in [lo[2], hi[2]] {
            let v = fy * y / z + cy;
            v_lo = v_lo.min(v);
            v_hi = v_hi.max(v);
        }
    }
    let (w, h) = (k.width as i32, k.height as i32);
    let (mut u0, mut u1, mut v0, mut v1) = (
        u_lo.floor().max(-1e6) as i32,
        u_hi.ceil().min(1e6) as i32,
        v_lo.floor().max(-1e6) as i32,
        v_hi.ceil().min(1e6) as i32,
    );
    if clip {
        (u0, u1, v0, v1) = (u0.max(0), u1.min(w - 1), v0.max(0), v1.min(h - 1));
    }
    (u0 <= u1 && v0 <= v1).then_some((u0, u1, v0, v1))
}

/// Blinn–Phong shading of a surface point seen along `rd` with unit normal `n`, linear RGB.
#[inline]
fn shade(m: &Material, n: [f32; 3], rd: [f32; 3], light: &Lighting) -> [f32; 3] {
    let l = light.direction;
    let ndl = dot(n, l).max(0.0);
    let mut spec = 0.0;
    if m.specular > 0.0 && ndl > 0.0 {
        let v = scale(normalize(rd), -1.0);
        let mut s = dot(n, normalize([l[0] + v[0], l[1] + v[1], l[2] + v[2]])).max(0.0);
        for _ in 0..m.sharpness {
            s *= s;
        }
        spec = m.specular * light.specular * s;
    }
    let diffuse = light.ambient + light.intensity * ndl;
    std::array::from_fn(|i| (m.albedo[i] * diffuse + spec * light.intensity) * light.color[i])
}

/// The frame buffers while drawing.
struct Buffers {
    width: usize,
    z: Vec<f32>,
    color: Vec<[f32; 3]>,
    labels: Vec<u32>,
}

impl Buffers {
    #[inline]
    fn write(&mut self, i: usize, z: f32, color: [f32; 3], label: u32) {
        self.z[i] = z;
        self.color[i] = color;
        self.labels[i] = label;
    }
}

/// Texture value in `[0, 1)` of a 2D cell, for the floor and wall.
fn texture(seed: u64, a: f32, b: f32) -> f32 {
    let h = hash3(
        seed ^ STREAM_TEXTURE,
        a.floor() as i64 as u64,
        b.floor() as i64 as u64,
    );
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Draws the floor and the far wall behind everything, for a camera at `camera` (track frame).
fn draw_background(buf: &mut Buffers, rays: &Rays, camera: [f32; 3], light: &Lighting, seed: u64) {
    const FLOOR: [f32; 3] = [0.42, 0.42, 0.38];
    const WALL: [f32; 3] = [0.50, 0.55, 0.58];
    /// Floor and wall texture cells, metres.
    const CELL_M: f32 = 0.05;
    let [camera_x, camera_y, camera_z] = camera;
    let (floor_y, wall_z) = (CAMERA_HEIGHT_M - camera_y, WALL_Z_M - camera_z);
    for (v, &ry) in rays.y.iter().enumerate() {
        for (u, &rx) in rays.x.iter().enumerate() {
            let floor_z = if ry > 0.0 { floor_y / ry } else { f32::INFINITY };
            let (z, albedo, normal, kind, tex) = if floor_z < wall_z {
                let t = texture(
                    seed,
                    (camera_x + rx * floor_z) / CELL_M,
                    (camera_z + floor_z) / CELL_M,
                );
                (floor_z, FLOOR, [0.0, -1.0, 0.0], Kind::Ground, t)
            } else {
                let t = texture(
                    seed,
                    (camera_x + rx * wall_z) / (4.0 * CELL_M),
                    (camera_y + ry * wall_z) / (4.0 * CELL_M),
                );
                (wall_z, WALL, [0.0, 0.0, -1.0], Kind::Background, t)
            };
            let m = Material {
                albedo: albedo.map(|c| c * (0.8 + 0.4 * tex)),
                specular: 0.0,
                sharpness: 0,
            };
            let color = shade(&m, normal, [rx, ry, 1.0], light);
            buf.write(v * buf.width + u, z, color, label(kind, 0));
        }
    }
}

/// Draws one primitive into the buffers of a camera at `camera` (track frame).
fn draw(buf: &mut Buffers, rays: &Rays, p: &Primitive, camera: [f32; 3], k: &Intrinsics, light: &Lighting) {
    let shape = p.shape.translated(camera.map(|c| -c));
    let (lo, hi) = p.bounds;
    let lo: [f32; 3] = std::array::from_fn(|i| lo[i] - camera[i]);
    let hi: [f32; 3] = std::array::from_fn(|i| hi[i] - camera[i]);
    let Some((u0, u1, v0, v1)) = pixel_bounds(lo, hi, k, true) else {
        return;
    };
    let (u0, u1, v0, v1) = (u0 as usize, u1 as usize, v0 as usize, v1 as usize);
    // The ray test's per-primitive parts once rather than per pixel.
    let prepared = Prepared::new(shape);
    for v in v0..=v1 {
        let ry = rays.y[v];
        for u in u0..=u1 {
            let rd = [rays.x[u], ry, 1.0];
            let i = v * buf.width + u;
            let z = prepared.hit_z(rd);
            // The normal and shading only for the surface that wins the depth test.
            if let Some(z) = z.filter(|&z| z < buf.z[i]) {
                let color = shade(&p.material, shape.normal_at(scale(rd, z), rd), rd, light);
                buf.write(i, z, color, p.label);
            }
        }
    }
}

/// Depth of the first surface the ray `rd = (x/z, y/z, 1)` of a camera at `camera` (track frame) meets
/// among the scene's primitives whose label `skip` does not reject, and its label; `None` when it meets
/// none (the floor and wall are not primitives).
#[must_use]
pub fn first_hit(
    scene: &Scene,
    camera: [f32; 3],
    rd: [f32; 3],
    skip: impl Fn(u32) -> bool,
) -> Option<(f32, u32)> {
    let offset = camera.map(|c| -c);
    // The ray's x over the crop's depth bounds which primitives it can meet.
    let far = (scene.max_z() - camera[2]).max(0.0);
    let (x0, x1) = (camera[0], camera[0] + rd[0] * far);
    scene
        .primitives_between(x0.min(x1), x0.max(x1))
        .filter(|p| !skip(p.label))
        .filter_map(|p| p.shape.translated(offset).hit_z(rd).map(|z| (z, p.label)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

/// Linear light to 8-bit sRGB, tabulated: the final pass converts a million pixels per frame.
struct SrgbTable([u8; SRGB_TABLE_SIZE]);

/// Entries of the sRGB table over linear `[0, 1]` (steps of 1/4096 keep every 8-bit level reachable).
const SRGB_TABLE_SIZE: usize = 4096;

/// The table, built once per process.
fn srgb_table() -> &'static SrgbTable {
    static TABLE: std::sync::OnceLock<SrgbTable> = std::sync::OnceLock::new();
    TABLE.get_or_init(SrgbTable::new)
}

impl SrgbTable {
    fn new() -> Self {
        Self(std::array::from_fn(|i| {
            let c = i as f64 / (SRGB_TABLE_SIZE - 1) as f64;
            (srgb_from_linear(c) * 255.0).round() as u8
        }))
    }

    #[inline]
    fn get(&self, linear: f32) -> u8 {
        let i = (linear.clamp(0.0, 1.0) * (SRGB_TABLE_SIZE - 1) as f32 + 0.5) as usize;
        self.0[i.min(SRGB_TABLE_SIZE - 1)]
    }
}

/// Renders the view of a camera at `camera` (track frame, metres; looking along +z) for frame `frame`: the colour image
/// as the camera records it (white-balanced, sRGB, with sensor noise) and the exact scene behind it.
///
/// Steps: 1. floor and wall for every pixel; 2. every primitive near the view, ray-cast inside its
/// projected bounds against the z-buffer; 3. white balance, sRGB encoding and sensor noise.
#[must_use]
pub fn render(
    scene: &Scene,
    k: &Intrinsics,
    camera: [f64; 3],
    light: &Lighting,
    seed: u64,
    frame: u64,
) -> (RgbImage, Rendered) {
    let (w, h) = (k.width as usize, k.height as usize);
    let rays = Rays::new(k);
    let mut buf = Buffers {
        width: w,
        z: vec![f32::INFINITY; w * h],
        color: vec![[0.0; 3]; w * h],
        labels: vec![0; w * h],
    };
    let cam = camera.map(|c| c as f32);
    // 1. Background.
    draw_background(&mut buf, &rays, cam, light, seed);
    // 2. The crop: everything within the widest view of the nearest ridges.
    let half_view = (scene.max_z() - cam[2]).max(0.0) * (k.cx.max(f64::from(k.width) - k.cx) / k.fx) as f32;
    for p in scene.primitives_between(cam[0] - half_view, cam[0] + half_view) {
        draw(&mut buf, &rays, p, cam, k, light);
    }
    // 3. Camera: white balance (partial), sRGB, noise.
    let table = srgb_table();
    let gain = light.color.map(|c| c.powf(-WHITE_BALANCE_STRENGTH));
    let gain = [gain[0] / gain[1], 1.0, gain[2] / gain[1]];
    let mut rgb = Vec::with_capacity(w * h * 3);
    for (i, c) in buf.color.iter().enumerate() {
        let noise = hash3(seed ^ STREAM_COLOR, frame, i as u64);
        for ch in 0..3 {
            let a = ((noise >> (16 * ch)) & 0xFF) as f32;
            let b = ((noise >> (16 * ch + 8)) & 0xFF) as f32;
            let n = (a + b - 255.0) / 255.0 * COLOR_NOISE_LEVELS;
            let level = f32::from(table.get(c[ch] * gain[ch])) + n;
            rgb.push(level.round().clamp(0.0, 255.0) as u8);
        }
    }
    let rgb = RgbImage::new(k.width, k.height, rgb).unwrap_or_else(|_| unreachable!("buffer sized from k"));
    (
        rgb,
        Rendered {
            depth_m: buf.z,
            labels: buf.labels,
        },
    )
}

/// The depth image a RealSense D435 would record of a rendered view.
///
/// Steps per row: 1. infrared-stereo occlusion (background seen by one infrared camera only); 2. range
/// limits; 3. dropouts on saturated highlights and random speckle; 4. noise growing with z²; 5. quantising
/// to the depth scale.
#[must_use]
pub fn sense_depth(
    r: &Rendered,
    rgb: &RgbImage,
    k: &Intrinsics,
    scale_m: f64,
    seed: u64,
    frame: u64,
) -> DepthImage {
    let (w, h) = (k.width as usize, k.height as usize);
    let (bf, scale) = (IR_BASELINE_M * k.fx as f32, scale_m as f32);
    let mut out = vec![0u16; w * h];
    let rgb = rgb.as_bytes();
    for v in 0..h {
        let row = v * w;
        // Leftmost position in the right infrared image reached so far by pixels to the right.
        let mut min_right = f32::INFINITY;
        for u in (0..w).rev() {
            let i = row + u;
            let z = r.depth_m[i];
            let x_right = u as f32 - bf / z;
            let occluded = min_right < x_right - 0.5;
            min_right = min_right.min(x_right);
            if occluded || !(MIN_SENSOR_DEPTH_M..=MAX_SENSOR_DEPTH_M).contains(&z) {
                continue;
            }
            let hsh = hash3(seed ^ STREAM_DEPTH, frame, i as u64);
            let coin = (hsh >> 11) as f64 / (1u64 << 53) as f64;
            let saturated = rgb[3 * i..3 * i + 3].iter().all(|&c| c >= SATURATED_LEVEL);
            if coin < DEPTH_DROPOUT || (saturated && coin < SPECULAR_DROPOUT) {
                continue;
            }
            let noisy = z + DEPTH_NOISE_PER_M * z * z * bounded_normal(mix_again(hsh));
            let units = (noisy / scale).round().clamp(1.0, f32::from(u16::MAX)) as u16;
            out[i] = units;
        }
    }
    DepthImage::new(k.width, k.height, out, scale_m).unwrap_or_else(|_| unreachable!("buffer sized from k"))
}

/// A second independent hash from the first (the dropout coin and the noise must not share bits).
fn mix_again(h: u64) -> u64 {
    truss_core::rng::mix64(h ^ 0xD1B5_4A32_D192_ED03)
}

/// Pixels of one truss: how many are visible and their bounding rectangle.
#[derive(Debug, Clone, Copy)]
struct Extent {
    pixels: u32,
    u0: i32,
    u1: i32,
    v0: i32,
    v1: i32,
}

impl Extent {
    fn new() -> Self {
        Self {
            pixels: 0,
            u0: i32::MAX,
            u1: i32::MIN,
            v0: i32::MAX,
            v1: i32::MIN,
        }
    }

    fn add(&mut self, u: i32, v: i32) {
        self.pixels += 1;
        self.u0 = self.u0.min(u);
        self.u1 = self.u1.max(u);
        self.v0 = self.v0.min(v);
        self.v1 = self.v1.max(v);
    }

    fn bbox(&self) -> BBox {
        BBox::new(
            self.u0 as f32 - 0.5,
            self.v0 as f32 - 0.5,
            self.u1 as f32 + 0.5,
            self.v1 as f32 + 0.5,
        )
    }
}

/// The pixels a set of shapes (camera frame) would cover with nothing in front and no image border.
fn coverage(shapes: &[Shape], k: &Intrinsics) -> Extent {
    let mut ext = Extent::new();
    // Each shape's pixel rectangle, so that a pixel is ray-tested only against the shapes that may cover it.
    let prepared: Vec<(Prepared, (i32, i32, i32, i32))> = shapes
        .iter()
        .filter_map(|&s| {
            let (lo, hi) = s.bounds();
            pixel_bounds(lo, hi, k, false).map(|r| (Prepared::new(s), r))
        })
        .collect();
    let Some((u0, u1, v0, v1)) = prepared
        .iter()
        .map(|p| p.1)
        .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1), a.2.min(b.2), a.3.max(b.3)))
    else {
        return ext;
    };
    for v in v0..=v1 {
        let ry = ((f64::from(v) - k.cy) / k.fy) as f32;
        for u in u0..=u1 {
            let rx = ((f64::from(u) - k.cx) / k.fx) as f32;
            let covered = prepared.iter().any(|(s, r)| {
                (r.0..=r.1).contains(&u) && (r.2..=r.3).contains(&v) && s.hit_z([rx, ry, 1.0]).is_some()
            });
            if covered {
                ext.add(u, v);
            }
        }
    }
    ext
}

/// Camera-frame spheroid of a fruit seen from a camera at `camera` (track frame).
fn fruit_in_camera(scene: &Scene, fruit: usize, camera: [f32; 3]) -> Shape {
    scene.fruit_shape(fruit).translated(camera.map(|c| -c))
}

/// The pixels a truss's fruit would cover with nothing in front and no image border.
fn full_extent(scene: &Scene, truss: usize, k: &Intrinsics, camera: [f32; 3]) -> Extent {
    let shapes: Vec<Shape> = scene
        .truss_fruits(truss)
        .map(|f| fruit_in_camera(scene, f, camera))
        .collect();
    coverage(&shapes, k)
}

/// The box a target truss's fruit would cover in a view from a camera at `camera` (track frame) with
/// nothing in front and no image border, or `None` when none of it is in front of the camera.
#[must_use]
pub fn unoccluded_box(scene: &Scene, truss: usize, k: &Intrinsics, camera: [f64; 3]) -> Option<BBox> {
    let ext = full_extent(scene, truss, k, camera.map(|c| c as f32));
    (ext.pixels > 0).then(|| ext.bbox())
}

/// Share of a truss's unoccluded area below which it is not scored (seed 000 §2.1 labels only trusses
/// that are at least half visible).
pub const MIN_SCORED_VISIBILITY: f32 = 0.5;
/// MOTChallenge class of a truss in truss's ground truth.
pub const TRUSS_MOT_CLASS: i32 = 1;

/// Every truss and fruit, on every ridge, with visible pixels in a rendered view: a box tight around its
/// visible fruit pixels ([`Kind::Fruit`]; a fruit's calyx is not counted), its visible share of its unoccluded, unclipped pixels, and whether the image border
/// cuts it. Trusses come first, then fruit, each in id order.
#[must_use]
pub fn object_boxes(scene: &Scene, r: &Rendered, k: &Intrinsics, camera: [f64; 3], frame: u64) -> Vec<GtBox> {
    let w = k.width as usize;
    let mut trusses: BTreeMap<usize, Extent> = BTreeMap::new();
    let mut fruits: BTreeMap<usize, Extent> = BTreeMap::new();
    for (i, &l) in r.labels.iter().enumerate() {
        let (kind, fruit) = unlabel(l);
        if kind != Kind::Fruit {
            continue;
        }
        let (u, v) = ((i % w) as i32, (i / w) as i32);
        trusses
            .entry(scene.fruit_truss[fruit])
            .or_insert_with(Extent::new)
            .add(u, v);
        fruits.entry(fruit).or_insert_with(Extent::new).add(u, v);
    }
    let cam = camera.map(|c| c as f32);
    let (wi, hi) = (k.width as i32, k.height as i32);
    let make = |class: Class, id: u64, ridge: u8, seen: &Extent, full: &Extent| {
        let visibility = (seen.pixels as f32 / full.pixels.max(seen.pixels) as f32).min(1.0);
        let cut = full.u0 < 0 || full.v0 < 0 || full.u1 >= wi || full.v1 >= hi;
        GtBox {
            frame,
            class,
            id,
            ridge,
            bbox: seen.bbox(),
            visibility,
            cut,
        }
    };
    let mut out = Vec::with_capacity(trusses.len() + fruits.len());
    for (&t, seen) in &trusses {
        let truth = &scene.truth.trusses[t];
        out.push(make(
            Class::Truss,
            truth.id,
            truth.ridge,
            seen,
            &full_extent(scene, t, k, cam),
        ));
    }
    for (&f, seen) in &fruits {
        let truth = &scene.truth.fruits[f];
        let class = if truth.mature {
            Class::FruitMature
        } else {
            Class::FruitImmature
        };
        let ridge = scene.truth.trusses[scene.fruit_truss[f]].ridge;
        let full = coverage(&[fruit_in_camera(scene, f, cam)], k);
        out.push(make(class, truth.id, ridge, seen, &full));
    }
    out
}

/// The MOTChallenge ground-truth boxes of the target-ridge trusses among a view's objects: tight around each
/// truss's visible fruit pixels; `consider = 0` when the truss is cut by the image border or less than half
/// visible; visibility = visible / unoccluded pixels. Frames are 1-based.
#[must_use]
pub fn truss_boxes(objects: &[GtBox]) -> Vec<MotRecord> {
    objects
        .iter()
        .filter(|b| b.class == Class::Truss && b.ridge == 0)
        .map(|b| {
            let consider = !b.cut && b.visibility >= MIN_SCORED_VISIBILITY;
            MotRecord {
                frame: b.frame + 1,
                id: b.id,
                bbox: b.bbox,
                mark: if consider { 1.0 } else { 0.0 },
                class: TRUSS_MOT_CLASS,
                visibility: b.visibility,
            }
        })
        .collect()
}
