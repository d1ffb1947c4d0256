//! The matcher's settings as one table: [`SgmParams`] gives the defaults, the settings-file keys (serde), the
//! full describe (serde) and the validation of every field.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::DISP_SCALE;
use super::cost::max_pixel_cost;
use crate::StereoError;

/// Which aggregation paths are used (OpenCV's `StereoSGBM` modes). Settings files and flags name them
/// `sgbm`, `hh`, `hh4` and `3way`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SgmMode {
    /// Five paths in one downward sweep plus right-to-left (OpenCV's default `MODE_SGBM`).
    Sgbm,
    /// All eight paths (OpenCV's `MODE_HH`, Hirschmüller's full method).
    #[default]
    Hh,
    /// Four paths: left, right, up, down (OpenCV's `MODE_HH4`).
    Hh4,
    /// Three paths: left-to-right, right-to-left and top-to-bottom (the fastest; OpenCV's `MODE_SGBM_3WAY`
    /// also trades paths for speed).
    #[serde(rename = "3way")]
    ThreeWay,
}

/// The modes with their names, in the order the help lists them.
const MODE_NAMES: [(SgmMode, &str); 4] = [
    (SgmMode::Sgbm, "sgbm"),
    (SgmMode::Hh, "hh"),
    (SgmMode::Hh4, "hh4"),
    (SgmMode::ThreeWay, "3way"),
];

impl SgmMode {
    /// Parses `sgbm`, `hh`, `hh4` or `3way`.
    ///
    /// # Errors
    /// [`StereoError::InvalidParameter`] for any other name.
    pub fn from_name(name: &str) -> Result<Self, StereoError> {
        Ok(name.parse::<Self>()?)
    }

    /// The mode's name, as [`SgmMode::from_name`] reads it.
    #[must_use]
    pub fn name(self) -> &'static str {
        MODE_NAMES
            .iter()
            .find(|(m, _)| *m == self)
            .map_or("hh", |(_, n)| n)
    }
}

impl FromStr for SgmMode {
    type Err = SgmParamError;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        MODE_NAMES
            .iter()
            .find(|(_, n)| *n == name)
            .map(|(m, _)| *m)
            .ok_or_else(|| SgmParamError {
                field: "mode",
                value: name.to_string(),
                domain: "expected sgbm, hh, hh4 or 3way",
            })
    }
}

impl fmt::Display for SgmMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A field of [`SgmParams`] outside its domain.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid parameter {field} = {value}: {domain}")]
pub struct SgmParamError {
    /// The field, named as in [`SgmParams`] (and in settings files).
    pub field: &'static str,
    /// Its value, as text.
    pub value: String,
    /// The values it may take.
    pub domain: &'static str,
}

impl From<SgmParamError> for StereoError {
    fn from(e: SgmParamError) -> Self {
        Self::InvalidParameter {
            name: e.field,
            value: e.value,
            reason: e.domain,
        }
    }
}

/// `num_disparities` is a multiple of this: OpenCV's rule, and the width of the blocks in which the best
/// disparity is searched (16 lanes of 16 bits, one AVX2 register).
pub const NUM_DISPARITIES_STEP: usize = 16;

/// The largest `num_disparities`. With [`MAX_ABS_MIN_DISPARITY`] it keeps every disparity the map can hold,
/// `min_disparity − 1` (the invalid value) to `min_disparity + num_disparities`, inside OpenCV's signed
/// 16-bit fixed point (±2047 pixels × [`DISP_SCALE`]). 1024 pixels is also beyond any useful range: at a
/// focal length of 1000 px it is a point about one baseline from the cameras (depth = focal × baseline /
/// disparity).
pub const MAX_NUM_DISPARITIES: usize = 1024;

/// The largest `|min_disparity|`, pixels (see [`MAX_NUM_DISPARITIES`]). It also bounds the right rows the
/// cost streamers extend with replicated borders, whose length is the width plus the searched span.
pub const MAX_ABS_MIN_DISPARITY: i32 = 1023;

/// OpenCV's rule for `p1`, per channel and window pixel: `p1 = 8 · block_size²` for a gray image.
const P1_PER_PIXEL: usize = 8;
/// OpenCV's rule for `p2`, per channel and window pixel: `p2 = 32 · block_size²` for a gray image.
const P2_PER_PIXEL: usize = 32;

/// Semi-global matching settings, named and scaled as OpenCV's `StereoSGBM` so settings carry across.
///
/// One table: the defaults below, the settings-file keys (the field names; unknown keys are refused, missing
/// ones take the default), the full describe (`Serialize`) and [`SgmParams::validate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SgmParams {
    /// Smallest disparity searched, pixels, `−1023..=1023` ([`MAX_ABS_MIN_DISPARITY`]). Default 0: the
    /// cameras' optical axes are parallel after rectification, so nothing lies beyond infinity.
    pub min_disparity: i32,
    /// Number of disparities searched (`min_disparity .. min_disparity + num_disparities`): a positive
    /// multiple of 16 up to 1024 ([`NUM_DISPARITIES_STEP`], [`MAX_NUM_DISPARITIES`]). Default 64, OpenCV's
    /// stereo_match sample.
    pub num_disparities: usize,
    /// Side of the matching window, pixels, odd. Default 5, OpenCV's sample for gray images.
    pub block_size: usize,
    /// Penalty for a disparity change of one level between neighbours, cost units, below `p2`. Default 200,
    /// OpenCV's rule `8 · block_size²` for the default block; a file that changes `block_size` sets `p1` and
    /// `p2` too ([`SgmParams::opencv_penalties`] gives the rule's values).
    pub p1: u16,
    /// Penalty for larger changes, cost units, above `p1`; `p2` plus the largest window cost must fit signed
    /// 16 bits. Default 800, OpenCV's rule `32 · block_size²` for the default block.
    pub p2: u16,
    /// Largest left–right disagreement kept, pixels; negative disables the check. Default 1, OpenCV's sample.
    pub disp12_max_diff: i32,
    /// Clip of the prefiltered Sobel image, `1..=255`. Default 63, OpenCV's sample.
    pub pre_filter_cap: u8,
    /// Percent by which the best cost must beat every other (except its neighbours), `0..=100`; 0 disables.
    /// Default 10, OpenCV's sample.
    pub uniqueness_ratio: u32,
    /// Connected regions of at most this many pixels are removed as speckles; 0 disables. Default 100,
    /// OpenCV's sample.
    pub speckle_window_size: usize,
    /// Largest disparity step inside one region, pixels, `0..=2047`. Default 2, OpenCV's sample.
    pub speckle_range: i32,
    /// Aggregation paths. Default `hh` (all eight): the most accurate on Motorcycle (docs/stereo.md).
    pub mode: SgmMode,
}

/// Block size of the default settings.
const DEFAULT_BLOCK: usize = 5;

impl Default for SgmParams {
    /// The settings of `tools/golden/stereo_golden.py` and `truss bench stereo`: OpenCV's stereo_match
    /// sample for a gray 5x5 window, 64 disparities.
    fn default() -> Self {
        // 200 and 800: both fit 16 bits.
        let (p1, p2) = Self::opencv_penalties(DEFAULT_BLOCK);
        Self {
            min_disparity: 0,
            num_disparities: 64,
            block_size: DEFAULT_BLOCK,
            p1: p1.unwrap_or(u16::MAX),
            p2: p2.unwrap_or(u16::MAX),
            disp12_max_diff: 1,
            pre_filter_cap: 63,
            uniqueness_ratio: 10,
            speckle_window_size: 100,
            speckle_range: 2,
            mode: SgmMode::Hh,
        }
    }
}

impl SgmParams {
    /// OpenCV's penalties for a gray image and this window side, `(8 · block_size², 32 · block_size²)`; `None`
    /// where the rule's value does not fit 16 bits (such windows fail [`SgmParams::validate`] anyway).
    #[must_use]
    pub fn opencv_penalties(block_size: usize) -> (Option<u16>, Option<u16>) {
        let area = block_size.saturating_mul(block_size);
        let rule = |per: usize| u16::try_from(per.saturating_mul(area)).ok();
        (rule(P1_PER_PIXEL), rule(P2_PER_PIXEL))
    }

    /// Checks every field against its domain (see the fields' docs).
    ///
    /// # Errors
    /// [`SgmParamError`] naming the first field outside its domain.
    pub fn validate(&self) -> Result<(), SgmParamError> {
        let bad = |field: &'static str, value: String, domain: &'static str| {
            Err(SgmParamError { field, value, domain })
        };
        if self.block_size == 0 || self.block_size.is_multiple_of(2) {
            return bad("block_size", self.block_size.to_string(), "must be odd and >= 1");
        }
        let nd = self.num_disparities;
        if nd == 0 || !nd.is_multiple_of(NUM_DISPARITIES_STEP) || nd > MAX_NUM_DISPARITIES {
            return bad(
                "num_disparities",
                nd.to_string(),
                "must be a positive multiple of 16, at most 1024",
            );
        }
        if self.min_disparity.abs() > MAX_ABS_MIN_DISPARITY {
            return bad(
                "min_disparity",
                self.min_disparity.to_string(),
                "must be in -1023..=1023",
            );
        }
        if self.p2 <= self.p1 {
            return bad("p2", self.p2.to_string(), "must be larger than p1");
        }
        if self.pre_filter_cap == 0 {
            return bad("pre_filter_cap", "0".to_string(), "must be >= 1");
        }
        if self.uniqueness_ratio > 100 {
            return bad(
                "uniqueness_ratio",
                self.uniqueness_ratio.to_string(),
                "must be a percentage, 0..=100",
            );
        }
        if !(0..=i32::from(i16::MAX) / DISP_SCALE).contains(&self.speckle_range) {
            return bad(
                "speckle_range",
                self.speckle_range.to_string(),
                "must be in 0..=2047",
            );
        }
        let area = u64::try_from(self.block_size * self.block_size).unwrap_or(u64::MAX);
        let worst = area.saturating_mul(u64::from(max_pixel_cost(self.pre_filter_cap))) + u64::from(self.p2);
        if worst > u64::try_from(i16::MAX).unwrap_or(0) {
            return bad(
                "block_size",
                self.block_size.to_string(),
                "window cost plus p2 overflows signed 16 bits; use a smaller block, p2 or pre_filter_cap",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_follow_opencvs_rule() {
        let p = SgmParams::default();
        assert_eq!(p.validate(), Ok(()));
        assert_eq!(
            SgmParams::opencv_penalties(p.block_size),
            (Some(p.p1), Some(p.p2))
        );
        assert_eq!(SgmParams::opencv_penalties(61), (Some(29768), None));
    }

    #[test]
    fn each_bad_field_is_named() {
        let d = SgmParams::default();
        let cases = [
            ("block_size", SgmParams { block_size: 4, ..d }),
            (
                "num_disparities",
                SgmParams {
                    num_disparities: 0,
                    ..d
                },
            ),
            (
                "num_disparities",
                SgmParams {
                    num_disparities: 50,
                    ..d
                },
            ),
            (
                "num_disparities",
                SgmParams {
                    num_disparities: 1040,
                    ..d
                },
            ),
            (
                "min_disparity",
                SgmParams {
                    min_disparity: -1024,
                    ..d
                },
            ),
            ("p2", SgmParams { p2: d.p1, ..d }),
            (
                "pre_filter_cap",
                SgmParams {
                    pre_filter_cap: 0,
                    ..d
                },
            ),
            (
                "uniqueness_ratio",
                SgmParams {
                    uniqueness_ratio: 101,
                    ..d
                },
            ),
            (
                "speckle_range",
                SgmParams {
                    speckle_range: -1,
                    ..d
                },
            ),
            ("block_size", SgmParams { block_size: 31, ..d }),
        ];
        for (field, p) in cases {
            assert_eq!(p.validate().map_err(|e| e.field), Err(field), "{p:?}");
        }
        let edge = SgmParams {
            min_disparity: -MAX_ABS_MIN_DISPARITY,
            num_disparities: MAX_NUM_DISPARITIES,
            ..d
        };
        assert_eq!(edge.validate(), Ok(()));
    }

    #[test]
    fn the_extreme_disparities_fit_the_fixed_point() {
        let lowest_invalid = (-MAX_ABS_MIN_DISPARITY - 1) * DISP_SCALE;
        let highest = (MAX_ABS_MIN_DISPARITY + i32::try_from(MAX_NUM_DISPARITIES).unwrap_or(0)) * DISP_SCALE;
        assert!(i16::try_from(lowest_invalid).is_ok());
        assert!(i16::try_from(highest).is_ok());
    }

    #[test]
    fn modes_round_trip_by_name() {
        for (mode, name) in MODE_NAMES {
            assert_eq!(name.parse::<SgmMode>(), Ok(mode));
            assert_eq!(mode.to_string(), name);
            assert_eq!(serde_json::to_string(&mode).unwrap(), format!("\"{name}\""));
        }
        assert_eq!("HH".parse::<SgmMode>().map_err(|e| e.field), Err("mode"));
    }

    #[test]
    fn settings_files_take_defaults_and_refuse_unknown_keys() {
        let p: SgmParams = serde_json::from_str(r#"{"num_disparities": 256, "mode": "3way"}"#).unwrap();
        assert_eq!(
            p,
            SgmParams {
                num_disparities: 256,
                mode: SgmMode::ThreeWay,
                ..SgmParams::default()
            }
        );
        assert!(serde_json::from_str::<SgmParams>(r#"{"num_disparity": 256}"#).is_err());
        let described = serde_json::to_string(&SgmParams::default()).unwrap();
        assert_eq!(
            serde_json::from_str::<SgmParams>(&described).unwrap(),
            SgmParams::default()
        );
        assert_eq!(
            described.matches(':').count(),
            11,
            "every field is described: {described}"
        );
    }
}
