//! The picking pipeline's settings: one serde table with documented defaults.

use serde::{Deserialize, Serialize};

use crate::PickError;

/// Every setting of [`crate::pick_frame`], each with the reason for its default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PickSettings {
    /// Keypoint confidence below which a keypoint is not trusted (P1 and P2 are needed; the bottom and the
    /// sides are used where trusted):
    /// 0.5, the threshold ultralytics itself draws pose keypoints at (`kpt_conf`'s default in its
    /// plotting), so what a user sees drawn is what truss uses.
    pub keypoint_confidence: f64,
    /// Half-width in pixels of the square neighbourhood whose depths give a keypoint's depth: 3 (a 7x7
    /// window, 49 pixels): survives the few-pixel holes and edge dropouts of RealSense depth at a fruit's
    /// rim while staying inside a 30 mm fruit seen from 0.45 m (about 60 px across at 900 px focal length).
    pub depth_radius_px: u32,
    /// Depths within this many metres of the fruit's own median depth lie on the fruit: 0.04 (a tomato's
    /// radius is up to 40 mm, and the outline keypoints sit near the silhouette, about one radius behind
    /// the front surface the median sees; leaves and the next fruit behind are further).
    pub fruit_depth_band_m: f64,
    /// Fewest on-fruit depths a keypoint needs for its median: 3 (one or two survivors of a hole are as
    /// likely to be flying pixels at the rim as fruit).
    pub min_depth_samples: usize,
    /// A pedicel belongs to a fruit when one of its pixels lies within the fruit's radius plus this many
    /// metres of the fruit's P3 (converted to pixels at P3's depth): 0.015 (a pedicel starts at its own
    /// calyx, so its nearest pixel is at P3 up to mask and keypoint error, or, when the calyx faces away,
    /// where the pedicel comes out from behind the fruit, up to about a radius from P3 in the image; the
    /// next fruit's pedicel starts a fruit's width, 30–70 mm, away, and nearest-first matching gives it to
    /// that fruit).
    pub pedicel_search_m: f64,
    /// A pedicel belongs to a fruit only when the direction from P3 to the pedicel's centroid makes a
    /// cosine above this with the growth vector in the image: −0.5 (a pedicel leaves the calyx upwards or
    /// sideways towards the rachis, its centroid up to about 120° off q1 on simulated close-ups; one beyond
    /// that lies on the fruit's body side and passes by).
    pub pedicel_side_min_cos: f64,
    /// Stem pixels whose depth is further than this from the pedicel's median depth are dropped (seed 001
    /// §III.E's colour–depth fusion): 0.01 (a pedicel is 3–5 mm thick and runs mostly across the view;
    /// pixels of the mask that bleed onto the fruit below or the leaves behind are one to several
    /// centimetres off. On the tuning pick runs 21–23 the bundled models picked 77.2% at 0.02, 77.6% at
    /// 0.0075 and 78.3% at 0.01, the cut median 1.95 → 1.34 mm; the oracle 92.4% and 92.7%).
    pub pedicel_depth_band_m: f64,
    /// Stem pixels must be green: CIELAB a* at most this (−3). Pedicels, sepals and the rachis are green
    /// (a* < 0) while turning and ripe fruit are red (a* > 0); grey highlights and shadows sit near 0, so
    /// a margin of 3 keeps them out.
    pub stem_max_a_star: f64,
    /// Stem pixels must be at least this light, CIELAB L* (10): in deeper shadow (sRGB values under about
    /// 25) the sensor's noise decides the hue.
    pub stem_min_l_star: f64,
    /// Fewest pixels of a pedicel that pass the colour and depth checks (or, with `fill_pedicel_depth`,
    /// the colour check) for it to count as seen: 4 (two rows of a 2 px wide pedicel at the close-ups'
    /// 0.2–0.3 m, enough for a direction; on the tuning pick runs 21–23, with `pedicel_depth_band_m` 0.01,
    /// the bundled models picked 79.4% at 3, 79.1% at 4 (cut p90 6.7 mm against 7.4), 78.9% at 5 and
    /// 78.3% at 6; the oracle 92.7% at 3–6).
    pub min_pedicel_pixels: usize,
    /// Whether a pedicel with too few pixels of depth takes P3's depth (or that of its pixels that have
    /// one) for the rest: true (a pedicel behind the fruit's front lies in the depth camera's infrared
    /// shadow: of the pedicels seen with 12 pixels or more on the held-out pick runs 31–44, 21% have no
    /// depth at all and 24% fewer than 6 pixels of it; false is the seed's fusion).
    pub fill_pedicel_depth: bool,
    /// truss's cut point lies this many metres above P3 along the pedicel's 3D centre line: 0.01 (between
    /// the calyx and the knuckle, the abscission zone 10–30 mm up a tomato pedicel, so the cut leaves a short
    /// stub and keeps the sepals on the fruit). Clamped to the visible pedicel.
    pub cut_offset_m: f64,
    /// Whether the cut point moves from the pedicel's visible surface, which is what the depth map and so
    /// the fitted line see, back along the view ray to the pedicel's axis: true (the cut closes on the
    /// stem's middle; the shift is π/4 of the radius estimated from the stem's width, 1–2 mm for a tomato
    /// pedicel, a third to half of the 4 mm error budget).
    pub cut_on_axis: bool,
    /// A fruit is crowded when another fruit's 3D centre lies within this many metres of its cut point:
    /// 0.03 (a cutter's jaw about 10 mm wide beside a 20 mm fruit radius: a fruit whose centre is nearer
    /// than that has its body in the jaws' way).
    pub gripper_clearance_m: f64,
    /// A cut point within this many metres of the true pedicel counts as a success (evaluation; the seed's
    /// "picking point located within the region of the fruit stem"): 0.005 (a cutter's jaws open about
    /// 10 mm, so the pedicel lies between them when the point is within half of that).
    pub success_tolerance_m: f64,
}

impl Default for PickSettings {
    fn default() -> Self {
        Self {
            keypoint_confidence: 0.5,
            depth_radius_px: 3,
            fruit_depth_band_m: 0.04,
            min_depth_samples: 3,
            pedicel_search_m: 0.015,
            pedicel_side_min_cos: -0.5,
            pedicel_depth_band_m: 0.01,
            stem_max_a_star: -3.0,
            stem_min_l_star: 10.0,
            min_pedicel_pixels: 4,
            fill_pedicel_depth: true,
            cut_offset_m: 0.01,
            cut_on_axis: true,
            gripper_clearance_m: 0.03,
            success_tolerance_m: 0.005,
        }
    }
}

/// Largest neighbourhood half-width accepted, pixels: larger windows reach off any fruit.
const MAX_DEPTH_RADIUS_PX: u32 = 64;

impl PickSettings {
    /// Checks every setting's domain.
    ///
    /// # Errors
    /// [`PickError::Setting`] naming the first setting outside its domain.
    pub fn validate(&self) -> Result<(), PickError> {
        let bad = |name, value: f64, reason| Err(PickError::Setting { name, value, reason });
        if !(0.0..=1.0).contains(&self.keypoint_confidence) {
            return bad(
                "keypoint_confidence",
                self.keypoint_confidence,
                "must lie in [0, 1]",
            );
        }
        if self.depth_radius_px > MAX_DEPTH_RADIUS_PX {
            return bad(
                "depth_radius_px",
                f64::from(self.depth_radius_px),
                "must be at most 64",
            );
        }
        if !(-1.0..=1.0).contains(&self.pedicel_side_min_cos) {
            return bad(
                "pedicel_side_min_cos",
                self.pedicel_side_min_cos,
                "must lie in [-1, 1]",
            );
        }
        if self.min_depth_samples == 0 {
            return bad("min_depth_samples", 0.0, "must be at least 1");
        }
        if self.min_pedicel_pixels < 2 {
            return bad(
                "min_pedicel_pixels",
                self.min_pedicel_pixels as f64,
                "must be at least 2",
            );
        }
        let metres = [
            ("fruit_depth_band_m", self.fruit_depth_band_m),
            ("pedicel_search_m", self.pedicel_search_m),
            ("pedicel_depth_band_m", self.pedicel_depth_band_m),
            ("gripper_clearance_m", self.gripper_clearance_m),
            ("success_tolerance_m", self.success_tolerance_m),
        ];
        for (name, value) in metres {
            if !(value.is_finite() && value > 0.0) {
                return bad(name, value, "must be a positive number of metres");
            }
        }
        if !(self.cut_offset_m.is_finite() && self.cut_offset_m >= 0.0) {
            return bad(
                "cut_offset_m",
                self.cut_offset_m,
                "must be zero or a positive number of metres",
            );
        }
        for (name, value) in [
            ("stem_max_a_star", self.stem_max_a_star),
            ("stem_min_l_star", self.stem_min_l_star),
        ] {
            if !value.is_finite() {
                return bad(name, value, "must be finite");
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        assert!(PickSettings::default().validate().is_ok());
        let s = PickSettings {
            pedicel_depth_band_m: -1.0,
            ..PickSettings::default()
        };
        let e = s.validate().err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("pedicel_depth_band_m = -1"), "{e}");
        let s = PickSettings {
            keypoint_confidence: 1.5,
            ..PickSettings::default()
        };
        assert!(s.validate().is_err());
    }
}
