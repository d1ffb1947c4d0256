//! One day's cloud to a fruit table (seed 003 §3.5–3.7 as numbered steps): find the reference ball, scale
//! to millimetres (eq. 4), cluster by space + colour, fit each cluster, keep those shaped like fruit, grade
//! their colour.

use rayon::prelude::*;
use truss_core::ripeness_k;

use crate::colour::{
    ColourStats, HUE_BOUNDS, Stage, classify_stage, colour_stats, front_red_share, lab_points,
};
use crate::dbscan::{Clustering, Dbscan, NOISE};
use crate::hull::convex_hull;
use crate::shape::{
    Diameters, Ellipsoid, FitQuality, QualityGate, Sphere, diameters, even_subsample,
    fit_ellipsoid_algebraic, fit_sphere, fit_spheroid, quality,
};
use crate::{GrowError, metric_size};

/// Settings of the day step. Lengths in millimetres (after eq. 4's scale).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaySettings {
    /// True diameter of the reference ball, mm (the seed's 40 mm ping-pong ball).
    pub reference_mm: f64,
    /// Millimetres per cloud unit when the cloud has no ball (1000 for a metric cloud in metres); `None`
    /// where the unit is unknown (SfM), so a missing ball is an error.
    pub fallback_mm_per_unit: Option<f64>,
    /// DBSCAN radius, mm: three times a fused cloud's ~1 mm spacing, well under the 6 mm between fruit.
    pub eps_mm: f64,
    /// DBSCAN `min_samples`.
    pub min_samples: usize,
    /// Millimetres per CIELAB unit in the clustering distance (a*, b*): 0.03 keeps a ripening fruit whole
    /// (its front, 70 units over a few mm, adds 2 mm) and still parts a red fruit from a green leaf it touches
    /// by 2 mm more than space alone. 0.1 split turning fruit at their front in MVS clouds.
    pub colour_mm: f64,
    /// Smallest cluster fitted, points.
    pub min_points: usize,
    /// Fit gate.
    pub gate: QualityGate,
    /// Plausible transverse diameters of a fruit, mm.
    pub fruit_mm: (f64, f64),
    /// Plausible shape indices (vertical / transverse).
    pub shape_index: (f64, f64),
    /// Hue bounds of the stage classifier.
    pub hue_bounds: [f64; 5],
}

impl Default for DaySettings {
    fn default() -> Self {
        Self {
            reference_mm: 40.0,
            fallback_mm_per_unit: None,
            eps_mm: 3.0,
            min_samples: 10,
            colour_mm: 0.03,
            min_points: 60,
            gate: QualityGate::default(),
            fruit_mm: (4.0, 60.0),
            shape_index: (0.6, 1.4),
            hue_bounds: HUE_BOUNDS,
        }
    }
}

/// The reference ball found in a cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// Its sphere, cloud units.
    pub sphere: Sphere,
    /// Millimetres per cloud unit (eq. 4: true over measured diameter).
    pub mm_per_unit: f64,
    /// Points on it.
    pub points: usize,
    /// Its fit quality.
    pub quality: FitQuality,
}

/// One fruit seen on one day.
#[derive(Debug, Clone, PartialEq)]
pub struct FruitObservation {
    /// Centre relative to the reference ball's centre, mm (cloud axes).
    pub centre_mm: [f64; 3],
    /// Centre in cloud units and frame.
    pub centre_cloud: [f64; 3],
    /// The fitted spheroid, mm, relative to the ball (polar axis last).
    pub ellipsoid: Ellipsoid,
    /// Diameters, volume, shape index (mm, mm³).
    pub size: Diameters,
    /// Volume of the convex hull of (an even subsample of [`HULL_POINTS`] of) the cluster's points, mm³ (the
    /// seed's second volume; a one-sided cloud gives less than the fruit's), 0 when they span no volume.
    pub hull_volume: f64,
    /// Residual and coverage.
    pub quality: FitQuality,
    /// Whether the fit passed the gate.
    pub good: bool,
    /// Colour summary.
    pub colour: ColourStats,
    /// Stage from the colour front ([`crate::colour::front_red_share`]).
    pub stage: Stage,
    /// The coloured share of the surface that stage is graded on.
    pub red_share: f64,
    /// Stage from the mean hue alone ([`classify_stage`]), for comparison.
    pub stage_hue: Stage,
    /// Seed 000's k-index of the mean colour.
    pub k_index: f64,
    /// Points in the cluster.
    pub points: usize,
    /// Indices of those points in the input.
    pub members: Vec<usize>,
}

/// One day's result.
#[derive(Debug, Clone, PartialEq)]
pub struct DayResult {
    /// The reference, when the cloud had one.
    pub reference: Option<Reference>,
    /// Millimetres per cloud unit used.
    pub mm_per_unit: f64,
    /// Fruit, in cluster order.
    pub fruit: Vec<FruitObservation>,
    /// Clusters found (all, fruit or not).
    pub clusters: usize,
    /// Clusters rejected as not fruit-shaped (leaves, stems) or too small.
    pub rejected: usize,
    /// Noise points.
    pub noise: usize,
    /// Centroids (mm from the ball) of every cluster of at least `min_points`, fruit or not (leaves, stem):
    /// the landmarks that register days of unknown frame.
    pub landmarks: Vec<[f64; 3]>,
}

/// Lightness and chroma of a ping-pong ball's white, shaded down to 0.7 of its 93: greyer than any fruit or
/// leaf (their chroma is over 30) and brighter than dark noise.
const WHITE_MIN_L: f64 = 55.0;
/// See [`WHITE_MIN_L`].
const WHITE_MAX_CHROMA: f64 = 12.0;
/// Sampled points of the white-point spacing estimate.
const SPACING_SAMPLES: usize = 400;

fn norm3(p: [f64; 3]) -> f64 {
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

fn is_white(lab: &[f64; 3]) -> bool {
    lab[0] > WHITE_MIN_L && lab[1].hypot(lab[2]) < WHITE_MAX_CHROMA
}

/// The points that are not white (the reference ball, the backdrop): those the fruit are found among.
#[must_use]
pub fn coloured(lab: &[[f64; 3]]) -> Vec<usize> {
    (0..lab.len())
        .into_par_iter()
        .filter(|&i| !is_white(&lab[i]))
        .collect()
}

/// The day step's DBSCAN features of the points `keep`: position in mm from `origin` (`mm_per_unit` per
/// cloud unit), then a* and b* times `colour_mm` (mm per CIELAB unit), so that one eps spans both.
#[must_use]
pub fn features(
    points: &[[f64; 3]],
    lab: &[[f64; 3]],
    keep: &[usize],
    origin: [f64; 3],
    mm_per_unit: f64,
    colour_mm: f64,
) -> Vec<[f64; 5]> {
    keep.par_iter()
        .map(|&i| {
            let p = points[i];
            let m = [0, 1, 2].map(|k| (p[k] - origin[k]) * mm_per_unit);
            [m[0], m[1], m[2], lab[i][1] * colour_mm, lab[i][2] * colour_mm]
        })
        .collect()
}

/// A cloud of unknown unit clustered by [`cluster_in_spacing_units`].
#[derive(Debug, Clone, PartialEq)]
pub struct SpacingClusters {
    /// The cloud's median nearest-neighbour spacing, in its own unit.
    pub spacing: f64,
    /// The clustering (labels per point).
    pub clustering: Clustering,
    /// Points of each cluster.
    pub sizes: Vec<usize>,
}

/// Clusters every point of a cloud whose unit is unknown (no reference ball: a photogrammetry cloud)
/// over space and colour with the day step's settings, lengths in units of the cloud's median spacing
/// (a fused cloud's is 1 mm, the day step's unit): eps `eps_mm` spacings, `colour_mm` spacings per
/// CIELAB unit.
///
/// # Errors
/// Lengths that differ, or fewer than two distinct points.
pub fn cluster_in_spacing_units(
    points: &[[f64; 3]],
    rgb: &[[u8; 3]],
    s: &DaySettings,
) -> Result<SpacingClusters, GrowError> {
    if points.len() != rgb.len() {
        return Err(GrowError::TooFewPoints {
            what: "colours",
            got: rgb.len(),
            need: points.len(),
        });
    }
    let spacing = median_spacing(points);
    if spacing.is_nan() || spacing <= 0.0 {
        return Err(GrowError::TooFewPoints {
            what: "distinct points",
            got: usize::from(!points.is_empty()),
            need: 2,
        });
    }
    let lab = lab_points(rgb);
    let all: Vec<usize> = (0..points.len()).collect();
    let features = features(points, &lab, &all, [0.0; 3], 1.0, s.colour_mm * spacing);
    let clustering = Dbscan {
        eps: s.eps_mm * spacing,
        min_samples: s.min_samples,
    }
    .fit(&features)?;
    let mut sizes = vec![0usize; clustering.clusters];
    for &l in &clustering.labels {
        if l != NOISE {
            sizes[l as usize] += 1;
        }
    }
    Ok(SpacingClusters {
        spacing,
        clustering,
        sizes,
    })
}

/// Fewest labelled points of a cluster that make a detected fruit of it: fewer are a box's stray pixels
/// (its ellipse reaching a neighbour's edge), not a fruit to split the cluster for.
const MIN_INSTANCE_POINTS: usize = 10;

/// The members of one cluster, split between the detected fruit (instance ids ≥ 0 with at least
/// [`MIN_INSTANCE_POINTS`] members) they hold, each member to the nearest fruit's labelled centroid in
/// space; one part when the cluster holds fewer than two such fruit.
fn split_by_instances(
    members: Vec<usize>,
    features: &[[f64; 5]],
    instance: impl Fn(usize) -> i64,
) -> Vec<Vec<usize>> {
    let mut sums: std::collections::BTreeMap<i64, ([f64; 3], usize)> = std::collections::BTreeMap::new();
    for &k in &members {
        let id = instance(k);
        if id >= 0 {
            let e = sums.entry(id).or_insert(([0.0; 3], 0));
            for (sum, v) in e.0.iter_mut().zip(&features[k]) {
                *sum += v;
            }
            e.1 += 1;
        }
    }
    let centroids: Vec<[f64; 3]> = sums
        .values()
        .filter(|(_, n)| *n >= MIN_INSTANCE_POINTS)
        .map(|(sum, n)| sum.map(|v| v / *n as f64))
        .collect();
    if centroids.len() < 2 {
        return vec![members];
    }
    let mut parts = vec![Vec::new(); centroids.len()];
    for k in members {
        let p = [features[k][0], features[k][1], features[k][2]];
        let nearest = (0..centroids.len())
            .min_by(|&a, &b| {
                crate::grid::dist2(&p, &centroids[a]).total_cmp(&crate::grid::dist2(&p, &centroids[b]))
            })
            .unwrap_or(0);
        parts[nearest].push(k);
    }
    parts
}

/// Median nearest-neighbour distance of (an even sample of 400 of) `pts`, brute force against all of
/// them: the ball has a few thousand points, a small plant's cloud tens of thousands. 0 for fewer than two.
#[must_use]
pub fn median_spacing(pts: &[[f64; 3]]) -> f64 {
    let step = (pts.len() / SPACING_SAMPLES).max(1);
    let mut d: Vec<f64> = (0..pts.len())
        .step_by(step)
        .map(|i| {
            pts.iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, q)| crate::grid::dist2(&pts[i], q))
                .fold(f64::INFINITY, f64::min)
                .sqrt()
        })
        .collect();
    d.sort_by(f64::total_cmp);
    d.get(d.len() / 2).copied().unwrap_or(0.0)
}

/// Finds the reference ball: white points, their largest DBSCAN cluster (radius four spacings), a sphere
/// fit, then a refit on the points within three RMS of it.
fn find_reference(
    points: &[[f64; 3]],
    lab: &[[f64; 3]],
    s: &DaySettings,
) -> Result<Option<Reference>, GrowError> {
    let white: Vec<[f64; 3]> = points
        .iter()
        .zip(lab)
        .filter(|(_, c)| is_white(c))
        .map(|(p, _)| *p)
        .collect();
    if white.len() < s.min_points {
        return Ok(None);
    }
    let spacing = median_spacing(&white);
    if spacing <= 0.0 {
        return Ok(None);
    }
    let c = Dbscan {
        eps: 4.0 * spacing,
        min_samples: s.min_samples,
    }
    .fit(&white)?;
    let mut sizes = vec![0usize; c.clusters];
    for &l in &c.labels {
        if l != NOISE {
            sizes[l as usize] += 1;
        }
    }
    let Some(best) = (0..c.clusters).max_by_key(|&k| sizes[k]) else {
        return Ok(None);
    };
    let ball: Vec<[f64; 3]> = white
        .iter()
        .zip(&c.labels)
        .filter(|(_, l)| **l == best as i32)
        .map(|(p, _)| *p)
        .collect();
    if ball.len() < s.min_points {
        return Ok(None);
    }
    let first = fit_sphere(&ball)?;
    let as_ellipsoid = |sp: &Sphere| Ellipsoid {
        centre: sp.centre,
        semi_axes: [sp.radius; 3],
        axes_dir: nalgebra::Matrix3::identity(),
    };
    let q = quality(&as_ellipsoid(&first), &ball);
    let inliers: Vec<[f64; 3]> = ball
        .iter()
        .copied()
        .filter(|p| as_ellipsoid(&first).radial_distance(p).abs() <= 3.0 * q.rms)
        .collect();
    let sphere = if inliers.len() >= s.min_points {
        fit_sphere(&inliers)?
    } else {
        first
    };
    let quality = quality(&as_ellipsoid(&sphere), &inliers);
    Ok(Some(Reference {
        sphere,
        mm_per_unit: metric_size(1.0, 2.0 * sphere.radius, s.reference_mm),
        points: inliers.len(),
        quality,
    }))
}

/// Most points a spheroid fit iterates on ([`even_subsample`]: spread evenly over the cluster's surface):
/// 800 surface points pin a fruit's five shape parameters far below the noise, and bound the cost of large
/// clusters.
const FIT_POINTS: usize = 800;

/// Fits one cluster (mm coordinates): the seed's algebraic ellipsoid where it is one, as the start of the
/// geometric spheroid; else the sphere fit as the start.
fn fit_cluster(all: &[[f64; 3]]) -> Result<Ellipsoid, GrowError> {
    let sample = even_subsample(all, FIT_POINTS);
    let pts = sample.as_slice();
    let (start, axis) = match fit_ellipsoid_algebraic(pts) {
        Ok(e) if e.semi_axes.iter().all(|&a| a > 1.0 && a < 60.0) => (e, e.distinct_axis()),
        _ => {
            let s = fit_sphere(pts)?;
            (
                Ellipsoid {
                    centre: s.centre,
                    semi_axes: [s.radius; 3],
                    axes_dir: nalgebra::Matrix3::identity(),
                },
                2,
            )
        }
    };
    fit_spheroid(pts, &start, axis)
}

/// What one cluster turned out to be (its landmark: the centroid, mm from the ball).
enum Outcome {
    /// Fewer than `min_points`: not fitted, no landmark.
    TooSmall,
    /// Not fruit-shaped (a leaf, the stem) or no fit.
    Rejected([f64; 3]),
    /// Fruit-shaped but with no colour to grade (no points left).
    NoColour([f64; 3]),
    /// A fruit.
    Fruit([f64; 3], Box<FruitObservation>),
}

/// Extent past which a cluster is no fruit and is not fitted: two of the largest plausible fruit.
const MAX_EXTENT_FRUITS: f64 = 2.0;

/// What every cluster's analysis reads.
struct ClusterContext<'a> {
    features: &'a [[f64; 5]],
    keep: &'a [usize],
    lab: &'a [[f64; 3]],
    rgb: &'a [[u8; 3]],
    reference: Option<&'a Reference>,
    mm_per_unit: f64,
    origin: [f64; 3],
    settings: &'a DaySettings,
}

impl ClusterContext<'_> {
    /// One cluster (indices into `features`): its centroid, fit, gate and colour.
    fn analyse(&self, m: &[usize]) -> Outcome {
        let s = self.settings;
        if m.len() < s.min_points {
            return Outcome::TooSmall;
        }
        let pts: Vec<[f64; 3]> = m
            .iter()
            .map(|&k| [self.features[k][0], self.features[k][1], self.features[k][2]])
            .collect();
        let n = pts.len() as f64;
        let landmark = pts.iter().fold([0.0; 3], |a, p| {
            [a[0] + p[0] / n, a[1] + p[1] / n, a[2] + p[2] / n]
        });
        let extent = crate::grid::largest_extent(&pts);
        if extent > MAX_EXTENT_FRUITS * s.fruit_mm.1 {
            return Outcome::Rejected(landmark);
        }
        let Ok(e) = fit_cluster(&pts) else {
            return Outcome::Rejected(landmark);
        };
        let size = diameters(&e, 2);
        let q = quality(&e, &pts);
        // The ball's shadowed side, if any of it escaped the white mask, is no fruit.
        let on_ball = self
            .reference
            .is_some_and(|r| norm3(e.centre) < r.sphere.radius * self.mm_per_unit);
        let fruit_like = !on_ball
            && (s.fruit_mm.0..=s.fruit_mm.1).contains(&size.transverse)
            && (s.shape_index.0..=s.shape_index.1).contains(&size.shape_index)
            && q.rms_rel <= 2.0 * s.gate.max_rms_rel;
        if !fruit_like {
            return Outcome::Rejected(landmark);
        }
        // 6. Colour: a*–b* slope, hue, stage, k-index.
        let idx: Vec<usize> = m.iter().map(|&k| self.keep[k]).collect();
        let fl: Vec<[f64; 3]> = idx.iter().map(|&i| self.lab[i]).collect();
        let Some(colour) = colour_stats(&fl) else {
            return Outcome::NoColour(landmark);
        };
        let mean_rgb = {
            let n = idx.len() as f64;
            let sum = idx.iter().fold([0.0; 3], |a, &i| {
                [0, 1, 2].map(|k| a[k] + f64::from(self.rgb[i][k]))
            });
            sum.map(|v| (v / n).round() as u8)
        };
        let centre_cloud = [0, 1, 2].map(|k| e.centre[k] / self.mm_per_unit + self.origin[k]);
        let offsets: Vec<[f64; 3]> = pts
            .iter()
            .map(|p| [0, 1, 2].map(|k| p[k] - e.centre[k]))
            .collect();
        let red_share = front_red_share(&offsets, &fl);
        Outcome::Fruit(
            landmark,
            Box::new(FruitObservation {
                centre_mm: e.centre,
                centre_cloud,
                ellipsoid: e,
                size,
                hull_volume: convex_hull(&even_subsample(&pts, HULL_POINTS)).map_or(0.0, |h| h.volume),
                quality: q,
                good: s.gate.passes(&q),
                stage: Stage::from_red_share(red_share),
                red_share,
                stage_hue: classify_stage(&colour, &s.hue_bounds),
                colour,
                k_index: ripeness_k(mean_rgb),
                points: idx.len(),
                members: idx,
            }),
        )
    }
}

/// Points of a fruit's convex hull ([`even_subsample`]): on a convex surface nearly every point is a hull
/// vertex, so the hull costs about points × faces; 400 evenly spread points inscribe a polyhedron about
/// 2 % below a sphere's volume (1 % at 3,000, `hull` tests) at a tenth of the full cluster's cost.
pub const HULL_POINTS: usize = 400;

/// Analyses one day's cloud (`points` in any unit and frame, `rgb` 8-bit sRGB per point).
///
/// # Errors
/// Lengths that differ, a non-finite coordinate, or no reference ball where the unit is unknown.
pub fn analyse_day(points: &[[f64; 3]], rgb: &[[u8; 3]], s: &DaySettings) -> Result<DayResult, GrowError> {
    analyse_day_with(points, rgb, None, s)
}

/// [`analyse_day`], with each point's fruit from a detector where known (`instances`, −1 for none: boxes
/// lifted onto a fused cloud by `truss cloud --detections`): a cluster holding points of several fruit is
/// split between them, each of its points going to the fruit whose labelled points' centroid is nearest.
///
/// # Errors
/// As [`analyse_day`], or `instances` of another length than the points.
pub fn analyse_day_with(
    points: &[[f64; 3]],
    rgb: &[[u8; 3]],
    instances: Option<&[i64]>,
    s: &DaySettings,
) -> Result<DayResult, GrowError> {
    if let Some(inst) = instances
        && inst.len() != points.len()
    {
        return Err(GrowError::TooFewPoints {
            what: "instance labels",
            got: inst.len(),
            need: points.len(),
        });
    }
    if points.len() != rgb.len() {
        return Err(GrowError::TooFewPoints {
            what: "colours",
            got: rgb.len(),
            need: points.len(),
        });
    }
    if let Some(index) = points.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        return Err(GrowError::NotFinite {
            what: "cloud point",
            index,
        });
    }
    // 1. CIELAB per point (truss-core's D65 conversion).
    let lab = lab_points(rgb);
    // 2. The reference ball and eq. 4's scale.
    let reference = find_reference(points, &lab, s)?;
    let (mm_per_unit, origin) = match (&reference, s.fallback_mm_per_unit) {
        (Some(r), _) => (r.mm_per_unit, r.sphere.centre),
        (None, Some(k)) => (k, [0.0; 3]),
        (None, None) => return Err(GrowError::NoReference),
    };
    // 3. Space (mm, from the ball) + colour (a*, b*) features of the non-white points.
    let keep = coloured(&lab);
    let features = features(points, &lab, &keep, origin, mm_per_unit, s.colour_mm);
    // 4. DBSCAN.
    let c = Dbscan {
        eps: s.eps_mm,
        min_samples: s.min_samples,
    }
    .fit(&features)?;
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); c.clusters];
    let mut noise = 0;
    for (k, &l) in c.labels.iter().enumerate() {
        if l == NOISE {
            noise += 1;
        } else {
            members[l as usize].push(k);
        }
    }
    // 4b. Clusters that hold several detected fruit split between them.
    if let Some(inst) = instances {
        members = members
            .into_iter()
            .flat_map(|m| split_by_instances(m, &features, |k| inst[keep[k]]))
            .collect();
    }
    // 5. Fit every cluster (in parallel); keep the fruit-shaped ones, in cluster order.
    let ctx = ClusterContext {
        features: &features,
        keep: &keep,
        lab: &lab,
        rgb,
        reference: reference.as_ref(),
        mm_per_unit,
        origin,
        settings: s,
    };
    let outcomes: Vec<Outcome> = members.par_iter().map(|m| ctx.analyse(m)).collect();
    let mut fruit = Vec::new();
    let mut rejected = 0;
    let mut landmarks = Vec::new();
    for o in outcomes {
        match o {
            Outcome::TooSmall => rejected += 1,
            Outcome::Rejected(l) => {
                landmarks.push(l);
                rejected += 1;
            }
            Outcome::NoColour(l) => landmarks.push(l),
            Outcome::Fruit(l, f) => {
                landmarks.push(l);
                fruit.push(*f);
            }
        }
    }
    Ok(DayResult {
        reference,
        mm_per_unit,
        fruit,
        clusters: c.clusters,
        rejected,
        noise,
        landmarks,
    })
}
