//! The shape fits against exact truth: points sampled on known ellipsoids and spheres, full and one-sided.

#![allow(clippy::unwrap_used, clippy::too_many_arguments)] // test helpers fail loudly

use nalgebra::{Rotation3, Vector3};
use truss_core::rng::Rng;
use truss_grow::shape::{QualityGate, quality};
use truss_grow::{diameters, fit_ellipsoid_algebraic, fit_sphere, fit_spheroid, metric_size};

/// Points on a spheroid (transverse semi-axis t, polar v along `axis`) at `centre`, over directions with
/// `dir · view >= cos_limit` (1 = a point, −1 = all round), radial noise `sigma`.
fn spheroid_points(
    rng: &mut Rng,
    n: usize,
    t: f64,
    v: f64,
    axis: Vector3<f64>,
    view: Vector3<f64>,
    cos_limit: f64,
    sigma: f64,
) -> Vec<[f64; 3]> {
    let rot = Rotation3::rotation_between(&Vector3::z(), &axis).unwrap();
    let centre = Vector3::new(0.3, -0.2, 0.5);
    let mut out = Vec::new();
    while out.len() < n {
        let z = rng.uniform(-1.0, 1.0);
        let phi = rng.uniform(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).sqrt();
        let unit = Vector3::new(r * phi.cos() * t, r * phi.sin() * t, z * v);
        let p = rot * unit;
        if p.normalize().dot(&view) < cos_limit {
            continue;
        }
        let noisy = p * (1.0 + sigma * rng.normal() / p.norm());
        out.push((noisy + centre).into());
    }
    out
}

#[test]
fn algebraic_ellipsoid_recovers_a_full_cloud() {
    let mut rng = Rng::new(11, 0);
    let axis = Vector3::new(0.2, 1.0, 0.1).normalize();
    let pts = spheroid_points(&mut rng, 2000, 0.020, 0.017, axis, Vector3::z(), -1.0, 0.0002);
    let e = fit_ellipsoid_algebraic(&pts).unwrap();
    let k = e.axis_nearest(axis.into());
    assert_eq!(k, e.distinct_axis());
    let d = diameters(&e, k);
    assert!((d.transverse - 0.040).abs() < 0.0004, "{d:?}");
    assert!((d.vertical - 0.034).abs() < 0.0004, "{d:?}");
    let v = 4.0 / 3.0 * std::f64::consts::PI * 0.02 * 0.02 * 0.017;
    assert!((d.volume - v).abs() < 0.02 * v);
    let q = quality(&e, &pts);
    assert!(q.coverage > 0.95 && QualityGate::default().passes(&q), "{q:?}");
}

#[test]
fn spheroid_fit_recovers_a_one_sided_cloud() {
    let mut rng = Rng::new(12, 0);
    let axis = Vector3::new(0.1, 1.0, -0.15).normalize();
    // Seen from one side (a cap of about 140°), 0.3 mm noise on a 40 mm fruit: the seed's common case.
    let pts = spheroid_points(&mut rng, 1500, 0.020, 0.018, axis, -Vector3::z(), -0.3, 0.0003);
    let start = fit_sphere(&pts).unwrap();
    let init = truss_grow::Ellipsoid {
        centre: start.centre,
        semi_axes: [start.radius; 3],
        axes_dir: nalgebra::Matrix3::from_columns(&[Vector3::x(), Vector3::z(), -Vector3::y()]),
    };
    let e = fit_spheroid(&pts, &init, 2).unwrap();
    let d = diameters(&e, 2);
    assert!((d.transverse - 0.040).abs() < 0.04 * 0.02, "{d:?}");
    assert!((d.vertical - 0.036).abs() < 0.04 * 0.036, "{d:?}");
    let q = quality(&e, &pts);
    assert!(q.coverage < 0.8 && q.coverage > 0.3, "{q:?}");
}

#[test]
fn sphere_fit_and_eq4_scale() {
    let mut rng = Rng::new(13, 0);
    // A 40 mm ball in a cloud scaled by 0.37 (an SfM cloud's arbitrary unit), seen from one side.
    let pts: Vec<[f64; 3]> = spheroid_points(
        &mut rng,
        800,
        0.02,
        0.02,
        Vector3::y(),
        Vector3::z(),
        -0.2,
        0.0002,
    )
    .into_iter()
    .map(|p| p.map(|c| c * 0.37))
    .collect();
    let s = fit_sphere(&pts).unwrap();
    assert!((s.radius - 0.0074).abs() < 0.0074 * 0.01, "{s:?}");
    // A 30 mm length in the same cloud is 30 mm after eq. 4.
    let mm = metric_size(0.030 * 0.37, 2.0 * s.radius, 40.0);
    assert!((mm - 30.0).abs() < 0.3, "{mm}");
}

#[test]
fn fits_refuse_bad_clouds() {
    assert!(fit_sphere(&[[0.0; 3]; 3]).is_err());
    assert!(fit_ellipsoid_algebraic(&[[0.0, 0.0, f64::NAN]; 20]).is_err());
    // A plane is no ellipsoid.
    let plane: Vec<[f64; 3]> = (0..50)
        .map(|i| [f64::from(i % 7), f64::from(i / 7), 0.0])
        .collect();
    assert!(fit_ellipsoid_algebraic(&plane).is_err());
}
