//! A simulated season for seed 003 (`truss sim --preset growth`): the same plant captured once a day, each
//! fruit growing along its own logistic curve and ripening through the six USDA stages, with a 40 mm
//! reference sphere in view.
//!
//! Clouds are generated analytically, not rendered: every day, each surface (fruit ellipsoids, the
//! reference sphere, the stem, leaves) is sampled at a fixed spacing; a sample is kept when one of the day's
//! camera poses (an arc of half an orbit, as the seed filmed) sees it (facing the camera, no fruit or ball in
//! the way), displaced along the viewing ray by depth noise that falls with the number of views fused. That
//! is the *fused RGB-D* cloud (metric, plant frame). The *MVS* cloud is the same under a random similarity
//! (scale, rotation, translation) with extra noise and outliers, as an SfM tool's unknown frame and unit.
//! Files: `series.json`, `day_NNN/cloud.ply`, `day_NNN/cloud_mvs.ply`, `day_NNN/poses.csv`, and ground
//! truth in `gt/fruit_days.csv`, `gt/curves.csv`, `gt/transforms.csv`.

use std::fmt::Write as _;
use std::path::Path;

use truss_core::rng::{Rng, hash3};
use truss_core::{Lab, srgb_from_lab};
use truss_io::IoError;
use truss_io::ply::{PlyFormat, PlyProperty, PlyType, write_ply};

mod mvs;
pub use mvs::{Similarity, mvs_cloud, to_ply};

/// Diameter of the reference ball (the seed's ping-pong ball), metres.
pub const REFERENCE_DIAMETER_M: f64 = 0.040;
/// A fruit enters the clouds once its transverse diameter reaches this (mm): smaller, it hides in the calyx.
pub const MIN_VISIBLE_MM: f64 = 6.0;
/// Surface sample spacing of fruit and ball, metres (about a fused D405-class cloud at 0.45 m).
const FRUIT_SPACING_M: f64 = 0.001;
/// Spacing on stem and leaves, metres: dense enough that DBSCAN keeps them (they register SfM days).
const PLANT_SPACING_M: f64 = 0.0015;
/// Depth noise of one view: `σ = DEPTH_NOISE · z²` (metres, z in metres): 0.4 mm at 0.45 m.
const DEPTH_NOISE: f64 = 0.002;
/// Extra noise of the MVS cloud, metres (before its transform).
const MVS_NOISE_M: f64 = 0.0004;
/// Share of outliers added to the MVS cloud.
const MVS_OUTLIERS: f64 = 0.01;
/// Camera poses per day, spread over half an orbit.
const POSES: usize = 9;
/// Camera distance to the plant axis, metres (the seed filmed from up to 60 cm).
const CAMERA_RADIUS_M: f64 = 0.45;
/// Green fruit colour (CIELAB), ripe red, and the ball's white.
const LAB_GREEN: [f64; 3] = [55.0, -20.0, 40.0];
const LAB_RED: [f64; 3] = [45.0, 50.0, 35.0];
const LAB_WHITE: [f64; 3] = [93.0, 0.0, 3.0];
const LAB_LEAF: [f64; 3] = [42.0, -24.0, 30.0];
/// Width of the colour front between green and red, as a share of the fruit's area.
const FRONT: f64 = 0.08;

/// Season presets: the seed compared summer with winter (winter ~10 days later, slower).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Season {
    /// Faster growth and ripening.
    Summer,
    /// Growth rates × 0.8, ripening × 0.5, everything ~10 days later.
    Winter,
}

impl Season {
    /// Parses `summer` / `winter`.
    ///
    /// # Errors
    /// Another name.
    pub fn from_name(s: &str) -> Result<Self, crate::SimError> {
        match s {
            "summer" => Ok(Self::Summer),
            "winter" => Ok(Self::Winter),
            o => Err(crate::SimError::Config(format!(
                "unknown season {o:?}; expected summer or winter"
            ))),
        }
    }

    /// The name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Summer => "summer",
            Self::Winter => "winter",
        }
    }
}

/// Settings of a simulated season.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrowthConfig {
    /// Seed of every random choice.
    pub seed: u64,
    /// Days captured (day 0 … days − 1).
    pub days: u32,
    /// Season.
    pub season: Season,
    /// Plants side by side (1 for a season; more for a large benchmark cloud).
    pub plants: u32,
}

/// One fruit's truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimFruit {
    /// Fruit id.
    pub id: u32,
    /// Truss of the plant (0 upper).
    pub truss: u32,
    /// Position on the truss (0 proximal, the top fruit).
    pub position: u32,
    /// Centre, metres, plant frame (z up).
    pub centre: [f64; 3],
    /// Unit growth (vertical) axis.
    pub axis: [f64; 3],
    /// Vertical over transverse diameter.
    pub shape_ratio: f64,
    /// Size curve (transverse diameter, mm): plateau.
    pub a_mm: f64,
    /// Day of fastest growth.
    pub x0: f64,
    /// Rate per day.
    pub d: f64,
    /// Ripening curve (share of the surface red): midpoint day.
    pub ripen_x0: f64,
    /// Ripening rate per day.
    pub ripen_d: f64,
}

impl SimFruit {
    /// Transverse diameter on `day`, mm (eq. 5).
    #[must_use]
    pub fn transverse_mm(&self, day: f64) -> f64 {
        self.a_mm / (1.0 + (-self.d * (day - self.x0)).exp())
    }

    /// Share of the surface coloured on `day`: a logistic in time, exactly 0 early (a green fruit) and 1
    /// once ripe.
    #[must_use]
    pub fn red_share(&self, day: f64) -> f64 {
        let l = 1.0 / (1.0 + (-self.ripen_d * (day - self.ripen_x0)).exp());
        ((l - 0.02) / 0.96).clamp(0.0, 1.0)
    }

    /// USDA stage name of a red share (none, < 10 %, 10–30 %, 30–60 %, 60–90 %, > 90 %).
    #[must_use]
    pub fn stage_name(red: f64) -> &'static str {
        match red {
            r if r <= 0.0 => "green",
            r if r < 0.1 => "breaker",
            r if r < 0.3 => "turning",
            r if r < 0.6 => "pink",
            r if r < 0.9 => "light_red",
            _ => "red",
        }
    }

    /// The noise-free CIELAB of the surface point whose blossom-end area coordinate is `u` (0 blossom end,
    /// 1 pedicel; uniform over the area), on a day with red share `red`.
    #[must_use]
    pub fn surface_lab(u: f64, red: f64) -> [f64; 3] {
        let w = if red <= 0.0 {
            0.0
        } else {
            ((red - u) / FRONT + 0.5).clamp(0.0, 1.0)
        };
        let w = w * w * (3.0 - 2.0 * w);
        [0, 1, 2].map(|k| LAB_GREEN[k] + w * (LAB_RED[k] - LAB_GREEN[k]))
    }
}

/// A plant: fruit, reference ball, stem and leaves.
#[derive(Debug, Clone, PartialEq)]
pub struct GrowthScene {
    /// Every fruit.
    pub fruit: Vec<SimFruit>,
    /// Reference ball centre, metres.
    pub reference: [f64; 3],
    /// Stem bases (one per plant), metres.
    stems: Vec<[f64; 3]>,
    /// Leaves: centre, half-lengths along x and z (they face −y).
    leaves: Vec<([f64; 3], f64, f64)>,
    config: GrowthConfig,
}

type V3 = [f64; 3];
fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale(a: V3, s: f64) -> V3 {
    a.map(|c| c * s)
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
fn unit(a: V3) -> V3 {
    scale(a, 1.0 / norm(a))
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Smallest gap between two fruit at their final sizes, metres: DBSCAN separates fruit by space.
const FRUIT_GAP_M: f64 = 0.006;
/// Distance between plants, metres.
const PLANT_PITCH_M: f64 = 0.5;

impl GrowthScene {
    /// Draws the plant(s) of `config.seed`.
    #[must_use]
    pub fn new(config: GrowthConfig) -> Self {
        let mut rng = Rng::new(config.seed, 0x6_0000);
        let (rate, ripen_rate, delay): (f64, f64, f64) = match config.season {
            Season::Summer => (1.0, 1.0, 0.0),
            Season::Winter => (0.8, 0.5, 10.0),
        };
        let mut fruit = Vec::new();
        let mut stems = Vec::new();
        let mut leaves = Vec::new();
        let mut reference = [0.0; 3];
        for plant in 0..config.plants {
            let base = [f64::from(plant) * PLANT_PITCH_M, 0.0, 0.0];
            stems.push(base);
            if plant == 0 {
                reference = add(base, [0.0, -0.07, 0.70]);
            }
            for (k, (side, height, x0_truss)) in
                [(1.0, 1.05, 16.0), (-1.0, 0.85, 13.0)].into_iter().enumerate()
            {
                let dir = unit([side, -0.25, -0.35]);
                let mut placed: Vec<(V3, f64)> = Vec::new();
                let n = rng.int(5, 8);
                for j in 0..n {
                    let a_mm = rng.uniform(24.0, 36.0);
                    let radius = a_mm / 2000.0;
                    // 1. Place along the rachis, zig-zag, clear of the fruit before it.
                    let zig = if j % 2 == 0 { 0.012 } else { -0.012 };
                    let mut s = 0.035;
                    let centre = loop {
                        let c = add(
                            add(base, [0.0, 0.0, height]),
                            add(scale(dir, s), [0.0, zig, -0.01]),
                        );
                        if placed
                            .iter()
                            .all(|(p, r)| norm(sub(*p, c)) >= r + radius + FRUIT_GAP_M)
                        {
                            break c;
                        }
                        s += 0.002;
                    };
                    placed.push((centre, radius));
                    let tilt = [rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), -1.0];
                    let x0 = delay + x0_truss + 1.2 * f64::from(j) + rng.uniform(-0.7, 0.7);
                    fruit.push(SimFruit {
                        id: fruit.len() as u32,
                        truss: plant * 2 + k as u32,
                        position: j,
                        centre,
                        axis: unit(tilt),
                        shape_ratio: rng.uniform(0.8, 1.0),
                        a_mm,
                        x0,
                        d: rate * rng.uniform(0.18, 0.28),
                        ripen_x0: x0 + rng.uniform(16.0, 20.0) / ripen_rate.sqrt(),
                        ripen_d: ripen_rate * rng.uniform(0.3, 0.45),
                    });
                }
            }
            for (lx, lz) in [(0.09, 1.15), (-0.09, 0.95), (0.10, 0.78), (-0.08, 1.25)] {
                leaves.push((add(base, [lx, 0.07, lz]), 0.07, 0.035));
            }
        }
        Self {
            fruit,
            reference,
            stems,
            leaves,
            config,
        }
    }

    /// Camera centres of `day` around the first plant: half an orbit in front of it (−y) at two heights,
    /// jittered per day. Other plants are filmed by the same orbit moved along x to them.
    #[must_use]
    pub fn poses(&self, day: u32) -> Vec<V3> {
        let mut rng = Rng::new(self.config.seed, 0x6_1000 + u64::from(day));
        (0..POSES)
            .map(|k| {
                let t = -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * k as f64 / (POSES - 1) as f64;
                let t = t + rng.uniform(-0.05, 0.05);
                let r = CAMERA_RADIUS_M + rng.uniform(-0.03, 0.03);
                // Two heights, alternating: below the lower truss and level with the upper one.
                let z = if k % 2 == 0 { 0.75 } else { 1.05 };
                [r * t.sin(), -r * t.cos(), z + rng.uniform(-0.04, 0.04)]
            })
            .collect()
    }
}

/// One day's fused cloud with each point's truth label (fruit id, −2 ball, −1 plant).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DayCloud {
    /// Points, metres.
    pub points: Vec<V3>,
    /// sRGB colours.
    pub colours: Vec<[u8; 3]>,
    /// Truth label per point.
    pub labels: Vec<i32>,
}

/// Truth label of the reference ball's points.
pub const LABEL_REFERENCE: i32 = -2;
/// Truth label of stem and leaf points.
pub const LABEL_PLANT: i32 = -1;

/// An occluder: centre and radius (fruit and ball).
struct Blocker {
    centre: V3,
    radius: f64,
    label: i32,
}

fn blocked(p: V3, cam: V3, blockers: &[Blocker], own: i32) -> bool {
    let d = sub(cam, p);
    let len = norm(d);
    let u = scale(d, 1.0 / len);
    blockers.iter().any(|b| {
        if b.label == own {
            return false;
        }
        let w = sub(b.centre, p);
        let t = dot(w, u).clamp(0.0, len);
        norm(sub(w, scale(u, t))) < b.radius
    })
}

/// Directions uniform on the sphere from a counter (a Fibonacci lattice): even coverage with no clumps.
fn fibonacci(k: usize, n: usize) -> V3 {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
    let r = (1.0 - z * z).sqrt();
    let phi = golden * k as f64;
    [r * phi.cos(), r * phi.sin(), z]
}

impl GrowthScene {
    /// The fused RGB-D cloud of `day`.
    #[must_use]
    pub fn day_cloud(&self, day: u32) -> DayCloud {
        let cams = self.poses(day);
        let t = f64::from(day);
        // Occluders per plant: a plant's own fruit (and the ball on the first) block its views.
        let plant_of =
            |x: f64| ((x / PLANT_PITCH_M).round().max(0.0) as usize).min(self.stems.len().saturating_sub(1));
        let mut blockers: Vec<Vec<Blocker>> = (0..self.stems.len()).map(|_| Vec::new()).collect();
        for f in self.fruit.iter().filter(|f| f.transverse_mm(t) >= MIN_VISIBLE_MM) {
            let radius = 0.95 * f.shape_ratio * f.transverse_mm(t) / 2000.0;
            blockers[plant_of(f.centre[0])].push(Blocker {
                centre: f.centre,
                radius,
                label: f.id as i32,
            });
        }
        blockers[plant_of(self.reference[0])].push(Blocker {
            centre: self.reference,
            radius: 0.95 * REFERENCE_DIAMETER_M / 2.0,
            label: LABEL_REFERENCE,
        });
        let light = unit([0.3, -0.6, 0.75]);
        let mut out = DayCloud::default();
        let seed = self.config.seed;
        let emit = |p: V3, n: V3, lab: [f64; 3], label: i32, key: u64, out: &mut DayCloud| {
            let plant = plant_of(p[0]);
            let shift = plant as f64 * PLANT_PITCH_M;
            let views: Vec<V3> = cams.iter().map(|c| [c[0] + shift, c[1], c[2]]).collect();
            let seen: Vec<&V3> = views
                .iter()
                .filter(|c| dot(n, unit(sub(**c, p))) > 0.15 && !blocked(p, **c, &blockers[plant], label))
                .collect();
            if seen.is_empty() {
                return;
            }
            let mut rng = Rng::new(hash3(seed, key, u64::from(day)), 0x6_2000);
            let Some(near) = seen
                .iter()
                .copied()
                .min_by(|a, b| norm(sub(**a, p)).total_cmp(&norm(sub(**b, p))))
            else {
                return;
            };
            let ray = unit(sub(p, *near));
            let z = norm(sub(p, *near));
            let sigma = DEPTH_NOISE * z * z / (seen.len() as f64).sqrt();
            let q = add(p, scale(ray, sigma * rng.normal()));
            let shade = 0.75 + 0.25 * dot(n, light).max(0.0);
            let lab = Lab {
                l: lab[0] * shade + 1.5 * rng.normal(),
                a: lab[1] + 1.5 * rng.normal(),
                b: lab[2] + 1.5 * rng.normal(),
            };
            out.points.push(q);
            out.colours.push(srgb_from_lab(lab));
            out.labels.push(label);
        };
        // 1. Fruit: ellipsoid surfaces, colour by the ripening front from the blossom end.
        for f in &self.fruit {
            let tr = f.transverse_mm(t) / 2000.0;
            if tr * 2000.0 < MIN_VISIBLE_MM {
                continue;
            }
            let v = tr * f.shape_ratio;
            let red = f.red_share(t);
            let (e1, e2) = basis(f.axis);
            let area = 4.0 * std::f64::consts::PI * tr * tr;
            let n = (area / (FRUIT_SPACING_M * FRUIT_SPACING_M)) as usize;
            for k in 0..n {
                let s = fibonacci(k, n);
                // Local frame: s[2] along the axis (the blossom end is +axis, hanging down).
                let local = [s[0] * tr, s[1] * tr, s[2] * v];
                let p = add(
                    f.centre,
                    add(
                        add(scale(e1, local[0]), scale(e2, local[1])),
                        scale(f.axis, local[2]),
                    ),
                );
                let nl = unit([s[0] / tr, s[1] / tr, s[2] / v]);
                let normal = add(add(scale(e1, nl[0]), scale(e2, nl[1])), scale(f.axis, nl[2]));
                let u = (1.0 - s[2]) / 2.0;
                emit(
                    p,
                    normal,
                    SimFruit::surface_lab(u, red),
                    f.id as i32,
                    (u64::from(f.id) << 32) | k as u64,
                    &mut out,
                );
            }
        }
        // 2. The reference ball.
        let rr = REFERENCE_DIAMETER_M / 2.0;
        let n = (4.0 * std::f64::consts::PI * rr * rr / (FRUIT_SPACING_M * FRUIT_SPACING_M)) as usize;
        for k in 0..n {
            let s = fibonacci(k, n);
            emit(
                add(self.reference, scale(s, rr)),
                s,
                LAB_WHITE,
                LABEL_REFERENCE,
                (1 << 40) | k as u64,
                &mut out,
            );
        }
        // 3. Stems (cylinders) and leaves (flat ellipses facing the cameras).
        for (i, base) in self.stems.iter().enumerate() {
            let r = 0.006;
            let (rings, around) = (
                (0.8 / PLANT_SPACING_M) as usize,
                (std::f64::consts::TAU * r / PLANT_SPACING_M) as usize,
            );
            for a in 0..rings {
                for b in 0..around {
                    let phi = std::f64::consts::TAU * b as f64 / around as f64;
                    let n = [phi.cos(), phi.sin(), 0.0];
                    let p = add(*base, [r * n[0], r * n[1], 0.55 + a as f64 * PLANT_SPACING_M]);
                    emit(
                        p,
                        n,
                        LAB_LEAF,
                        LABEL_PLANT,
                        (2 << 40) | ((i as u64) << 32) | (a * around + b) as u64,
                        &mut out,
                    );
                }
            }
        }
        for (i, (c, hx, hz)) in self.leaves.iter().enumerate() {
            let (nx, nz) = (
                (2.0 * hx / PLANT_SPACING_M) as i64,
                (2.0 * hz / PLANT_SPACING_M) as i64,
            );
            for a in 0..nx {
                for b in 0..nz {
                    let (x, z) = (-hx + a as f64 * PLANT_SPACING_M, -hz + b as f64 * PLANT_SPACING_M);
                    if (x / hx).powi(2) + (z / hz).powi(2) > 1.0 {
                        continue;
                    }
                    let bend = 0.02 * (x / hx).powi(2);
                    let p = add(*c, [x, bend, z]);
                    emit(
                        p,
                        [0.0, -1.0, 0.0],
                        LAB_LEAF,
                        LABEL_PLANT,
                        (3 << 40) | ((i as u64) << 32) | (a * nz + b) as u64,
                        &mut out,
                    );
                }
            }
        }
        out
    }
}

/// Two unit vectors completing `axis` to an orthonormal frame.
fn basis(axis: V3) -> (V3, V3) {
    let a = if axis[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let e1 = unit(cross(axis, a));
    (e1, cross(axis, e1))
}

/// Mean noise-free CIELAB of a fruit's whole surface on a day (the truth the stage is graded on).
#[must_use]
pub fn mean_lab(f: &SimFruit, day: f64) -> [f64; 3] {
    let n = 2000;
    let red = f.red_share(day);
    let mut s = [0.0; 3];
    for k in 0..n {
        let u = (f64::from(k) + 0.5) / f64::from(n);
        let c = SimFruit::surface_lab(u, red);
        for i in 0..3 {
            s[i] += c[i] / f64::from(n);
        }
    }
    s
}

/// Writes a season to `dir`; returns the total number of points written (fused clouds).
///
/// # Errors
/// A file cannot be written.
pub fn write_season(config: GrowthConfig, dir: &Path) -> Result<usize, IoError> {
    let scene = GrowthScene::new(config);
    let mk = |p: &Path| std::fs::create_dir_all(p).map_err(|e| IoError::os(p, e));
    mk(&dir.join("gt"))?;
    let mut total = 0;
    let mut truth = String::from(
        "fruit,truss,position,day,visible,cx_m,cy_m,cz_m,axis_x,axis_y,axis_z,transverse_mm,vertical_mm,volume_mm3,red_share,stage,mean_l,mean_a,mean_b\n",
    );
    let mut transforms = String::from("day,scale,qw,qx,qy,qz,tx,ty,tz\n");
    for day in 0..config.days {
        let t = f64::from(day);
        let day_dir = dir.join(format!("day_{day:03}"));
        mk(&day_dir)?;
        let cloud = scene.day_cloud(day);
        total += cloud.points.len();
        write_ply(
            &day_dir.join("cloud.ply"),
            &to_ply(&cloud),
            PlyFormat::BinaryLittleEndian,
            false,
        )?;
        let sim = Similarity::random(config.seed, day);
        write_ply(
            &day_dir.join("cloud_mvs.ply"),
            &to_ply(&mvs_cloud(&cloud, &sim, config.seed, day)),
            PlyFormat::BinaryLittleEndian,
            false,
        )?;
        let _ = writeln!(
            transforms,
            "{day},{:.12},{:.12},{:.12},{:.12},{:.12},{:.12},{:.12},{:.12}",
            sim.s, sim.q[0], sim.q[1], sim.q[2], sim.q[3], sim.t[0], sim.t[1], sim.t[2]
        );
        let mut poses = String::from("pose,x_m,y_m,z_m,look_x_m,look_y_m,look_z_m\n");
        for (k, c) in scene.poses(day).iter().enumerate() {
            let _ = writeln!(
                poses,
                "{k},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
                c[0], c[1], c[2], c[0], 0.0, 0.95
            );
        }
        std::fs::write(day_dir.join("poses.csv"), poses)
            .map_err(|e| IoError::os(day_dir.join("poses.csv"), e))?;
        for f in &scene.fruit {
            let tr = f.transverse_mm(t);
            let v = tr * f.shape_ratio;
            let red = f.red_share(t);
            let lab = mean_lab(f, t);
            let vol = std::f64::consts::PI / 6.0 * tr * tr * v;
            let _ = writeln!(
                truth,
                "{},{},{},{day},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{tr:.4},{v:.4},{vol:.2},{red:.4},{},{:.3},{:.3},{:.3}",
                f.id,
                f.truss,
                f.position,
                u8::from(tr >= MIN_VISIBLE_MM),
                f.centre[0],
                f.centre[1],
                f.centre[2],
                f.axis[0],
                f.axis[1],
                f.axis[2],
                SimFruit::stage_name(red),
                lab[0],
                lab[1],
                lab[2]
            );
        }
    }
    let mut curves =
        String::from("fruit,truss,position,a_mm,x0_day,d_per_day,ripen_x0_day,ripen_d_per_day,shape_ratio\n");
    for f in &scene.fruit {
        let _ = writeln!(
            curves,
            "{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
            f.id, f.truss, f.position, f.a_mm, f.x0, f.d, f.ripen_x0, f.ripen_d, f.shape_ratio
        );
    }
    let w = |name: &str, text: String| {
        std::fs::write(dir.join(name), text).map_err(|e| IoError::os(dir.join(name), e))
    };
    w("gt/fruit_days.csv", truth)?;
    w("gt/curves.csv", curves)?;
    w("gt/transforms.csv", transforms)?;
    w(
        "series.json",
        format!(
            "{{\n  \"kind\": \"truss growth series\",\n  \"seed\": {},\n  \"days\": {},\n  \"season\": \"{}\",\n  \"plants\": {},\n  \"reference_diameter_mm\": {},\n  \"fused\": \"day_NNN/cloud.ply\",\n  \"mvs\": \"day_NNN/cloud_mvs.ply\"\n}}\n",
            config.seed,
            config.days,
            config.season.name(),
            config.plants,
            REFERENCE_DIAMETER_M * 1000.0
        ),
    )?;
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upper_fruit_earlier_and_stages_progress() {
        let s = GrowthScene::new(GrowthConfig {
            seed: 1,
            days: 40,
            season: Season::Summer,
            plants: 1,
        });
        assert!(s.fruit.len() >= 10);
        for w in s.fruit.windows(2) {
            if w[0].truss == w[1].truss {
                assert!(w[0].x0 < w[1].x0 + 1.5, "proximal fruit earlier");
            }
        }
        let f = s.fruit[0];
        assert_eq!(SimFruit::stage_name(f.red_share(0.0)), "green");
        assert_eq!(SimFruit::stage_name(f.red_share(80.0)), "red");
        // Fruit never touch at their final sizes.
        for a in &s.fruit {
            for b in &s.fruit {
                if a.id < b.id {
                    assert!(norm(sub(a.centre, b.centre)) > (a.a_mm + b.a_mm) / 2000.0 + 0.005);
                }
            }
        }
    }

    #[test]
    fn similarity_is_a_rotation() {
        let t = Similarity::random(3, 4);
        let r = t.rotation();
        for i in 0..3 {
            for j in 0..3 {
                let d = dot(r[i], r[j]);
                assert!((d - f64::from(u8::from(i == j))).abs() < 1e-12);
            }
        }
    }
}
