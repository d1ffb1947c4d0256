//! [`ColorConfig`], the colour detector's settings, and their one table of keys ([`TABLE`]): the spec
//! grammar `color:key=value,...`, its printed form, validation and serde all read it.

use crate::DetectError;
use crate::params::{Domain, Field, Param, Table, table_settings};

/// Settings of the colour detector; parsed from `key=value,...` (see [`ColorConfig::parse`]), printed
/// in that form with every key by `Display`, and read from or written to settings files by serde under the
/// same keys (unknown keys refused, missing keys at their defaults).
///
/// The depth gate (pixels farther than it are not fruit) is not here: it is the counter's `max_depth_m`,
/// one setting for both, handed to [`crate::ColorDetector::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColorConfig {
    /// Side of the square pixel blocks the detector works on (their mean colour and depth). Fruit are 40+
    /// pixels across at working distance (0.04 m at 0.7 m with fx ≈ 820), so blocks of 2 lose little box
    /// precision and make a 1280x720 frame four times cheaper. Key `step`, 1–16.
    pub step: u32,
    /// Least yellowness `b* - yellow_l_slope * L*` of a green fruit pixel. Unripe tomato skin is yellower
    /// than leaves and stems of the same lightness (measured on simulated rows under the three lighting
    /// presets: leaves and stems 95th percentile ≤ 18.5, green fruit 25th percentile ≥ 20). Key `yellow_min`.
    pub yellow_min: f64,
    /// How much of b* lightness alone explains (b* grows with L* on any green surface); see `yellow_min`.
    /// Key `yellow_l_slope`.
    pub yellow_l_slope: f64,
    /// Least a* of a red or orange fruit pixel. Leaves and stems have a* ≤ -11 in every lighting; fruit
    /// from turning to red have a* > -8. Key `red_a_min`.
    pub red_a_min: f64,
    /// Least CIELAB chroma of any fruit pixel: greys (floor, wall, specular highlights) are not fruit.
    /// Key `min_chroma`.
    pub min_chroma: f64,
    /// Least and greatest fruit diameter, metres (cherry to round tomatoes; the simulator uses 0.04–0.07).
    /// Keys `min_diameter`, `max_diameter`.
    pub fruit_diameter_m: (f64, f64),
    /// Depth assumed for the expected fruit size where the depth image has nothing, metres (a typical
    /// working distance; the radius gate then uses the far end, the depth gate, to stay permissive).
    /// Key `default_depth`.
    pub default_depth_m: f64,
    /// A distance-transform peak is a fruit only when its inscribed radius is at least this share of the
    /// smallest fruit's radius at its depth: thin stems and slivers of fruit behind leaves are not fruit.
    /// Key `min_radius_share`.
    pub min_radius_share: f64,
    /// A peak whose centre lies within an accepted (larger) fruit's radius plus this share of its own
    /// radius is part of that fruit: touching fruit have centres one radius plus the other apart (share 1),
    /// the shoulders of one fruit's blob lie inside it (share near 0). Key `peak_merge`.
    pub peak_merge: f64,
    /// A fruit pixel belongs to the fruit whose centre is nearest in units of that fruit's radius, if
    /// within this many radii: keeps stems and neighbours from stretching a fruit's box. Key `assign_radius`.
    pub assign_radius: f64,
    /// Neighbouring pixel blocks whose depths differ by more than this (metres) lie on an occlusion edge,
    /// where one fruit hides part of another: fruit in a truss are set back from each other by 1–3 cm,
    /// while a fruit's own surface changes this fast between neighbouring blocks only at its rim.
    /// Key `depth_edge`.
    pub depth_edge_m: f64,
    /// Holes in the fruit mask smaller than this share of the smallest fruit's disc are filled (specular
    /// highlights, thin pedicels across a fruit). Key `max_hole_share`.
    pub max_hole_share: f64,
    /// Raw k-index `(R + a*) / G` (seed 000 eq. 5) at and above which a fruit is mature. 0.98 is seed 000's
    /// normalised threshold 0.74 on truss-count's reference range (0.40, 1.184). Key `k_mature`.
    pub k_mature: f64,
    /// Two fruit belong to the same truss when their 3D centres are at most this many diameters apart
    /// (their measured mean, at least the middle of `fruit_diameter_m`: partly hidden fruit look small).
    /// Fruit of a truss touch or nearly touch (neighbours about 1.1 diameters apart), but depth noise and
    /// fruit hidden between two visible ones need a margin. Key `truss_link`.
    pub truss_link: f64,
    /// Fruit whose inscribed radius is at least this share of the smallest fruit's radius at their depth
    /// link into trusses with each other; smaller ones (partly hidden fruit, fragments) only join the truss
    /// of a nearby larger one, so they cannot chain two neighbouring trusses into one. 0.65: higher values
    /// leave too many of a truss's own fruit weak, and its box splits in two (docs/benchmarks.md).
    /// Key `truss_radius_share`.
    pub truss_radius_share: f64,
    /// Least number of fruit that make a truss (a lone fruit is often a fragment or a neighbour's).
    /// Key `min_truss_fruits`, 1–1000.
    pub min_truss_fruits: usize,
    /// Least fruit score to report a fruit (and use it in a truss). Key `min_score`, in `[0, 1]`.
    pub min_score: f32,
}

impl Default for ColorConfig {
    fn default() -> Self {
        Self {
            step: 2,
            yellow_min: 17.0,
            yellow_l_slope: 0.25,
            red_a_min: -8.0,
            min_chroma: 15.0,
            fruit_diameter_m: (0.04, 0.07),
            default_depth_m: 0.5,
            min_radius_share: 0.65,
            peak_merge: 0.5,
            assign_radius: 1.25,
            depth_edge_m: 0.008,
            max_hole_share: 0.7,
            k_mature: 0.98,
            truss_link: 1.5,
            truss_radius_share: 0.65,
            min_truss_fruits: 3,
            min_score: 0.0,
        }
    }
}

/// The colour detector's keys: name, field, values. The one place a key is written.
pub(super) static TABLE: Table<ColorConfig> = Table {
    detector: "color",
    params: &[
        Param {
            name: "step",
            field: Field::U32(|c| &mut c.step),
            domain: Domain::Whole(1, 16),
        },
        Param {
            name: "yellow_min",
            field: Field::F64(|c| &mut c.yellow_min),
            domain: Domain::Finite,
        },
        Param {
            name: "yellow_l_slope",
            field: Field::F64(|c| &mut c.yellow_l_slope),
            domain: Domain::Finite,
        },
        Param {
            name: "red_a_min",
            field: Field::F64(|c| &mut c.red_a_min),
            domain: Domain::Finite,
        },
        Param {
            name: "min_chroma",
            field: Field::F64(|c| &mut c.min_chroma),
            domain: Domain::Finite,
        },
        Param {
            name: "min_diameter",
            field: Field::F64(|c| &mut c.fruit_diameter_m.0),
            domain: Domain::Positive,
        },
        Param {
            name: "max_diameter",
            field: Field::F64(|c| &mut c.fruit_diameter_m.1),
            domain: Domain::Positive,
        },
        Param {
            name: "default_depth",
            field: Field::F64(|c| &mut c.default_depth_m),
            domain: Domain::Positive,
        },
        Param {
            name: "min_radius_share",
            field: Field::F64(|c| &mut c.min_radius_share),
            domain: Domain::Positive,
        },
        Param {
            name: "peak_merge",
            field: Field::F64(|c| &mut c.peak_merge),
            domain: Domain::Positive,
        },
        Param {
            name: "assign_radius",
            field: Field::F64(|c| &mut c.assign_radius),
            domain: Domain::Positive,
        },
        Param {
            name: "depth_edge",
            field: Field::F64(|c| &mut c.depth_edge_m),
            domain: Domain::Positive,
        },
        Param {
            name: "max_hole_share",
            field: Field::F64(|c| &mut c.max_hole_share),
            domain: Domain::NonNegative,
        },
        Param {
            name: "k_mature",
            field: Field::F64(|c| &mut c.k_mature),
            domain: Domain::Finite,
        },
        Param {
            name: "truss_link",
            field: Field::F64(|c| &mut c.truss_link),
            domain: Domain::Positive,
        },
        Param {
            name: "truss_radius_share",
            field: Field::F64(|c| &mut c.truss_radius_share),
            domain: Domain::Positive,
        },
        Param {
            name: "min_truss_fruits",
            field: Field::Usize(|c| &mut c.min_truss_fruits),
            domain: Domain::Whole(1, 1000),
        },
        Param {
            name: "min_score",
            field: Field::F32(|c| &mut c.min_score),
            domain: Domain::Unit,
        },
    ],
    check: check_across_keys,
    moved: &[(
        "max_depth",
        "the depth gate is one setting shared with the counter: set `max_depth_m` in the counting settings \
         file (--config)",
    )],
};

/// The checks that involve two keys.
fn check_across_keys(c: &ColorConfig) -> Result<(), String> {
    if c.fruit_diameter_m.0 > c.fruit_diameter_m.1 {
        return Err(format!(
            "min_diameter {} exceeds max_diameter {}",
            c.fruit_diameter_m.0, c.fruit_diameter_m.1
        ));
    }
    Ok(())
}

impl ColorConfig {
    /// Parses `key=value` pairs separated by commas (keys: [`ColorConfig::keys`]); keys not given keep
    /// their defaults. An empty string gives the defaults.
    ///
    /// # Errors
    /// [`DetectError::Spec`], naming the key, for unknown keys, keys given twice, values that are not
    /// numbers, or values out of range; `max_depth` is refused with a pointer to the counting settings'
    /// `max_depth_m`, the depth gate the detector shares with the counter.
    pub fn parse(spec: &str) -> Result<Self, DetectError> {
        TABLE.parse(spec)
    }
}

table_settings!(ColorConfig, TABLE);
