//! The registry of counting methods: every [`Counter`] of this crate by name, so a program picks one from
//! a flag or a settings file and drives it through the trait.
//!
//! ```
//! use truss_core::{Camera, Intrinsics};
//! use truss_count::Method;
//! let camera = Camera::pinhole(Intrinsics::centered(1280, 720, 823.88, 823.88));
//! let method: Method = "bytetrack".parse().unwrap();
//! let mut counter = method.counter(&method.settings(), &camera);
//! assert_eq!(counter.finish(&mut Vec::new()).trusses, 0);
//! assert!("kalman".parse::<Method>().unwrap_err().to_string().contains("truss-paper"));
//! ```

use std::fmt;
use std::str::FromStr;

use truss_core::Camera;

use crate::baselines::{
    ByteTrackConfig, ByteTrackCounter, DeepSortConfig, DeepSortCounter, DensityConfig, DensityCounter,
    SortConfig, SortCounter,
};
use crate::{ConfigError, CountConfig, Counter, TrussCounter};

/// A counting method: truss's counter, at its own or at seed 000's settings, or one of the
/// [`crate::baselines`] it is compared with. Every method builds its tuples with the same function and the
/// gates of the settings it is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// truss's counter ([`TrussCounter`]) at truss's defaults.
    Truss,
    /// truss's counter at seed 000's published settings ([`CountConfig::paper`]).
    TrussPaper,
    /// SORT (Bewley et al. 2016) at `sort.py`'s defaults.
    Sort,
    /// DeepSORT (Wojke et al. 2017) with a colour histogram as appearance, at `deep_sort_app.py`'s defaults.
    DeepSort,
    /// ByteTrack (Zhang et al. 2022) at its MOT17 settings.
    ByteTrack,
    /// Seed 000 §3.3's density estimation: no tracking, sampled frames extrapolated to the row.
    Density,
}

impl Method {
    /// Every method, in report order (truss first, then the paper, the trackers, and density estimation).
    pub const ALL: [Self; 6] = [
        Self::Truss,
        Self::TrussPaper,
        Self::Sort,
        Self::DeepSort,
        Self::ByteTrack,
        Self::Density,
    ];

    /// The method's name, as flags, reports and `--json` keys spell it.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Truss => "truss",
            Self::TrussPaper => "truss-paper",
            Self::Sort => "sort",
            Self::DeepSort => "deepsort",
            Self::ByteTrack => "bytetrack",
            Self::Density => "density",
        }
    }

    /// The settings the method runs at unless told otherwise: seed 000's for truss-paper, truss's
    /// defaults (its gates, for the baselines) for every other.
    #[must_use]
    pub fn settings(self) -> CountConfig {
        match self {
            Self::TrussPaper => CountConfig::paper(),
            _ => CountConfig::default(),
        }
    }

    /// Whether the method tracks trusses (density estimation does not: it has no tracks to score, only
    /// totals).
    #[must_use]
    pub const fn tracks(self) -> bool {
        !matches!(self, Self::Density)
    }

    /// A counter of this method for frames of `camera`. truss's counter runs at `config`; the baselines
    /// build their tuples with its gates, their trackers at their published defaults (ByteTrack and
    /// DeepSORT move only the score floor to their own). Start from [`Method::settings`].
    #[must_use]
    pub fn counter(self, config: &CountConfig, camera: &Camera) -> Box<dyn Counter> {
        let config = config.clone();
        match self {
            Self::Truss | Self::TrussPaper => Box::new(TrussCounter::new(config, camera)),
            Self::Sort => Box::new(SortCounter::sort(SortConfig::default(), config, camera)),
            Self::DeepSort => Box::new(DeepSortCounter::deepsort(
                DeepSortConfig::default(),
                config,
                camera,
            )),
            Self::ByteTrack => Box::new(ByteTrackCounter::bytetrack(
                ByteTrackConfig::default(),
                config,
                camera,
            )),
            Self::Density => Box::new(DensityCounter::new(DensityConfig::default(), config, camera)),
        }
    }

    /// The names of every method, comma-separated (for messages).
    #[must_use]
    pub fn names() -> String {
        Self::ALL.map(Self::name).join(", ")
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = ConfigError;

    /// The method of a [`Method::name`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| ConfigError::UnknownMethod { name: s.to_owned() })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn every_method_parses_from_the_name_it_prints() {
        for m in Method::ALL {
            assert_eq!(m.to_string().parse::<Method>().unwrap(), m);
        }
        let names: std::collections::HashSet<_> = Method::ALL.iter().map(|m| m.name()).collect();
        assert_eq!(names.len(), Method::ALL.len(), "names are distinct");
        assert_eq!(Method::TrussPaper.to_string(), "truss-paper");
    }

    #[test]
    fn an_unknown_method_is_an_error_listing_the_known_ones() {
        let e = "Truss".parse::<Method>().unwrap_err();
        assert_eq!(e, ConfigError::UnknownMethod { name: "Truss".into() });
        assert_eq!(
            e.to_string(),
            "unknown counting method \"Truss\"; the methods are truss, truss-paper, sort, deepsort, bytetrack, \
             density"
        );
        assert!("".parse::<Method>().is_err());
    }

    #[test]
    fn each_method_runs_at_its_own_settings_and_only_density_does_not_track() {
        assert_eq!(Method::TrussPaper.settings(), CountConfig::paper());
        assert_eq!(Method::Sort.settings(), CountConfig::default());
        let tracking: Vec<Method> = Method::ALL.into_iter().filter(|m| m.tracks()).collect();
        assert_eq!(tracking.len(), 5);
        assert!(!Method::Density.tracks());
    }
}
