//! The oracle detector: a simulated run's ground truth, degraded the way real detectors err — missed
//! objects, spurious boxes, box jitter, maturity flips — so the counting logic can be tested apart from
//! vision. Like a real detector it sees every ridge; it never passes on ids, depths or truss membership
//! (docs/design.md §4).

use truss_core::rng::Rng;
use truss_core::{BBox, Class, Detection, Frame, FrameIndex};

use crate::params::{Domain, Field, Param, Table, table_settings};
use crate::{DetectError, Detector};

/// An object truly visible in a frame, as the simulator records it (`gt/boxes.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueObject {
    /// What it is.
    pub class: Class,
    /// Tight box around its visible pixels.
    pub bbox: BBox,
    /// Visible share of the object, `[0, 1]`.
    pub visibility: f32,
}

/// How the oracle errs; parsed from `miss=0.05,fp=0.03,jitter=0.05,flip=0.02,seed=1,...` (see
/// [`OracleConfig::parse`]), printed in that form with every key by `Display`, and read from or written to
/// settings files by serde under the same keys (unknown keys refused, missing keys at their defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OracleConfig {
    /// Probability of missing a visible object. Key `miss`.
    pub miss: f64,
    /// Probability, per real detection, of an extra spurious box of the same class somewhere in the image.
    /// Key `fp`.
    pub fp: f64,
    /// Standard deviation of each box edge, as a share of the box's width or height. Key `jitter`.
    pub jitter: f64,
    /// Probability of reporting a fruit with the other maturity class. Key `flip`.
    pub flip: f64,
    /// Seed of the oracle's randomness. Key `seed`, a whole number below 2^53 (exact in the f64 the
    /// grammar reads).
    pub seed: u64,
    /// Least visible share at which a truss is detected at all (detectors rarely find a truss that is
    /// mostly hidden). Key `min_truss_vis`.
    pub min_truss_visibility: f32,
    /// Least visible share at which a fruit is detected at all. Key `min_fruit_vis`.
    pub min_fruit_visibility: f32,
}

impl Default for OracleConfig {
    fn default() -> Self {
        Self {
            miss: 0.05,
            fp: 0.03,
            jitter: 0.05,
            flip: 0.02,
            seed: 1,
            min_truss_visibility: 0.3,
            min_fruit_visibility: 0.4,
        }
    }
}

/// Largest seed the grammar takes: every whole number up to 2^53 is exact in an f64.
const MAX_SEED: u64 = 1 << 53;

/// The oracle's keys: name, field, values. The one place a key is written.
static TABLE: Table<OracleConfig> = Table {
    detector: "oracle",
    params: &[
        Param {
            name: "miss",
            field: Field::F64(|c| &mut c.miss),
            domain: Domain::Unit,
        },
        Param {
            name: "fp",
            field: Field::F64(|c| &mut c.fp),
            domain: Domain::Unit,
        },
        Param {
            name: "jitter",
            field: Field::F64(|c| &mut c.jitter),
            domain: Domain::Unit,
        },
        Param {
            name: "flip",
            field: Field::F64(|c| &mut c.flip),
            domain: Domain::Unit,
        },
        Param {
            name: "seed",
            field: Field::U64(|c| &mut c.seed),
            domain: Domain::Whole(0, MAX_SEED),
        },
        Param {
            name: "min_truss_vis",
            field: Field::F32(|c| &mut c.min_truss_visibility),
            domain: Domain::Unit,
        },
        Param {
            name: "min_fruit_vis",
            field: Field::F32(|c| &mut c.min_fruit_visibility),
            domain: Domain::Unit,
        },
    ],
    check: |_| Ok(()),
    moved: &[],
};

impl OracleConfig {
    /// Parses `key=value` pairs separated by commas (keys: [`OracleConfig::keys`]); keys not given keep
    /// their defaults. An empty string gives the defaults.
    ///
    /// # Errors
    /// [`DetectError::Spec`], naming the key, for unknown keys, keys given twice, values that are not
    /// numbers, or values out of range (probabilities and shares outside `[0, 1]`).
    pub fn parse(spec: &str) -> Result<Self, DetectError> {
        TABLE.parse(spec)
    }
}

table_settings!(OracleConfig, TABLE);

/// Hash stream of the oracle.
const ORACLE_STREAM: u64 = 0x0AC1E;

/// The oracle detector over a source of true objects per frame.
pub struct OracleDetector<S> {
    config: OracleConfig,
    width: u32,
    height: u32,
    truth: S,
    objects: Vec<TrueObject>,
}

impl<S> OracleDetector<S>
where
    S: FnMut(FrameIndex, &mut Vec<TrueObject>) -> Result<(), String>,
{
    /// An oracle for images of `width` x `height` over `truth`, which fills the true objects of a frame.
    pub fn new(config: OracleConfig, width: u32, height: u32, truth: S) -> Self {
        Self {
            config,
            width,
            height,
            truth,
            objects: Vec::new(),
        }
    }
}

impl<S> Detector for OracleDetector<S>
where
    S: FnMut(FrameIndex, &mut Vec<TrueObject>) -> Result<(), String>,
{
    /// Steps: 1. the frame's true objects; 2. drop the barely visible and, at random, the missed; 3. flip
    /// maturity and jitter boxes; 4. add spurious boxes.
    fn detect(&mut self, frame: &Frame, out: &mut Vec<Detection>) -> Result<(), DetectError> {
        let c = self.config;
        self.objects.clear();
        (self.truth)(frame.index, &mut self.objects).map_err(|message| DetectError::Source {
            frame: frame.index,
            message,
        })?;
        let mut rng = Rng::new(c.seed ^ ORACLE_STREAM, frame.index);
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        for o in &self.objects {
            // Draw every number for every object, so one setting does not shift the others' randomness.
            let (miss, flip, spurious) = (rng.unit(), rng.unit(), rng.unit());
            let jit = [rng.normal(), rng.normal(), rng.normal(), rng.normal()];
            let (sx, sy, ss, score_noise) = (rng.unit(), rng.unit(), rng.uniform(0.7, 1.3), rng.unit());
            let min_vis = if o.class.is_fruit() {
                c.min_fruit_visibility
            } else {
                c.min_truss_visibility
            };
            if o.visibility < min_vis || miss < c.miss {
                continue;
            }
            let class = match o.class {
                Class::FruitMature if flip < c.flip => Class::FruitImmature,
                Class::FruitImmature if flip < c.flip => Class::FruitMature,
                other => other,
            };
            let b = o.bbox;
            let (bw, bh) = (f64::from(b.width()), f64::from(b.height()));
            let j = |v: f32, n: f64, size: f64| (f64::from(v) + n * c.jitter * size) as f32;
            let bbox = BBox::new(
                j(b.x1, jit[0], bw),
                j(b.y1, jit[1], bh),
                j(b.x2, jit[2], bw),
                j(b.y2, jit[3], bh),
            );
            let score = (0.55 + 0.4 * f64::from(o.visibility) + 0.05 * score_noise).min(1.0) as f32;
            out.push(Detection { class, score, bbox });
            if spurious < c.fp {
                let (fw, fh) = (bw * ss, bh * ss);
                let (x1, y1) = (sx * (w - fw).max(1.0), sy * (h - fh).max(1.0));
                let bbox = BBox::new(x1 as f32, y1 as f32, (x1 + fw) as f32, (y1 + fh) as f32);
                let score = (0.3 + 0.3 * score_noise) as f32;
                out.push(Detection { class, score, bbox });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use truss_core::RgbImage;

    fn frame(index: u64) -> Frame {
        Frame {
            index,
            timestamp_s: 0.0,
            rgb: RgbImage::black(4, 4),
            depth: None,
            odometry: None,
        }
    }

    fn truth(_: FrameIndex, out: &mut Vec<TrueObject>) -> Result<(), String> {
        for i in 0..100 {
            let x = (i * 10) as f32;
            let class = if i % 2 == 0 {
                Class::FruitMature
            } else {
                Class::FruitImmature
            };
            out.push(TrueObject {
                class,
                bbox: BBox::new(x, 100.0, x + 50.0, 150.0),
                visibility: 1.0,
            });
        }
        out.push(TrueObject {
            class: Class::Truss,
            bbox: BBox::new(0.0, 0.0, 99.0, 99.0),
            visibility: 0.1,
        });
        Ok(())
    }

    #[test]
    fn rates_are_as_configured() {
        let c = OracleConfig::parse("miss=0.1,fp=0.2,jitter=0,flip=0.25,seed=4").unwrap();
        let mut o = OracleDetector::new(c, 1280, 720, truth);
        let (mut n, mut spurious, mut flipped) = (0, 0, 0);
        let mut out = Vec::new();
        for f in 0..200 {
            out.clear();
            o.detect(&frame(f), &mut out).unwrap();
            assert!(
                out.iter().all(|d| d.class.is_fruit()),
                "the 10%-visible truss is never detected"
            );
            for d in &out {
                if d.score < 0.6 {
                    spurious += 1;
                    continue;
                }
                n += 1;
                let i = (d.bbox.x1 / 10.0).round() as i32;
                let truly_mature = i % 2 == 0;
                flipped += i32::from((d.class == Class::FruitMature) != truly_mature);
            }
        }
        let (n, spurious, flipped) = (f64::from(n), f64::from(spurious), f64::from(flipped));
        assert!((n / 20_000.0 - 0.9).abs() < 0.01, "kept {n}");
        assert!((spurious / n - 0.2).abs() < 0.02, "spurious {spurious}");
        assert!((flipped / n - 0.25).abs() < 0.02, "flipped {flipped}");
    }

    #[test]
    fn same_seed_same_detections() {
        let c = OracleConfig::parse("jitter=0.1").unwrap();
        let run = || {
            let mut o = OracleDetector::new(c, 1280, 720, truth);
            let mut out = Vec::new();
            o.detect(&frame(3), &mut out).unwrap();
            out
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn bad_specs_are_refused() {
        for spec in [
            "miss=2",
            "fp=abc",
            "color=1",
            "miss",
            "seed=1.5",
            "jitter=-0.1",
            "seed=-1",
        ] {
            assert!(OracleConfig::parse(spec).is_err(), "{spec}");
        }
        assert_eq!(OracleConfig::parse("").unwrap(), OracleConfig::default());
        for key in OracleConfig::keys() {
            let e = OracleConfig::parse(&format!("{key}=2.5"))
                .unwrap_err()
                .to_string();
            assert!(e.contains(&format!("{key}=2.5")), "{e}");
        }
    }

    #[test]
    fn display_prints_every_key_and_parses_back() {
        let changed = OracleConfig {
            miss: 0.1,
            fp: 0.2,
            jitter: 0.07,
            flip: 0.25,
            seed: 9,
            min_truss_visibility: 0.35,
            min_fruit_visibility: 0.45,
        };
        for c in [OracleConfig::default(), changed] {
            let text = c.to_string();
            assert_eq!(text.split(',').count(), 7, "{text}");
            assert_eq!(OracleConfig::parse(&text).unwrap(), c, "{text}");
            let json = serde_json::to_string(&c).unwrap();
            assert_eq!(serde_json::from_str::<OracleConfig>(&json).unwrap(), c, "{json}");
        }
        assert_eq!(
            OracleConfig::default().to_string(),
            "miss=0.05,fp=0.03,jitter=0.05,flip=0.02,seed=1,min_truss_vis=0.3,min_fruit_vis=0.4"
        );
        let e = serde_json::from_str::<OracleConfig>(r#"{"mis": 0.1}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"mis\"") && e.contains("min_fruit_vis"), "{e}");
    }
}
