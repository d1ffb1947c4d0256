//! The MVS-like export of a day's cloud: the fused cloud under a random similarity (an SfM tool's unknown
//! frame and unit) with extra noise and outliers, and clouds as PLY.

#[allow(clippy::wildcard_imports)]
use super::*;
use truss_io::ply::PlyCloud;

/// A similarity `p' = s R p + t` (R from a unit quaternion `w, x, y, z`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    /// Scale.
    pub s: f64,
    /// Rotation quaternion (w, x, y, z).
    pub q: [f64; 4],
    /// Translation.
    pub t: V3,
}

impl Similarity {
    /// A random one for `day`: scale log-uniform in [0.2, 5], uniform rotation, translation in ±2.
    #[must_use]
    pub fn random(seed: u64, day: u32) -> Self {
        let mut rng = Rng::new(seed, 0x6_3000 + u64::from(day));
        let s = (rng.uniform(0.2f64.ln(), 5f64.ln())).exp();
        let q = [rng.normal(), rng.normal(), rng.normal(), rng.normal()];
        let n = (q.iter().map(|v| v * v).sum::<f64>()).sqrt();
        Self {
            s,
            q: q.map(|v| v / n),
            t: [
                rng.uniform(-2.0, 2.0),
                rng.uniform(-2.0, 2.0),
                rng.uniform(-2.0, 2.0),
            ],
        }
    }

    /// The rotation matrix, rows.
    #[must_use]
    pub fn rotation(&self) -> [V3; 3] {
        let [w, x, y, z] = self.q;
        [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ]
    }

    /// Applies it to `p`.
    #[must_use]
    pub fn apply(&self, p: V3) -> V3 {
        let r = self.rotation();
        [0, 1, 2].map(|i| self.s * dot(r[i], p) + self.t[i])
    }
}

/// The MVS version of a day's cloud: extra noise, outliers (label −3), then the similarity.
#[must_use]
pub fn mvs_cloud(cloud: &DayCloud, sim: &Similarity, seed: u64, day: u32) -> DayCloud {
    let mut rng = Rng::new(seed, 0x6_4000 + u64::from(day));
    let mut out = DayCloud::default();
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for ((p, c), l) in cloud.points.iter().zip(&cloud.colours).zip(&cloud.labels) {
        let q = [
            p[0] + MVS_NOISE_M * rng.normal(),
            p[1] + MVS_NOISE_M * rng.normal(),
            p[2] + MVS_NOISE_M * rng.normal(),
        ];
        for k in 0..3 {
            lo[k] = lo[k].min(q[k]);
            hi[k] = hi[k].max(q[k]);
        }
        out.points.push(sim.apply(q));
        out.colours.push(*c);
        out.labels.push(*l);
    }
    let outliers = (cloud.points.len() as f64 * MVS_OUTLIERS) as usize;
    for _ in 0..outliers {
        let q = [0, 1, 2].map(|k| rng.uniform(lo[k], hi[k]));
        out.points.push(sim.apply(q));
        out.colours.push([
            rng.int(0, 255) as u8,
            rng.int(0, 255) as u8,
            rng.int(0, 255) as u8,
        ]);
        out.labels.push(-3);
    }
    out
}

/// A cloud as a PLY (binary little endian) with its truth labels as property `truth`.
#[must_use]
pub fn to_ply(cloud: &DayCloud) -> PlyCloud {
    PlyCloud {
        points: cloud.points.clone(),
        normals: None,
        colours: Some(cloud.colours.clone()),
        extra: vec![PlyProperty {
            name: "truth".into(),
            kind: PlyType::I32,
            values: cloud.labels.iter().map(|&l| f64::from(l)).collect(),
        }],
    }
}
