//! The procedural greenhouse: plants on three ridges, with stems, leaves, trusses and fruit, as render
//! primitives plus their ground truth.
//!
//! Track frame (docs/design.md §4): x along the robot's travel from the camera's first position, y down from the
//! camera's height, z from the camera toward the target ridge. The camera looks along +z.

use truss_io::{GroundTruth, GtFruit, GtTruss};

use truss_core::rng::Rng;

use crate::fruit::{FruitGeometry, TrussTilt};

/// A fruit is mature (red) from this ripeness on; below it is immature (green). The fruit's colour crosses
/// from green-dominant to red-dominant exactly here, so the label matches what an annotator sees.
pub const MATURE_RIPENESS: f64 = 0.5;

/// Plant spacing along a ridge, metres (seed 000 §2.1: 25–35 cm).
const PLANT_SPACING_M: (f64, f64) = (0.25, 0.35);
/// Fruits per truss (seed 000 Table 1: 4–14, mean about 10).
const FRUITS_PER_TRUSS: (f64, f64, f64) = (4.0, 14.0, 10.0);
/// Spread of the fruit count around its mean.
const FRUITS_PER_TRUSS_SD: f64 = 2.5;
/// Fruit diameters, metres (the issue: 4–7 cm).
const FRUIT_DIAMETER_M: (f64, f64) = (0.04, 0.07);
/// Probability that a plant carries a second truss in the camera's height band.
const SECOND_TRUSS_PROBABILITY: f64 = 0.45;
/// Ripeness stage of a whole truss, drawn uniformly; with the proximal–distal gradient below this gives
/// about a quarter of the fruit mature.
const TRUSS_STAGE: (f64, f64) = (-0.14, 0.74);
/// Ripeness difference between the proximal and the distal fruit of a truss (proximal fruit ripen first).
const PROXIMAL_DISTAL_GRADIENT: f64 = 0.6;
/// Depth of the far side of the target ridge behind its near plane, metres: the double row of a ridge.
const FAR_SIDE_OFFSET_M: (f64, f64) = (0.36, 0.42);
/// Nearest a background fruit's surface may come to the camera, metres: the far side's trusses hang into
/// the far aisle, and any that would still reach nearer are moved back, so seed 000's 70 cm gate separates
/// the ridges with a margin of more than 3.4 depth-noise standard deviations.
pub const BACKGROUND_MIN_SURFACE_Z_M: f64 = 0.74;
/// Distance from the target ridge to the next ridge, metres (seed 000 §2.1: rows 80–95 cm apart).
const NEXT_RIDGE_OFFSET_M: (f64, f64) = (0.80, 0.95);
/// Extra length of scene beyond both ends of the track, metres, so that the first and last frames are full.
const SCENE_MARGIN_M: f64 = 1.6;
/// Height band of truss centroids around the camera axis, metres (standard deviation, limit).
const TRUSS_HEIGHT_BAND_M: (f64, f64) = (0.03, 0.06);
/// Fruit spacing in a truss relative to its mean diameter: the largest fruit is 8% above the mean plus
/// noise, so 1.12 keeps fruit from intersecting.
const TRUSS_PACKING: f64 = 1.12;

/// Tries to hang a truss clear of the fruit already grown before it is left out.
const PLACEMENT_TRIES: usize = 8;
/// How far back along the row a new truss's fruit are checked against the fruit already grown, metres.
/// No fruit hangs more than 0.5 m along the row from its stem (peduncle, rachis and side column, plus a
/// radius), and plants are grown in order of x: once a fruit more than 1.6 m behind the new stem is
/// reached, its stem and every earlier one lie more than 1.1 m behind, so all their fruit are clear.
const TRUSS_REACH_M: f64 = 1.6;

/// Random stream of the scene's layout; ridges use the next three.
const SCENE_STREAM: u64 = 0x5CE4E;
/// Random stream of the fruit's shapes (axis, oblateness, calyx, pedicel), one per ridge from this on: apart
/// from the layout's, so the greenhouse's layout is the one grown before fruit had shapes.
const SHAPE_STREAM: u64 = 0x5AA9E;

/// Kind of surface, in the top bits of a pixel label.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Kind {
    /// Greenhouse wall and roof far behind the crop.
    Background = 0,
    /// The floor.
    Ground = 1,
    /// A leaflet.
    Leaf = 2,
    /// A main stem or a leaf's midrib.
    Stem = 3,
    /// A truss's peduncle or rachis; the index is the truss's index.
    Peduncle = 4,
    /// A fruit; the index is the fruit's index.
    Fruit = 5,
    /// A fruit's pedicel from its calyx through the knuckle to the rachis; the index is the fruit's index.
    Pedicel = 6,
    /// A fruit's calyx (the green disc on its top and its sepals); the index is the fruit's index. Fruit
    /// boxes and visible shares count [`Kind::Fruit`] pixels only.
    Calyx = 7,
}

/// Bits of a label that hold the object index.
const INDEX_BITS: u32 = 28;

/// A pixel label: what surface is seen and, for fruit, their parts and peduncles, which object.
#[must_use]
pub fn label(kind: Kind, index: usize) -> u32 {
    let i = index as u32 & ((1 << INDEX_BITS) - 1);
    ((kind as u32) << INDEX_BITS) | i
}

/// The kind and index of a label made by [`label`].
#[must_use]
pub fn unlabel(label: u32) -> (Kind, usize) {
    let kind = match label >> INDEX_BITS {
        1 => Kind::Ground,
        2 => Kind::Leaf,
        3 => Kind::Stem,
        4 => Kind::Peduncle,
        5 => Kind::Fruit,
        6 => Kind::Pedicel,
        7 => Kind::Calyx,
        _ => Kind::Background,
    };
    (kind, (label & ((1 << INDEX_BITS) - 1)) as usize)
}

pub use crate::shape::{Material, Primitive, Shape};

fn f32s(v: [f64; 3]) -> [f32; 3] {
    v.map(|x| x as f32)
}

/// The whole greenhouse stretch: render primitives, sorted along the track, and the ground truth.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Distance from the camera to the target ridge plane, metres.
    pub ridge_distance_m: f64,
    /// Ground truth of every truss and fruit (ids are indices + 1).
    pub truth: GroundTruth,
    /// For each fruit, the index of its truss.
    pub fruit_truss: Vec<usize>,
    /// Primitives sorted by the low x of their bounds.
    primitives: Vec<Primitive>,
    /// The widest primitive along x, metres.
    max_width_x: f32,
    /// The farthest point of any primitive from the camera plane, metres.
    max_z: f32,
    /// Shape, calyx and pedicel of each fruit, track frame.
    fruit_geometry: Vec<FruitGeometry>,
    /// For each truss, the range of its fruit indices.
    truss_fruit_ranges: Vec<std::ops::Range<usize>>,
}

/// Colour of a fruit at a ripeness: green, through yellow at [`MATURE_RIPENESS`], orange, to red. Red minus
/// green grows monotonically, so the colour class flips exactly at the maturity threshold.
#[must_use]
pub fn fruit_albedo(ripeness: f64) -> [f32; 3] {
    const STOPS: [(f64, [f32; 3]); 5] = [
        (0.0, [0.10, 0.28, 0.04]),
        (0.4, [0.20, 0.30, 0.05]),
        (MATURE_RIPENESS, [0.32, 0.32, 0.05]),
        (0.62, [0.50, 0.22, 0.04]),
        (1.0, [0.48, 0.04, 0.03]),
    ];
    let r = ripeness.clamp(0.0, 1.0);
    let i = STOPS
        .iter()
        .rposition(|(t, _)| *t <= r)
        .unwrap_or(0)
        .min(STOPS.len() - 2);
    let ((t0, c0), (t1, c1)) = (STOPS[i], STOPS[i + 1]);
    let f = ((r - t0) / (t1 - t0)) as f32;
    std::array::from_fn(|k| c0[k] + (c1[k] - c0[k]) * f)
}

const LEAF: Material = Material {
    albedo: [0.045, 0.15, 0.03],
    specular: 0.12,
    sharpness: 3,
};
pub(crate) const STEM: Material = Material {
    albedo: [0.11, 0.20, 0.05],
    specular: 0.05,
    sharpness: 2,
};
const FRUIT_SPECULAR: f32 = 1.0;
/// Highlight exponent 2^6 = 64: tomato skin is glossy.
const FRUIT_SHARPNESS: u8 = 6;

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    a.map(|x| x * s)
}

fn normalized(a: [f64; 3]) -> [f64; 3] {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    if n > 0.0 {
        scale(a, 1.0 / n)
    } else {
        [0.0, 0.0, 1.0]
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Builds a scene as it grows: primitives and ground truth.
struct Builder {
    rng: Rng,
    /// The fruit shapes' own stream ([`SHAPE_STREAM`]).
    shape_rng: Rng,
    fruit_geometry: Vec<FruitGeometry>,
    primitives: Vec<Primitive>,
    truth: GroundTruth,
    fruit_truss: Vec<usize>,
    next_plant: u64,
}

impl Builder {
    fn push(&mut self, shape: Shape, material: Material, label: u32) {
        self.primitives.push(Primitive::new(shape, material, label));
    }

    fn capsule(&mut self, a: [f64; 3], b: [f64; 3], radius: f64, material: Material, label: u32) {
        let radius = radius as f32;
        self.push(
            Shape::Capsule {
                a: f32s(a),
                b: f32s(b),
                radius,
            },
            material,
            label,
        );
    }

    /// One ridge side: plants from `x0` to `x1` on the plane `z = plane_z`.
    fn ridge(&mut self, ridge: u8, plane_z: f64, x0: f64, x1: f64) {
        let mut x = x0 + self.rng.uniform(0.0, PLANT_SPACING_M.1);
        while x < x1 {
            let plant = self.next_plant;
            self.next_plant += 1;
            let z = plane_z + (self.rng.normal() * 0.01).clamp(-0.02, 0.02);
            self.stem(x, z);
            self.truss(ridge, plant, x, z);
            if self.rng.chance(SECOND_TRUSS_PROBABILITY) {
                self.truss(ridge, plant, x, z);
            }
            for _ in 0..self.rng.int(4, 6) {
                self.leaf(x, z);
            }
            x += self.rng.uniform(PLANT_SPACING_M.0, PLANT_SPACING_M.1);
        }
    }

    /// A main stem: a slightly wavy vertical chain of capsules.
    fn stem(&mut self, x: f64, z: f64) {
        let radius = self.rng.uniform(0.005, 0.007);
        let mut p = [x, -0.7, z];
        for _ in 0..10 {
            let q = [
                p[0] + self.rng.normal() * 0.008,
                p[1] + 0.14,
                z + self.rng.normal() * 0.005,
            ];
            self.capsule(p, q, radius, STEM, label(Kind::Stem, 0));
            p = q;
        }
    }

    /// A compound leaf: a midrib from the stem with pairs of leaflets.
    fn leaf(&mut self, x: f64, z: f64) {
        let side = if self.rng.chance(0.5) { 1.0 } else { -1.0 };
        let origin = [x, self.rng.uniform(-0.55, 0.5), z];
        let dir = normalized([side, self.rng.uniform(-0.6, 0.5), self.rng.uniform(-0.35, 0.25)]);
        let length = self.rng.uniform(0.2, 0.35);
        let tip = add(origin, scale(dir, length));
        self.capsule(origin, tip, 0.0025, STEM, label(Kind::Stem, 0));
        let shade = self.rng.uniform(0.8, 1.2);
        let albedo = LEAF.albedo.map(|c| c * shade as f32);
        let material = Material { albedo, ..LEAF };
        let pairs = self.rng.int(3, 5);
        for k in 0..pairs {
            let t = length * (0.3 + 0.7 * f64::from(k) / f64::from(pairs));
            for s in [-1.0, 1.0] {
                let half_len = self.rng.uniform(0.025, 0.045);
                let half_width = half_len * self.rng.uniform(0.45, 0.6);
                // Leaflets point outward from the midrib, tilted about it.
                let out = normalized(add(scale(dir, 0.5), [0.0, s * 0.8, self.rng.uniform(-0.3, 0.3)]));
                let normal = normalized([self.rng.uniform(-0.6, 0.6), self.rng.uniform(-0.6, 0.6), -1.0]);
                let across = normalized(cross(normal, out));
                let along = normalized(cross(across, normal));
                let center = add(add(origin, scale(dir, t)), scale(along, half_len * 0.9));
                let shape = Shape::Leaflet {
                    center: f32s(center),
                    along: f32s(scale(along, half_len)),
                    across: f32s(scale(across, half_width)),
                };
                self.push(shape, material, label(Kind::Leaf, 0));
            }
        }
    }

    /// A truss hanging from the stem at `(x, z)`: peduncle, rachis, pedicels and fruit.
    fn truss(&mut self, ridge: u8, plant: u64, x: f64, z: f64) {
        let rng = &mut self.rng;
        let truss_index = self.truth.trusses.len();
        let n = (FRUITS_PER_TRUSS.2 + rng.normal() * FRUITS_PER_TRUSS_SD)
            .round()
            .clamp(FRUITS_PER_TRUSS.0, FRUITS_PER_TRUSS.1) as usize;
        let side = if rng.chance(0.5) { 1.0 } else { -1.0 };
        let mean_d = rng.uniform(0.047, 0.062);
        let stage = rng.uniform(TRUSS_STAGE.0, TRUSS_STAGE.1);
        // 1. Shape relative to the attachment point on the stem.
        // The target ridge's trusses hang toward the camera's aisle, the far side's toward the far aisle.
        let facing = if ridge == 1 { 1.0 } else { -1.0 };
        let peduncle_dir = normalized([side * 0.6, 0.35 + rng.uniform(-0.2, 0.2), 0.45 * facing]);
        let mut p1 = scale(peduncle_dir, rng.uniform(0.04, 0.08));
        let rachis_dir = normalized([
            side * rng.uniform(0.3, 0.9),
            rng.uniform(0.6, 1.0),
            facing * rng.uniform(-0.1, 0.2),
        ]);
        let perp = normalized([-rachis_dir[1], rachis_dir[0], 0.0]);
        let mut fruit = Vec::with_capacity(n);
        for i in 0..n {
            let pos = if n > 1 { i as f64 / (n - 1) as f64 } else { 0.0 };
            let d = (mean_d * (1.08 - 0.16 * pos) + rng.normal() * 0.002)
                .clamp(FRUIT_DIAMETER_M.0, FRUIT_DIAMETER_M.1);
            // Three columns of fruit along the rachis, the middle one set back: spacing in units of the
            // largest fruit, so neighbours touch but never intersect.
            let unit = TRUSS_PACKING * mean_d;
            let along = 0.33 * unit * i as f64 + 0.45 * unit;
            // Rachis sags under the fruit's weight.
            let on_rachis = add(add(p1, scale(rachis_dir, along)), [0.0, 0.4 * along * along, 0.0]);
            let (lateral, back) = match i % 3 {
                0 => (-0.8 * unit, -rng.uniform(0.0, 0.2) * unit),
                1 => (0.0, 0.55 * unit),
                _ => (0.8 * unit, -rng.uniform(0.0, 0.2) * unit),
            };
            // Side columns hang on the aisle side of the rachis, which they mostly hide.
            let center = add(
                on_rachis,
                [perp[0] * lateral, perp[1] * lateral + 0.3 * d, -facing * back],
            );
            let ripeness =
                (stage + PROXIMAL_DISTAL_GRADIENT * (0.5 - pos) + rng.normal() * 0.05).clamp(0.0, 1.0);
            fruit.push((on_rachis, center, d, ripeness));
        }
        // 2. Hang it so that its centroid lies in the camera's height band, clear of the fruit already
        // hanging: fruit are solid, so trusses of one plant or of neighbours may touch but never
        // interpenetrate. Every try draws a new height, and every second one mirrors the truss to the
        // plant's other side; a truss that finds no free place is not grown.
        let centroid_y = fruit.iter().map(|f| f.1[1]).sum::<f64>() / n as f64;
        let nearest = fruit
            .iter()
            .map(|f| f.1[2] - f.2 / 2.0)
            .fold(f64::INFINITY, f64::min);
        let push_back = if ridge == 0 {
            0.0
        } else {
            (BACKGROUND_MIN_SURFACE_Z_M - (z + 0.01 * facing + nearest)).max(0.0)
        };
        let mut placed = None;
        for attempt in 0..PLACEMENT_TRIES {
            if attempt % 2 == 1 {
                p1[0] = -p1[0];
                for f in &mut fruit {
                    f.0[0] = -f.0[0];
                    f.1[0] = -f.1[0];
                }
            }
            let target_y = (self.rng.normal() * TRUSS_HEIGHT_BAND_M.0)
                .clamp(-TRUSS_HEIGHT_BAND_M.1, TRUSS_HEIGHT_BAND_M.1);
            let attach = [x, target_y - centroid_y, z + 0.01 * facing + push_back];
            if self.clear_of_fruit(attach, &fruit) {
                placed = Some(attach);
                break;
            }
        }
        let Some(attach) = placed else {
            return;
        };
        // 3. Emit primitives and ground truth.
        let ped = label(Kind::Peduncle, truss_index);
        let p1w = add(attach, p1);
        self.capsule(attach, p1w, 0.003, STEM, ped);
        let last = fruit.last().map_or(p1w, |f| add(attach, f.0));
        self.capsule(p1w, last, 0.0025, STEM, ped);
        let (mut mature, mut immature, mut sum) = (0_u32, 0_u32, [0.0; 3]);
        let tilt = TrussTilt::draw(&mut self.shape_rng);
        for (on_rachis, center, d, ripeness) in fruit {
            let c = add(attach, center);
            let is_mature = ripeness >= MATURE_RIPENESS;
            if is_mature {
                mature += 1;
            } else {
                immature += 1;
            }
            sum = add(sum, c);
            let geometry = FruitGeometry::grow(&mut self.shape_rng, tilt, c, add(attach, on_rachis), d);
            self.emit_fruit(geometry, ripeness, truss_index);
        }
        let position_m = scale(sum, 1.0 / f64::from(mature + immature));
        self.truth.trusses.push(GtTruss {
            id: truss_index as u64 + 1,
            plant,
            position_m,
            mature,
            immature,
            ridge,
        });
    }

    /// Adds a fruit of truss `truss_index`: its calyx, pedicel and spheroid, and its ground truth.
    fn emit_fruit(&mut self, geometry: FruitGeometry, ripeness: f64, truss_index: usize) {
        let fruit_index = self.truth.fruits.len();
        for (shape, material, is_pedicel) in geometry.parts(STEM) {
            let kind = if is_pedicel { Kind::Pedicel } else { Kind::Calyx };
            self.push(shape, material, label(kind, fruit_index));
        }
        let material = Material {
            albedo: fruit_albedo(ripeness),
            specular: FRUIT_SPECULAR,
            sharpness: FRUIT_SHARPNESS,
        };
        self.push(geometry.shape(), material, label(Kind::Fruit, fruit_index));
        self.fruit_geometry.push(geometry);
        self.truth.fruits.push(GtFruit {
            id: fruit_index as u64 + 1,
            truss_id: truss_index as u64 + 1,
            position_m: geometry.center,
            diameter_m: 2.0 * geometry.equatorial_radius_m,
            ripeness,
            mature: ripeness >= MATURE_RIPENESS,
        });
        self.fruit_truss.push(truss_index);
    }

    /// Whether a truss's `fruit` (rachis point, centre, diameter, ripeness; relative to `attach`) hung at
    /// `attach` would intersect no fruit already grown.
    fn clear_of_fruit(&self, attach: [f64; 3], fruit: &[([f64; 3], [f64; 3], f64, f64)]) -> bool {
        // Fruit are grown ridge by ridge in order of x, so the ones within reach are the last ones (the
        // previous ridge's last fruit lie at the far end of the row).
        let near = self
            .truth
            .fruits
            .iter()
            .rev()
            .take_while(|g| (g.position_m[0] - attach[0]).abs() < TRUSS_REACH_M);
        for g in near {
            for f in fruit {
                let c = add(attach, f.1);
                let d = [0, 1, 2].map(|k| c[k] - g.position_m[k]);
                let gap = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                if gap < (f.2 + g.diameter_m) / 2.0 {
                    return false;
                }
            }
        }
        true
    }
}

impl Scene {
    /// Generates the greenhouse along `length_m` of track for a seed.
    #[must_use]
    pub fn generate(seed: u64, length_m: f64, ridge_distance_m: Option<f64>) -> Self {
        let mut rng = Rng::new(seed, SCENE_STREAM);
        let d = ridge_distance_m.unwrap_or_else(|| rng.uniform(0.40, 0.50));
        let far_side = d + rng.uniform(FAR_SIDE_OFFSET_M.0, FAR_SIDE_OFFSET_M.1);
        let next_ridge = d + rng.uniform(NEXT_RIDGE_OFFSET_M.0, NEXT_RIDGE_OFFSET_M.1);
        let mut b = Builder {
            rng,
            shape_rng: Rng::new(seed, SHAPE_STREAM),
            fruit_geometry: Vec::new(),
            primitives: Vec::new(),
            truth: GroundTruth::default(),
            fruit_truss: Vec::new(),
            next_plant: 1,
        };
        let (x0, x1) = (-SCENE_MARGIN_M, length_m + SCENE_MARGIN_M);
        // Each ridge draws from its own stream, planted from the start of the row, so a longer run of the
        // same seed begins with exactly the same greenhouse.
        for (ridge, plane) in [(0, d), (1, far_side), (2, next_ridge)] {
            b.rng = Rng::new(seed, SCENE_STREAM + 1 + u64::from(ridge));
            b.shape_rng = Rng::new(seed, SHAPE_STREAM + 1 + u64::from(ridge));
            b.ridge(ridge, plane, x0, x1);
        }
        Self::assemble(b, d)
    }

    /// A scene built by hand from fruit (with their ripeness) of one truss on the target ridge, plus any
    /// other primitives (e.g. a leaf in front of a fruit): for tests with exact geometry.
    #[must_use]
    pub fn hand_built(
        ridge_distance_m: f64,
        fruits: &[(FruitGeometry, f64)],
        others: Vec<Primitive>,
    ) -> Self {
        let mut b = Builder {
            rng: Rng::new(0, SCENE_STREAM),
            shape_rng: Rng::new(0, SHAPE_STREAM),
            fruit_geometry: Vec::new(),
            primitives: others,
            truth: GroundTruth::default(),
            fruit_truss: Vec::new(),
            next_plant: 1,
        };
        let mut sum = [0.0; 3];
        for &(g, ripeness) in fruits {
            b.emit_fruit(g, ripeness, 0);
            sum = add(sum, g.center);
        }
        let mature = b.truth.fruits.iter().filter(|f| f.mature).count() as u32;
        b.truth.trusses.push(GtTruss {
            id: 1,
            plant: 1,
            position_m: scale(sum, 1.0 / fruits.len().max(1) as f64),
            mature,
            immature: fruits.len() as u32 - mature,
            ridge: 0,
        });
        Self::assemble(b, ridge_distance_m)
    }

    /// The scene of a finished builder: primitives sorted along the track, and the indices.
    fn assemble(mut b: Builder, d: f64) -> Self {
        b.primitives
            .sort_by(|p, q| p.bounds.0[0].total_cmp(&q.bounds.0[0]));
        let max_width_x = b
            .primitives
            .iter()
            .map(|p| p.bounds.1[0] - p.bounds.0[0])
            .fold(0.0, f32::max);
        let max_z = b.primitives.iter().map(|p| p.bounds.1[2]).fold(0.0, f32::max);
        let mut truss_fruit_ranges = vec![0..0; b.truth.trusses.len()];
        for (i, &t) in b.fruit_truss.iter().enumerate() {
            let r = &mut truss_fruit_ranges[t];
            if r.end == 0 {
                r.start = i;
            }
            r.end = i + 1;
        }
        Self {
            ridge_distance_m: d,
            truth: b.truth,
            fruit_truss: b.fruit_truss,
            primitives: b.primitives,
            max_width_x,
            max_z,
            fruit_geometry: b.fruit_geometry,
            truss_fruit_ranges,
        }
    }

    /// The farthest point of the crop from the camera plane, metres.
    #[must_use]
    pub fn max_z(&self) -> f32 {
        self.max_z
    }

    /// The shape, calyx and pedicel of a fruit, by index (track frame).
    #[must_use]
    pub fn fruit(&self, fruit: usize) -> &FruitGeometry {
        &self.fruit_geometry[fruit]
    }

    /// The spheroid of a fruit, by index, as the renderer draws it (track frame).
    #[must_use]
    pub fn fruit_shape(&self, fruit: usize) -> Shape {
        self.fruit_geometry[fruit].shape()
    }

    /// The indices of a truss's fruit (they are contiguous).
    #[must_use]
    pub fn truss_fruits(&self, truss: usize) -> std::ops::Range<usize> {
        self.truss_fruit_ranges[truss].clone()
    }

    /// The primitives whose bounds overlap `x_lo..=x_hi` along the track.
    pub fn primitives_between(&self, x_lo: f32, x_hi: f32) -> impl Iterator<Item = &Primitive> {
        let start = self
            .primitives
            .partition_point(|p| p.bounds.0[0] < x_lo - self.max_width_x);
        let end = self.primitives.partition_point(|p| p.bounds.0[0] <= x_hi);
        self.primitives[start..end.max(start)]
            .iter()
            .filter(move |p| p.bounds.1[0] >= x_lo)
    }

    /// Number of primitives.
    #[must_use]
    pub fn len(&self) -> usize {
        self.primitives.len()
    }

    /// Whether the scene is empty.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.primitives.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_statistics_follow_the_seed() {
        let s = Scene::generate(3, 60.0, None);
        let target: Vec<&GtTruss> = s.truth.trusses.iter().filter(|t| t.ridge == 0).collect();
        let fruits_per: Vec<u32> = target.iter().map(|t| t.mature + t.immature).collect();
        assert!(fruits_per.iter().all(|&n| (4..=14).contains(&n)));
        let mean = f64::from(fruits_per.iter().sum::<u32>()) / fruits_per.len() as f64;
        assert!((9.0..=11.0).contains(&mean), "mean fruits per truss {mean}");
        let mature = s.truth.fruits.iter().filter(|f| f.mature).count() as f64 / s.truth.fruits.len() as f64;
        assert!((0.18..=0.32).contains(&mature), "mature share {mature}");
        assert!(
            s.truth
                .fruits
                .iter()
                .all(|f| (0.04..=0.07).contains(&f.diameter_m))
        );
        assert!((0.40..=0.50).contains(&s.ridge_distance_m));
        // Proximal fruit (first of each truss) are riper than distal ones on average.
        let (mut prox, mut dist, mut n) = (0.0, 0.0, 0.0);
        for t in &s.truth.trusses {
            let fr: Vec<&GtFruit> = s.truth.fruits.iter().filter(|f| f.truss_id == t.id).collect();
            prox += fr[0].ripeness;
            dist += fr[fr.len() - 1].ripeness;
            n += 1.0;
        }
        assert!(
            prox / n > dist / n + 0.3,
            "proximal {} distal {}",
            prox / n,
            dist / n
        );
        // Background ridges are beyond the 70 cm gate, with their fruit surface too.
        for f in &s.truth.fruits {
            let ridge = s.truth.trusses[s.fruit_truss[(f.id - 1) as usize]].ridge;
            let near_surface = f.position_m[2] - f.diameter_m / 2.0;
            if ridge == 0 {
                assert!(near_surface < 0.6);
            } else {
                assert!(near_surface > 0.71, "ridge {ridge} fruit at {near_surface}");
            }
        }
    }

    #[test]
    fn fruit_of_different_trusses_never_intersect() {
        // Every pair of fruit, found by a sweep along x independent of the builder's own scan.
        let s = Scene::generate(4, 60.0, None);
        let mut order: Vec<&GtFruit> = s.truth.fruits.iter().collect();
        order.sort_by(|a, b| a.position_m[0].total_cmp(&b.position_m[0]));
        let max_d = FRUIT_DIAMETER_M.1;
        let mut pairs = 0;
        for (i, a) in order.iter().enumerate() {
            for b in order[i + 1..]
                .iter()
                .take_while(|b| b.position_m[0] - a.position_m[0] < max_d)
            {
                let d = [0, 1, 2].map(|k| a.position_m[k] - b.position_m[k]);
                let gap = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                if a.truss_id != b.truss_id && gap < (a.diameter_m + b.diameter_m) / 2.0 - 1e-9 {
                    pairs += 1;
                }
            }
        }
        assert_eq!(pairs, 0, "intersecting fruit pairs of different trusses");
        // A plant's second truss mostly finds no free place in the height band: about 1.1 trusses per
        // plant at 25-35 cm spacing (3.4 per metre on seed 4; 4.8 when trusses could interpenetrate).
        let per_m =
            s.truth.trusses.iter().filter(|t| t.ridge == 0).count() as f64 / (60.0 + 2.0 * SCENE_MARGIN_M);
        assert!(
            (3.0..=4.0).contains(&per_m),
            "target-ridge trusses per metre {per_m}"
        );
    }

    #[test]
    fn fruit_colour_class_flips_at_maturity() {
        for i in 0..=100 {
            let r = f64::from(i) / 100.0;
            let [red, green, _] = fruit_albedo(r);
            assert_eq!(red > green, r > MATURE_RIPENESS, "ripeness {r}: {red} {green}");
        }
    }

    #[test]
    fn labels_round_trip() {
        for kind in [
            Kind::Background,
            Kind::Ground,
            Kind::Leaf,
            Kind::Stem,
            Kind::Peduncle,
            Kind::Fruit,
            Kind::Pedicel,
            Kind::Calyx,
        ] {
            assert_eq!(unlabel(label(kind, 12345)), (kind, 12345));
        }
    }
}
