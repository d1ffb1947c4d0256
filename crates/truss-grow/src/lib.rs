//! Seed 003's growth monitoring (Timprae et al.): fruit size, ripeness and growth curves over a season from
//! point clouds.
//!
//! The steps, each its own module: a uniform [`grid`] for radius queries; [`dbscan`] over space + CIELAB
//! colour with scikit-learn's labels; the [`shape`] fits (the seed's least-squares ellipsoid, eq. 1–3, a
//! geometric spheroid for partial clouds, the reference sphere and eq. 4's scale) with residual and
//! coverage; the convex [`hull`] and its volume; [`colour`] (the a*–b* slope, hue, the stage classifier); the [`logistic`] curve (eq. 5) by
//! Levenberg–Marquardt ([`lm`]); [`fuse`] makes a metric cloud from RGB-D frames and their poses; [`day`] runs them on one day's cloud, [`season`] links days and fits curves, [`compare`] sets two seasons side by side, [`eval`] scores a season against its truth. No file I/O: readers live in truss-io.

pub mod colour;
pub mod compare;
pub mod day;
pub mod dbscan;
mod error;
pub mod eval;
pub mod fuse;
pub mod grid;
pub mod hull;
pub mod lm;
pub mod logistic;
pub mod season;
pub mod shape;

pub use colour::{ColourStats, Stage, classify_stage, colour_stats, lab_points};
pub use dbscan::{Clustering, Dbscan, NOISE};
pub use error::GrowError;
pub use hull::{Hull, convex_hull};
pub use logistic::{CurveFit, Logistic, fit_logistic};
pub use shape::{
    Diameters, Ellipsoid, FitQuality, Sphere, diameters, even_subsample, fit_ellipsoid_algebraic, fit_sphere,
    fit_spheroid, quality,
};

/// Eq. 4: a length measured in cloud units, in millimetres, given the reference sphere's measured diameter
/// (cloud units) and its true diameter (mm): `S = L / L_ref × D_ref`.
#[must_use]
pub fn metric_size(length: f64, reference_length: f64, reference_mm: f64) -> f64 {
    length / reference_length * reference_mm
}
