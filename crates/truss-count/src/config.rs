//! Settings of the counting pipeline: every threshold of seed 000 as a named field, and each improvement
//! beyond the paper as a switch. One table gives the settings-file keys (serde), the defaults
//! ([`CountConfig::paper`], `Default`), the domains ([`CountConfig::validate`]) and the full describe
//! (`Serialize`: every field). Why each default is what it is, with its figures: `docs/counting.md`.

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};

/// How detections are paired with predicted tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Assignment {
    /// Highest IoU first (seed 000 §2.3.2).
    Greedy,
    /// Globally optimal (Hungarian, maximum total IoU).
    Hungarian,
}

/// Which maturity a fruit is counted with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RipenessSource {
    /// The detector's class (mature / immature).
    Detector,
    /// The colour index k of seed 000 eqs. 5–6.
    KIndex,
}

/// How a truss's fruit are counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FruitCount {
    /// The fruit of the single view with the most fruit (seed 000 Figs. 6–7).
    #[serde(rename = "best_view")]
    BestView,
    /// Distinct fruit over all views of the truss, each followed with its own depth and the odometry.
    #[serde(rename = "distinct_3d")]
    Distinct3d,
}

/// The counting pipeline's settings. [`CountConfig::paper`] is seed 000 as published; `Default` keeps the
/// changes that measurably help on the synthetic benchmark (`tools/ablate.sh`; the figures behind each are
/// in `docs/counting.md`).
///
/// A settings file (YAML) names fields of this struct; the ones it leaves out keep their defaults, and an
/// unknown key is an error ([`CountConfig::from_yaml_str`], [`CountConfig::with_yaml_str`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CountConfig {
    /// The depth gate, metres: fruit farther than this, and trusses whose fruit are, are background
    /// (seed 000 §2.3.1: 70 cm, to exclude fruit on the far side of the same ridge and on the background
    /// ridge). The colour detector's depth gate is built from the same setting. Settings files may still
    /// name it by either of its former keys, `fruit_max_depth_m` and `truss_max_depth_m` (one of them).
    #[serde(alias = "fruit_max_depth_m", alias = "truss_max_depth_m")]
    pub max_depth_m: f64,
    /// Trusses whose box centre x is below this, pixels at width 1280 (scaled with the image width), are cut
    /// by the left edge (seed 000 §2.3.1: 100).
    pub edge_min_x_px: f64,
    /// Trusses whose box centre x is above this, pixels at width 1280 (scaled), are cut by the right edge
    /// (seed 000: 1180).
    pub edge_max_x_px: f64,
    /// Half-size of the window whose valid depths' median is a fruit's depth, pixels (3, a 7x7 window:
    /// robust to the depth sensor's holes).
    pub depth_window_px: u32,
    /// When set, a fruit's depth counts only if at least 3 of 5 samples over its box agree with it within
    /// this many metres (beyond the paper: a box straddling two surfaces has no single depth). 3 cm is not
    /// tuned; turning the check off lowers MOTA and fruit R² (`tools/ablate.sh`).
    pub depth_consistency_m: Option<f64>,
    /// When set, only fruit whose box size (larger side) over the truss box's larger side lies in this range
    /// (ratios, lo and hi) vote on a truss's depth (beyond the paper): background fruit seen through a near
    /// truss look smaller, near fruit in front of a background truss larger. 0.14–0.5: between the
    /// simulator's measured ratios of the three kinds.
    pub fruit_size_ratio: Option<(f32, f32)>,
    /// A truss that owns no fruit (an overlapping neighbour took them all) but holds near fruit of a
    /// plausible size, and no far ones, takes its depth from them instead of being dropped (beyond the
    /// paper). Off: a box that owns no fruit is now mostly a background truss or part of a truss.
    pub nested_truss_depth: bool,
    /// A fruit that two truss boxes cover about equally is counted in the smaller one (beyond the paper,
    /// which gives it, like its depth, to the larger): trusses hang into one another and the larger box
    /// holds the smaller one's fruit too. On, as it raised per-truss fruit R² with counts unchanged.
    pub count_ties_to_smaller: bool,
    /// Detections below this score are ignored (0.25, the confidence floor ultralytics' `predict` defaults
    /// to; the paper gives none, and it is not tuned here).
    pub min_score: f32,
    /// Same truss when the predicted and detected boxes overlap by more than this IoU (seed 000 §2.3.2:
    /// 0.7; 0.5 scored best of 0.3 / 0.5 / 0.7 in `tools/ablate.sh`).
    pub iou_threshold: f32,
    /// Tracks are compared over the last `t` frames and final after, frames (seed 000 §2.3.2: t = 70).
    pub max_track_frames: u64,
    /// Pairing method (seed 000: greedy; the default Hungarian is optimal where boxes compete).
    pub assignment: Assignment,
    /// Match confirmed tracks before tentative ones (a cascade, as DeepSORT's), so a track started by a
    /// duplicate or background box cannot take an established truss's detection.
    pub confirmed_first: bool,
    /// Correct the odometry where a wheel slipped (beyond the paper): the fruit seen in the previous frame
    /// vote for the error of the last step, and a clear window of agreeing votes is added to the odometry
    /// from then on. Needs [`FruitCount::Distinct3d`] (the fruit are its evidence).
    pub odometry_correction: bool,
    /// Largest odometry error per frame that is looked for, metres (0.06: a slip of up to 3 steps at 2 cm
    /// per frame); a larger one is not corrected.
    pub max_correction_m: f64,
    /// Smallest odometry correction, metres (0.01: a smaller error moves a fruit at 0.45 m less than 19 px,
    /// under half its box, which fruit matching tolerates; lower floors call false slips).
    pub min_correction_m: f64,
    /// Pair fruit seen in the latest frames before those missed for longer (DeepSORT's matching cascade,
    /// beyond the paper): a fruit track started by a stray box must not take its fruit over from the fruit's
    /// own track, which then ends and is counted again.
    pub fruit_recent_first: bool,
    /// Frames a track keeps reporting its predicted box while its detections are missed (0 = never, the
    /// paper; 1 bridges a single missed detection, and 8 lowered MOTA in `tools/ablate.sh`).
    pub coast_frames: u64,
    /// Coast only predicted boxes that lie inside the image (beyond the paper): odometry moves a box but
    /// cannot tell how much of a truss crossing the border stays visible, and the scoring ignores trusses
    /// cut by the border, so a coasted box there is never a hit.
    pub coast_inside_only: bool,
    /// Frames a truss must be matched in before it is counted and reported (1 = every tuple counts, as in
    /// the paper; 5 keeps tracks started by stray boxes out, MOTA 0.82 -> 0.97 in `tools/ablate.sh`); once
    /// confirmed, its earlier boxes are reported too (those scoring `backfill_score`).
    pub min_hits: u32,
    /// A box from before the track's confirmation is reported (once it is confirmed) only when its
    /// detection scored at least this (0.6: ByteTrack's score for starting a track).
    pub backfill_score: f32,
    /// A confirmed track's boxes are reported (the tracker output that MOTA scores) only while the mean
    /// detection score of its matches is at least this (0 = always, as in the paper); the truss is counted
    /// either way. 0.6: boxes drawn around parts of two trusses score lower than boxes around one.
    pub min_track_score: f32,
    /// A confirmed track is counted only if it ends with at least this many counted fruit, and its boxes
    /// are reported only once a view of it held that many of its own (0 = every confirmed track, as in the
    /// paper). A truss carries 4–14 fruit; a box with at most one is a background truss, part of a truss or
    /// a single fruit, hence 2.
    pub min_truss_fruits: u32,
    /// Where a fruit's maturity comes from (the detector's class, as in the paper; the k-index is computed
    /// either way, and disagreements are counted in the summary).
    pub ripeness_source: RipenessSource,
    /// Normalisation range of k = (R + a*) / G (seed 000 eq. 6), lo and hi: the seed min–max normalises over
    /// its data set, a stream cannot, so the range is fixed. See [`DEFAULT_K_RANGE`]; measure it for real
    /// data.
    pub k_range: (f64, f64),
    /// Normalised k at and above which a fruit is mature (seed 000 §2.3.3: 0.74).
    pub k_mature: f64,
    /// How fruit are counted (distinct fruit over all views: a fruit hidden in one view counts from
    /// another, and none counts twice).
    pub fruit_count: FruitCount,
    /// A fruit's predicted and detected box centres closer than this share of the fruit's size are the
    /// same fruit (0.5: the centre inside the box's inscribed circle; not tuned).
    pub fruit_match_radius: f32,
    /// A fruit must be seen in at least this many frames to count (spurious detections and duplicate
    /// tracks are short; 5 balanced over- and under-counting on the tuning rows).
    pub fruit_min_views: u32,
    /// Drop fruit tracks whose motion parallax puts them beyond the depth gate: a background fruit whose
    /// depth pixel fell on a leaf in front still moves across the image as slowly as its true depth.
    pub parallax_gate: bool,
    /// Compensate trusses cut by the top or bottom image edge (seed 000 Fig. 8; off by default: distinct
    /// fruit over all views already recover them, and compensating on top over-counts).
    pub edge_compensation: bool,
    /// Compensate trusses hidden behind a neighbour from the neighbour's fruit density (seed 000 Fig. 8;
    /// off by default, as `edge_compensation`).
    pub occlusion_compensation: bool,
    /// Boxes of two trusses overlapping by more than this IoU are an occlusion (seed 000's IoU filter: 0.1).
    pub occlusion_min_iou: f32,
    /// A box within this many pixels of an image edge touches it (2; not tuned).
    pub edge_touch_px: f32,
    /// Odometry that goes back by more than this between frames is an error, metres (0.05, two and a half
    /// steps at 2 cm per frame; not tuned).
    pub max_backward_m: f64,
}

/// Width the seed's edge gate is given for (x in [100, 1180] at 1280 pixels).
const SEED_WIDTH_PX: f64 = 1280.0;

/// Keys earlier settings files used for a setting that has since been merged or renamed, and the field
/// each now sets. Each is also a serde alias of that field (a test checks that the two agree).
const RENAMED_KEYS: [(&str, &str); 2] = [
    ("fruit_max_depth_m", "max_depth_m"),
    ("truss_max_depth_m", "max_depth_m"),
];

/// The values a setting may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConfigDomain {
    /// A finite number above 0.
    Positive,
    /// A finite number, 0 or more.
    NonNegative,
    /// A finite number.
    Finite,
    /// 0 to 1, both included.
    Unit,
    /// Above 0, up to and including 1.
    UnitAboveZero,
    /// A whole number, 1 or more.
    AtLeastOne,
    /// No more than the named setting.
    AtMost(&'static str),
    /// A pair `[lo, hi]` of finite numbers with `lo` below `hi`.
    Increasing,
    /// A pair `[lo, hi]` of finite numbers with `0 <= lo <= hi`.
    OrderedNonNegative,
}

impl fmt::Display for ConfigDomain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Positive => f.write_str("a number > 0"),
            Self::NonNegative => f.write_str("a number >= 0"),
            Self::Finite => f.write_str("a finite number"),
            Self::Unit => f.write_str("in [0, 1]"),
            Self::UnitAboveZero => f.write_str("in (0, 1]"),
            Self::AtLeastOne => f.write_str(">= 1"),
            Self::AtMost(other) => write!(f, "<= {other}"),
            Self::Increasing => f.write_str("[lo, hi] with lo < hi"),
            Self::OrderedNonNegative => f.write_str("[lo, hi] with 0 <= lo <= hi"),
        }
    }
}

impl ConfigDomain {
    /// Whether `v` lies in the domain (the single-number domains; NaN lies in none).
    fn holds(self, v: f64) -> bool {
        match self {
            Self::Positive => v.is_finite() && v > 0.0,
            Self::NonNegative => v.is_finite() && v >= 0.0,
            Self::Finite => v.is_finite(),
            Self::Unit => (0.0..=1.0).contains(&v),
            Self::UnitAboveZero => v > 0.0 && v <= 1.0,
            Self::AtLeastOne => v >= 1.0,
            Self::AtMost(_) | Self::Increasing | Self::OrderedNonNegative => true,
        }
    }
}

/// What can be wrong with how counting is set up: its settings, or the name of its method.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum ConfigError {
    /// A settings file that is not YAML or not a mapping, names an unknown setting, names one twice or gives
    /// one a value of the wrong type (the message names the key, line and column).
    #[error("counting settings: {0}")]
    Parse(String),
    /// A setting outside its domain.
    #[error("counting setting {field} = {value} must be {domain}")]
    OutOfDomain {
        /// The setting (its field name).
        field: &'static str,
        /// Its value, as written.
        value: String,
        /// What it may be.
        domain: ConfigDomain,
    },
    /// A counting method's name that no [`crate::Method`] has.
    #[error(
        "unknown counting method {name:?}; the methods are {}",
        crate::Method::names()
    )]
    UnknownMethod {
        /// The name given.
        name: String,
    },
}

/// `field`'s `value` checked against `domain`.
fn check(field: &'static str, value: f64, domain: ConfigDomain) -> Result<(), ConfigError> {
    if domain.holds(value) {
        Ok(())
    } else {
        Err(ConfigError::OutOfDomain {
            field,
            value: value.to_string(),
            domain,
        })
    }
}

/// The pair `field` checked: both finite, and ordered as `domain` says.
fn check_pair(field: &'static str, (lo, hi): (f64, f64), domain: ConfigDomain) -> Result<(), ConfigError> {
    let ordered = match domain {
        ConfigDomain::Increasing => lo < hi,
        _ => lo >= 0.0 && lo <= hi,
    };
    if lo.is_finite() && hi.is_finite() && ordered {
        Ok(())
    } else {
        Err(ConfigError::OutOfDomain {
            field,
            value: format!("[{lo}, {hi}]"),
            domain,
        })
    }
}

/// `field` no larger than `other` (both settings of the table).
fn check_at_most(
    field: &'static str,
    value: f64,
    other: &'static str,
    limit: f64,
) -> Result<(), ConfigError> {
    if value <= limit {
        Ok(())
    } else {
        Err(ConfigError::OutOfDomain {
            field,
            value: format!("{value} ({other} is {limit})"),
            domain: ConfigDomain::AtMost(other),
        })
    }
}

/// A YAML error in one line, followed by the line of the settings text it points at (which names the
/// key: the parser's own message for a value of the wrong type names only the type).
fn parse_message(e: &serde_saphyr::Error, text: &str) -> String {
    let message = e.without_snippet().to_string();
    let line = e
        .location()
        .and_then(|l| usize::try_from(l.line()).ok())
        .and_then(|n| text.lines().nth(n.checked_sub(1)?))
        .map(str::trim)
        .filter(|l| !l.is_empty());
    // A setting named twice through its former keys: say which keys those are.
    let renamed: Vec<&str> = RENAMED_KEYS
        .iter()
        .filter(|(_, new)| message.contains(&format!("duplicate field `{new}`")))
        .map(|(old, _)| *old)
        .collect();
    match line {
        Some(line) => format!("{message}, in `{line}`"),
        None if !renamed.is_empty() => format!("{message} (also named by {})", renamed.join(", ")),
        None => message,
    }
}

impl CountConfig {
    /// The edge gate's band of box-centre x, in pixels, for images `width` wide.
    #[must_use]
    pub fn edge_band_px(&self, width: u32) -> (f64, f64) {
        let scale = f64::from(width) / SEED_WIDTH_PX;
        (self.edge_min_x_px * scale, self.edge_max_x_px * scale)
    }

    /// Seed 000 §2.3 as published.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            max_depth_m: 0.70,
            edge_min_x_px: 100.0,
            edge_max_x_px: 1180.0,
            depth_window_px: 3,
            depth_consistency_m: None,
            fruit_size_ratio: None,
            nested_truss_depth: false,
            count_ties_to_smaller: false,
            min_score: 0.25,
            iou_threshold: 0.7,
            max_track_frames: 70,
            assignment: Assignment::Greedy,
            confirmed_first: false,
            odometry_correction: false,
            max_correction_m: 0.06,
            min_correction_m: 0.01,
            fruit_recent_first: false,
            coast_frames: 0,
            coast_inside_only: false,
            min_hits: 1,
            backfill_score: 0.0,
            min_track_score: 0.0,
            min_truss_fruits: 0,
            ripeness_source: RipenessSource::Detector,
            k_range: DEFAULT_K_RANGE,
            k_mature: 0.74,
            fruit_count: FruitCount::BestView,
            fruit_match_radius: 0.5,
            fruit_min_views: 2,
            parallax_gate: false,
            edge_compensation: true,
            occlusion_compensation: true,
            occlusion_min_iou: 0.1,
            edge_touch_px: 2.0,
            max_backward_m: 0.05,
        }
    }

    /// Checks every setting against its domain.
    ///
    /// # Errors
    /// [`ConfigError::OutOfDomain`] naming the first setting outside its domain.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check("max_depth_m", self.max_depth_m, ConfigDomain::Positive)?;
        check("edge_min_x_px", self.edge_min_x_px, ConfigDomain::Finite)?;
        check("edge_max_x_px", self.edge_max_x_px, ConfigDomain::Finite)?;
        check_at_most(
            "edge_min_x_px",
            self.edge_min_x_px,
            "edge_max_x_px",
            self.edge_max_x_px,
        )?;
        if let Some(tol) = self.depth_consistency_m {
            check("depth_consistency_m", tol, ConfigDomain::Positive)?;
        }
        if let Some((lo, hi)) = self.fruit_size_ratio {
            let pair = (f64::from(lo), f64::from(hi));
            check_pair("fruit_size_ratio", pair, ConfigDomain::OrderedNonNegative)?;
        }
        check("min_score", f64::from(self.min_score), ConfigDomain::Unit)?;
        check(
            "iou_threshold",
            f64::from(self.iou_threshold),
            ConfigDomain::UnitAboveZero,
        )?;
        if self.max_track_frames < 1 {
            return Err(ConfigError::OutOfDomain {
                field: "max_track_frames",
                value: self.max_track_frames.to_string(),
                domain: ConfigDomain::AtLeastOne,
            });
        }
        check(
            "max_correction_m",
            self.max_correction_m,
            ConfigDomain::NonNegative,
        )?;
        check(
            "min_correction_m",
            self.min_correction_m,
            ConfigDomain::NonNegative,
        )?;
        check_at_most(
            "min_correction_m",
            self.min_correction_m,
            "max_correction_m",
            self.max_correction_m,
        )?;
        check(
            "backfill_score",
            f64::from(self.backfill_score),
            ConfigDomain::Unit,
        )?;
        check(
            "min_track_score",
            f64::from(self.min_track_score),
            ConfigDomain::Unit,
        )?;
        check_pair("k_range", self.k_range, ConfigDomain::Increasing)?;
        check("k_mature", self.k_mature, ConfigDomain::Unit)?;
        check(
            "fruit_match_radius",
            f64::from(self.fruit_match_radius),
            ConfigDomain::Positive,
        )?;
        check(
            "occlusion_min_iou",
            f64::from(self.occlusion_min_iou),
            ConfigDomain::Unit,
        )?;
        check(
            "edge_touch_px",
            f64::from(self.edge_touch_px),
            ConfigDomain::NonNegative,
        )?;
        check("max_backward_m", self.max_backward_m, ConfigDomain::NonNegative)?;
        Ok(())
    }

    /// The settings of a YAML settings file over the defaults (`Default`), validated.
    ///
    /// ```
    /// use truss_count::CountConfig;
    /// let c = CountConfig::from_yaml_str("iou_threshold: 0.6\nk_range: [0.45, 1.2]\n").unwrap();
    /// assert_eq!((c.iou_threshold, c.k_range), (0.6, (0.45, 1.2)));
    /// assert!(CountConfig::from_yaml_str("iou_treshold: 0.6").is_err());
    /// ```
    ///
    /// # Errors
    /// [`ConfigError::Parse`] for text that is not a YAML mapping of settings (an unknown key, a value of
    /// the wrong type), [`ConfigError::OutOfDomain`] for a setting outside its domain.
    pub fn from_yaml_str(text: &str) -> Result<Self, ConfigError> {
        Self::default().with_yaml_str(text)
    }

    /// These settings with those a YAML settings file names replaced by the file's values, validated
    /// (e.g. a file over [`CountConfig::paper`]).
    ///
    /// # Errors
    /// As [`CountConfig::from_yaml_str`].
    pub fn with_yaml_str(&self, text: &str) -> Result<Self, ConfigError> {
        let parse = |e: serde_saphyr::Error| ConfigError::Parse(parse_message(&e, text));
        let json = |e: serde_json::Error| ConfigError::Parse(e.to_string());
        // 1. The file over the defaults: unknown keys, wrong types and repeated keys are errors naming the
        //    line.
        let file: Self = serde_saphyr::from_str(text).map_err(parse)?;
        // 2. The settings it names, by their field names.
        let named: BTreeMap<String, serde::de::IgnoredAny> = serde_saphyr::from_str(text).map_err(parse)?;
        // 3. Those over `self`.
        let from_file = serde_json::to_value(&file).map_err(json)?;
        let mut merged = serde_json::to_value(self).map_err(json)?;
        for key in named.keys() {
            let field = RENAMED_KEYS
                .iter()
                .find(|(old, _)| old == key)
                .map_or(key.as_str(), |(_, new)| new);
            if let (Some(to), Some(v)) = (merged.get_mut(field), from_file.get(field)) {
                to.clone_from(v);
            }
        }
        let c: Self = serde_json::from_value(merged).map_err(json)?;
        c.validate()?;
        Ok(c)
    }
}

/// Normalisation range of k on the simulator's fruit, lo and hi (`tools/calibrate_k.py` on 413 fully
/// visible fruit under the three lighting presets): it starts at the greenest fruit (0.40) and is scaled so
/// that seed 000's normalised threshold 0.74 falls at k = 0.98, where the simulator's immature and mature
/// fruit separate best: `0.40 + (0.98 - 0.40) / 0.74`.
pub const DEFAULT_K_RANGE: (f64, f64) = (0.40, 1.184);

impl Default for CountConfig {
    /// truss's defaults: seed 000 with the changes that measurably help (`docs/counting.md`).
    fn default() -> Self {
        Self {
            iou_threshold: 0.5,
            assignment: Assignment::Hungarian,
            confirmed_first: true,
            min_hits: 5,
            coast_frames: 1,
            coast_inside_only: true,
            backfill_score: 0.6,
            min_track_score: 0.6,
            min_truss_fruits: 2,
            edge_compensation: false,
            occlusion_compensation: false,
            fruit_count: FruitCount::Distinct3d,
            fruit_min_views: 5,
            parallax_gate: true,
            depth_consistency_m: Some(0.03),
            fruit_size_ratio: Some((0.14, 0.5)),
            nested_truss_depth: false,
            count_ties_to_smaller: true,
            odometry_correction: true,
            fruit_recent_first: true,
            ..Self::paper()
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
    use super::*;

    /// The domain error of a settings text, or a panic naming what came back instead.
    fn domain_error(text: &str) -> (&'static str, ConfigDomain) {
        match CountConfig::from_yaml_str(text) {
            Err(ConfigError::OutOfDomain { field, domain, .. }) => (field, domain),
            other => panic!("{text:?}: {other:?}"),
        }
    }

    #[test]
    fn both_presets_lie_in_their_domains_and_round_trip_through_their_describe() {
        for c in [CountConfig::default(), CountConfig::paper()] {
            c.validate().unwrap();
            // JSON is YAML: the describe read back as a settings file is the same table.
            let describe = serde_json::to_string(&c).unwrap();
            assert_eq!(CountConfig::from_yaml_str(&describe).unwrap(), c, "{describe}");
            assert_eq!(CountConfig::paper().with_yaml_str(&describe).unwrap(), c);
        }
        let describe = serde_json::to_value(CountConfig::default()).unwrap();
        assert_eq!(describe["max_depth_m"], 0.7);
        assert_eq!(describe["k_range"], serde_json::json!([0.4, 1.184]));
        assert_eq!(describe["fruit_count"], "distinct_3d");
        assert_eq!(describe["ripeness_source"], "detector");
        assert_eq!(CountConfig::paper().fruit_count, FruitCount::BestView);
    }

    #[test]
    fn a_file_sets_what_it_names_over_its_base() {
        let c =
            CountConfig::from_yaml_str("iou_threshold: 0.6\nk_range: [0.45, 1.2]\nfruit_count: best_view\n")
                .unwrap();
        let want = CountConfig {
            iou_threshold: 0.6,
            k_range: (0.45, 1.2),
            fruit_count: FruitCount::BestView,
            ..CountConfig::default()
        };
        assert_eq!(c, want);
        // Over the paper's settings (`truss count --paper --config`), as tools/ablate.sh does.
        let c = CountConfig::paper()
            .with_yaml_str("{iou_threshold: 0.5, min_hits: 5}")
            .unwrap();
        let want = CountConfig {
            iou_threshold: 0.5,
            min_hits: 5,
            ..CountConfig::paper()
        };
        assert_eq!(c, want);
        // `~` turns an optional setting off.
        let c = CountConfig::from_yaml_str("{fruit_size_ratio: ~, depth_consistency_m: ~}").unwrap();
        assert_eq!((c.fruit_size_ratio, c.depth_consistency_m), (None, None));
        assert_eq!(CountConfig::from_yaml_str("{}").unwrap(), CountConfig::default());
    }

    #[test]
    fn old_settings_files_still_load() {
        // The keys the CLI's hand-written reader accepted, in the forms tools/ablate.sh and the docs use.
        let old = "fruit_max_depth_m: 0.6\nedge_min_x_px: 90\nedge_max_x_px: 1190\ndepth_window_px: 2\n\
                   min_score: 0.3\ndepth_consistency_m: 0.02\niou_threshold: 0.5\nmax_track_frames: 60\n\
                   assignment: greedy\nconfirmed_first: false\nnested_truss_depth: true\n\
                   odometry_correction: false\nmax_correction_m: 0.05\nmin_correction_m: 0.005\n\
                   fruit_recent_first: false\ncoast_frames: 2\nmin_hits: 3\ncoast_inside_only: false\n\
                   backfill_score: 0.5\nmin_track_score: 0.55\nmin_truss_fruits: 1\n\
                   count_ties_to_smaller: false\nripeness_source: k_index\nk_mature: 0.7\n\
                   fruit_count: best_view\nfruit_match_radius: 0.4\nfruit_min_views: 3\n\
                   parallax_gate: false\nfruit_size_ratio: [0.1, 0.6]\nedge_compensation: true\n\
                   occlusion_compensation: true\nocclusion_min_iou: 0.2\nedge_touch_px: 3\n\
                   max_backward_m: 0.04\n";
        let c = CountConfig::from_yaml_str(old).unwrap();
        assert_eq!(c.max_depth_m, 0.6);
        assert_eq!(
            (c.assignment, c.ripeness_source),
            (Assignment::Greedy, RipenessSource::KIndex)
        );
        assert_eq!(
            (c.fruit_size_ratio, c.min_track_score, c.edge_touch_px),
            (Some((0.1, 0.6)), 0.55, 3.0)
        );
        let c = CountConfig::paper()
            .with_yaml_str("truss_max_depth_m: 0.65")
            .unwrap();
        assert_eq!(c.max_depth_m, 0.65);
        assert_eq!(c.iou_threshold, CountConfig::paper().iou_threshold);
    }

    #[test]
    fn the_renamed_keys_are_the_fields_serde_aliases() {
        for (old, new) in RENAMED_KEYS {
            let file: CountConfig = serde_saphyr::from_str(&format!("{old}: 0.5")).unwrap();
            assert_eq!(serde_json::to_value(&file).unwrap()[new], 0.5, "{old} -> {new}");
        }
    }

    #[test]
    fn unknown_keys_and_wrong_types_are_refused_by_name() {
        for (text, names) in [
            ("iou_treshold: 0.5", "iou_treshold"),
            ("min_hits: many", "min_hits"),
            ("assignment: optimal", "optimal"),
            ("depth_window_px: -1", "depth_window_px"),
        ] {
            match CountConfig::from_yaml_str(text) {
                Err(ConfigError::Parse(m)) => assert!(m.contains(names), "{text:?}: {m}"),
                other => panic!("{text:?}: {other:?}"),
            }
        }
        assert!(matches!(
            CountConfig::from_yaml_str("- 1\n- 2\n"),
            Err(ConfigError::Parse(_))
        ));
        // The depth gate once had two keys; a file naming both names one setting twice.
        let e = CountConfig::from_yaml_str("fruit_max_depth_m: 0.7\ntruss_max_depth_m: 0.7\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "counting settings: duplicate field `max_depth_m` (also named by fruit_max_depth_m, truss_max_depth_m)"
        );
    }

    #[test]
    fn settings_outside_their_domain_are_refused_by_name() {
        assert_eq!(
            domain_error("max_depth_m: 0"),
            ("max_depth_m", ConfigDomain::Positive)
        );
        assert_eq!(
            domain_error("max_depth_m: -0.7"),
            ("max_depth_m", ConfigDomain::Positive)
        );
        assert_eq!(
            domain_error("iou_threshold: 0"),
            ("iou_threshold", ConfigDomain::UnitAboveZero)
        );
        assert_eq!(
            domain_error("iou_threshold: 1.5"),
            ("iou_threshold", ConfigDomain::UnitAboveZero)
        );
        assert_eq!(domain_error("min_score: -0.1"), ("min_score", ConfigDomain::Unit));
        assert_eq!(
            domain_error("max_track_frames: 0"),
            ("max_track_frames", ConfigDomain::AtLeastOne)
        );
        assert_eq!(
            domain_error("{edge_min_x_px: 1200, edge_max_x_px: 1180}"),
            ("edge_min_x_px", ConfigDomain::AtMost("edge_max_x_px"))
        );
        assert_eq!(
            domain_error("k_range: [1.2, 0.4]"),
            ("k_range", ConfigDomain::Increasing)
        );
        assert_eq!(
            domain_error("fruit_size_ratio: [0.5, 0.14]"),
            ("fruit_size_ratio", ConfigDomain::OrderedNonNegative)
        );
        assert_eq!(
            domain_error("depth_consistency_m: 0"),
            ("depth_consistency_m", ConfigDomain::Positive)
        );
        assert_eq!(
            domain_error("min_correction_m: 0.1"),
            ("min_correction_m", ConfigDomain::AtMost("max_correction_m"))
        );
        assert_eq!(domain_error("k_mature: 2"), ("k_mature", ConfigDomain::Unit));
        assert_eq!(
            domain_error("fruit_match_radius: 0"),
            ("fruit_match_radius", ConfigDomain::Positive)
        );
        let e = CountConfig::from_yaml_str("max_depth_m: -0.7").unwrap_err();
        assert_eq!(
            e.to_string(),
            "counting setting max_depth_m = -0.7 must be a number > 0"
        );
    }
}
