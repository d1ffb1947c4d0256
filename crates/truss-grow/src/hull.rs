//! The convex hull of a 3-D point set and its volume (seed 003 §3.6 lists the convex-hull volume beside
//! the ellipsoid's), by quickhull: an initial tetrahedron, each face holding the points outside it, the
//! farthest of a face's points added by replacing every face it sees with a fan to their horizon.

use nalgebra::Vector3;

/// Distances within this fraction of the cloud's extent count as on a plane: far below any cloud's noise,
/// far above the rounding of a plane's distance.
const PLANE_TOLERANCE: f64 = 1e-9;

/// One hull face: vertex indices, counter-clockwise seen from outside, its outward unit normal and offset
/// (`n · x = offset` on the plane) and the points still outside it.
struct Face {
    v: [usize; 3],
    normal: Vector3<f64>,
    offset: f64,
    outside: Vec<usize>,
    alive: bool,
}

impl Face {
    fn new(v: [usize; 3], pts: &[Vector3<f64>]) -> Self {
        let n = (pts[v[1]] - pts[v[0]]).cross(&(pts[v[2]] - pts[v[0]]));
        let normal = n / n.norm().max(f64::MIN_POSITIVE);
        Self {
            v,
            normal,
            offset: normal.dot(&pts[v[0]]),
            outside: Vec::new(),
            alive: true,
        }
    }

    fn distance(&self, p: &Vector3<f64>) -> f64 {
        self.normal.dot(p) - self.offset
    }
}

/// A convex hull: triangles over the input points, oriented outward.
#[derive(Debug, Clone, PartialEq)]
pub struct Hull {
    /// Triangles as indices into the input, counter-clockwise seen from outside.
    pub triangles: Vec<[usize; 3]>,
    /// Enclosed volume (input units cubed).
    pub volume: f64,
}

/// The convex hull of `points`, or `None` when they span no volume (fewer than four points, or all on one
/// plane within [`PLANE_TOLERANCE`] of their extent) or hold a non-finite coordinate.
#[must_use]
pub fn convex_hull(points: &[[f64; 3]]) -> Option<Hull> {
    if points.len() < 4 || points.iter().any(|p| p.iter().any(|c| !c.is_finite())) {
        return None;
    }
    let pts: Vec<Vector3<f64>> = points.iter().map(|p| Vector3::from(*p)).collect();
    // 1. The initial tetrahedron: the extreme pair along x, the point farthest from their line, the
    // point farthest from the plane of the three.
    let (i0, i1) = (0..pts.len()).fold((0, 0), |(lo, hi), i| {
        (
            if pts[i].x < pts[lo].x { i } else { lo },
            if pts[i].x > pts[hi].x { i } else { hi },
        )
    });
    let extent = crate::grid::largest_extent(&pts);
    let tol = PLANE_TOLERANCE * extent;
    let (i0, i1) = if (pts[i1] - pts[i0]).norm() > tol {
        (i0, i1)
    } else {
        return None;
    };
    let line = (pts[i1] - pts[i0]).normalize();
    let off_line = |p: &Vector3<f64>| {
        let w = p - pts[i0];
        (w - line * w.dot(&line)).norm()
    };
    let i2 = (0..pts.len()).max_by(|&a, &b| off_line(&pts[a]).total_cmp(&off_line(&pts[b])))?;
    if off_line(&pts[i2]) <= tol {
        return None;
    }
    let base = Face::new([i0, i1, i2], &pts);
    let i3 = (0..pts.len()).max_by(|&a, &b| {
        base.distance(&pts[a])
            .abs()
            .total_cmp(&base.distance(&pts[b]).abs())
    })?;
    if base.distance(&pts[i3]).abs() <= tol {
        return None;
    }
    let [i0, i1, i2] = if base.distance(&pts[i3]) > 0.0 {
        [i0, i2, i1]
    } else {
        [i0, i1, i2]
    };
    let mut faces: Vec<Face> = [[i0, i1, i2], [i0, i3, i1], [i1, i3, i2], [i2, i3, i0]]
        .into_iter()
        .map(|v| Face::new(v, &pts))
        .collect();
    // 2. Every other point to the first face it lies outside of; the rest are inside.
    assign(
        &pts,
        (0..pts.len()).filter(|&i| ![i0, i1, i2, i3].contains(&i)),
        &mut faces,
        0,
        tol,
    );
    // 3. Add each face's farthest outside point until no face has any. `alive` lists the live faces
    // (the visibility scan's), `pending` those that may hold outside points.
    let mut alive: Vec<usize> = (0..4).collect();
    let mut pending: Vec<usize> = (0..4).collect();
    while let Some(f) = pending.pop() {
        if !faces[f].alive || faces[f].outside.is_empty() {
            continue;
        }
        let p = *faces[f]
            .outside
            .iter()
            .max_by(|&&a, &&b| faces[f].distance(&pts[a]).total_cmp(&faces[f].distance(&pts[b])))?;
        let visible: Vec<usize> = alive
            .iter()
            .copied()
            .filter(|&g| faces[g].distance(&pts[p]) > tol)
            .collect();
        // The horizon: edges of visible faces whose reverse is on no visible face.
        let edges: Vec<(usize, usize)> = visible
            .iter()
            .flat_map(|&g| {
                let v = faces[g].v;
                [(v[0], v[1]), (v[1], v[2]), (v[2], v[0])]
            })
            .collect();
        let horizon: Vec<(usize, usize)> = edges
            .iter()
            .copied()
            .filter(|&(a, b)| !edges.contains(&(b, a)))
            .collect();
        // A horizon that is not one loop (rounding at a near-coplanar point) leaves that point out.
        let loop_ok = horizon.len() >= 3
            && horizon
                .iter()
                .all(|&(a, _)| horizon.iter().filter(|&&(_, b)| b == a).count() == 1);
        if !loop_ok {
            faces[f].outside.retain(|&q| q != p);
            pending.push(f);
            continue;
        }
        let mut orphans = Vec::new();
        for &g in &visible {
            faces[g].alive = false;
            orphans.append(&mut faces[g].outside);
        }
        alive.retain(|&g| faces[g].alive);
        let first_new = faces.len();
        for (a, b) in horizon {
            alive.push(faces.len());
            pending.push(faces.len());
            faces.push(Face::new([a, b, p], &pts));
        }
        assign(
            &pts,
            orphans.into_iter().filter(|&q| q != p),
            &mut faces,
            first_new,
            tol,
        );
    }
    // 4. Volume: tetrahedra from an inside point (the initial tetrahedron's centroid) to every face.
    let o = (pts[i0] + pts[i1] + pts[i2] + pts[i3]) / 4.0;
    let live: Vec<&Face> = faces.iter().filter(|f| f.alive).collect();
    let volume = live
        .iter()
        .map(|f| (pts[f.v[0]] - o).dot(&(pts[f.v[1]] - o).cross(&(pts[f.v[2]] - o))) / 6.0)
        .sum();
    Some(Hull {
        triangles: live.iter().map(|f| f.v).collect(),
        volume,
    })
}

/// Puts each of `candidates` in the outside list of the first face from `from` on that it lies outside of
/// by more than `tol`; points outside none are inside the hull and dropped.
fn assign(
    pts: &[Vector3<f64>],
    candidates: impl Iterator<Item = usize>,
    faces: &mut [Face],
    from: usize,
    tol: f64,
) {
    for q in candidates {
        if let Some(face) = faces[from..]
            .iter_mut()
            .find(|f| f.alive && f.distance(&pts[q]) > tol)
        {
            face.outside.push(q);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use truss_core::rng::Rng;

    fn inside_all_faces(h: &Hull, pts: &[[f64; 3]]) {
        let v: Vec<Vector3<f64>> = pts.iter().map(|p| Vector3::from(*p)).collect();
        for t in &h.triangles {
            let f = Face::new(*t, &v);
            for (i, p) in v.iter().enumerate() {
                assert!(
                    f.distance(p) <= 1e-9,
                    "point {i} outside face {t:?} by {}",
                    f.distance(p)
                );
            }
        }
    }

    #[test]
    fn cube_with_inner_and_face_points_has_volume_one() {
        let mut rng = Rng::new(2, 0);
        let mut pts: Vec<[f64; 3]> = (0..8)
            .map(|k| [f64::from(k & 1), f64::from((k >> 1) & 1), f64::from((k >> 2) & 1)])
            .collect();
        for _ in 0..300 {
            pts.push([rng.unit(), rng.unit(), rng.unit()]);
            pts.push([rng.unit(), 0.0, rng.unit()]);
        }
        let h = convex_hull(&pts).unwrap();
        assert!((h.volume - 1.0).abs() < 1e-12, "{}", h.volume);
        inside_all_faces(&h, &pts);
    }

    #[test]
    fn tetrahedron_volume_is_a_sixth() {
        let pts = [
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 3.0, 0.0],
            [0.0, 0.0, 4.0],
            [0.1, 0.1, 0.1],
        ];
        let h = convex_hull(&pts).unwrap();
        assert!((h.volume - 4.0).abs() < 1e-12, "{}", h.volume);
        assert_eq!(h.triangles.len(), 4);
    }

    /// 3,000 points on a sphere of radius 20: the hull's volume lies just below the sphere's (a polyhedron
    /// inscribed in it), within 1 %; every point is inside every face.
    #[test]
    fn sampled_sphere_volume_within_a_percent_below() {
        let mut rng = Rng::new(9, 0);
        let r = 20.0;
        let mut pts = Vec::new();
        while pts.len() < 3000 {
            let v = [0, 1, 2].map(|_| rng.uniform(-1.0, 1.0));
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if n > 0.1 && n <= 1.0 {
                pts.push(v.map(|c| c / n * r + 5.0));
            }
        }
        let h = convex_hull(&pts).unwrap();
        let exact = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        assert!(
            h.volume < exact && h.volume > 0.99 * exact,
            "{} vs {exact}",
            h.volume
        );
        inside_all_faces(&h, &pts);
    }

    #[test]
    fn flat_or_tiny_inputs_have_no_hull() {
        assert!(convex_hull(&[[0.0; 3]; 3]).is_none());
        let plane: Vec<[f64; 3]> = (0..50)
            .map(|k| [f64::from(k % 7), f64::from(k / 7), 0.0])
            .collect();
        assert!(convex_hull(&plane).is_none());
        assert!(convex_hull(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, f64::NAN]]).is_none());
    }
}
