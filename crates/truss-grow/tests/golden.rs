//! truss-grow against independent truth: scikit-learn's DBSCAN labels, scipy's curve_fit, scikit-image's
//! rgb2lab (fixtures written by tools/golden/grow_*.py).

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use serde_json::Value;
use truss_grow::{Dbscan, Logistic, fit_logistic, lab_points};

fn fixture(name: &str) -> Value {
    let path = format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap()
}

fn points<const D: usize>(v: &Value) -> Vec<[f64; D]> {
    v["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let row: Vec<f64> = p
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c.as_f64().unwrap())
                .collect();
            <[f64; D]>::try_from(row).unwrap()
        })
        .collect()
}

fn check_dbscan<const D: usize>(name: &str) {
    let v = fixture(name);
    let pts: Vec<[f64; D]> = points(&v);
    let db = Dbscan {
        eps: v["eps"].as_f64().unwrap(),
        min_samples: v["min_samples"].as_u64().unwrap() as usize,
    };
    let got = db.fit(&pts).unwrap();
    let want: Vec<i32> = v["labels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_i64().unwrap() as i32)
        .collect();
    let core: Vec<bool> = v["core"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_bool().unwrap())
        .collect();
    assert!(
        v["border_in_two_clusters"].as_u64().unwrap() >= 10,
        "fixture must contest border points"
    );
    assert_eq!(got.core, core, "{name}: core points");
    assert_eq!(got.labels, want, "{name}: labels");
}

#[test]
fn dbscan_labels_equal_sklearn_in_space() {
    check_dbscan::<3>("dbscan_space.json");
}

#[test]
fn dbscan_labels_equal_sklearn_in_space_and_colour() {
    check_dbscan::<6>("dbscan_colour.json");
}

#[test]
fn logistic_equals_scipy_curve_fit() {
    let v = fixture("curve_fit.json");
    for (k, s) in v["series"].as_array().unwrap().iter().enumerate() {
        let f = |key: &str| -> Vec<f64> {
            s[key]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c.as_f64().unwrap())
                .collect()
        };
        let (x, y, p0, popt) = (f("x"), f("y"), f("p0"), f("popt"));
        // The data start is the same in both: the generator's copy of start_from_data.
        let start = Logistic::start_from_data(&x, &y);
        for (a, b) in [start.a, start.x0, start.d].iter().zip(&p0) {
            assert!((a - b).abs() <= 1e-12 * b.abs(), "series {k}: start {a} vs {b}");
        }
        let fit = fit_logistic(&x, &y, None).unwrap();
        assert!(fit.converged, "series {k}");
        for (a, b) in [fit.curve.a, fit.curve.x0, fit.curve.d].iter().zip(&popt) {
            assert!(
                (a - b).abs() <= 1e-6 * b.abs(),
                "series {k}: {a} vs curve_fit {b}"
            );
        }
    }
}

/// skimage's sRGB → XYZ matrix rounds to 6 digits, truss-core's to 7 (IEC 61966-2-1): the two differ by
/// about 1e-3 in L*, a*, b*, so the tolerance is 0.005 — far below a visible difference (ΔE 1).
const LAB_TOLERANCE: f64 = 0.005;

#[test]
fn lab_equals_scikit_image() {
    let path = format!("{}/tests/fixtures/lab.csv", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(path).unwrap();
    let mut n = 0;
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        let got = lab_points(&[[v[0] as u8, v[1] as u8, v[2] as u8]])[0];
        for k in 0..3 {
            assert!((got[k] - v[3 + k]).abs() < LAB_TOLERANCE, "{line}: {got:?}");
        }
        n += 1;
    }
    assert!(n > 200);
}
