//! A metric point cloud fused from a pass's RGB-D frames and their poses (seed 003 §2.2's fused cloud,
//! the way (a)): each frame's depth back-projected, moved into the track frame, averaged per voxel,
//! then isolated voxels removed.
//!
//! Poses: a frame's camera sits `odometry.x_m` along the track with its axes the track's (docs/design.md
//! §4: the robot runs along the row on rails, the camera facing the row). The sideways offset and the
//! heading are not applied: on rails they are noise, and no recording format truss reads says how the
//! camera is mounted relative to them.

use std::collections::HashMap;

use truss_core::{BBox, Frame, Intrinsics};

use crate::GrowError;
use crate::grid::Grid;

/// The least depth band around a fruit box's median depth that labels pixels, metres: a small or far box
/// still takes in the front of its fruit (depth noise is a few millimetres).
const MIN_DEPTH_BAND_M: f64 = 0.01;

/// The root of label `a` (path halving).
fn find(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        let up = parent[parent[a as usize] as usize];
        parent[a as usize] = up;
        a = up;
    }
    a
}

/// Joins the sets of labels `a` and `b` (the lower root wins, so roots are stable).
fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    let (lo, hi) = (ra.min(rb), ra.max(rb));
    parent[hi as usize] = lo;
}

/// Settings of the fusion, each with the reason for its default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuseSettings {
    /// Depths at or beyond this are left out, metres: seed 000's 70 cm gate keeps the target ridge and
    /// drops the far ridge and the greenhouse behind it.
    pub max_depth_m: f64,
    /// Voxel edge, metres: 2 mm is about a D405-class camera's depth noise at 0.5 m, so a voxel holds one
    /// surface sample, and a 40 mm fruit keeps about a thousand voxels of its visible half.
    pub voxel_m: f64,
    /// Radius of the outlier test, metres: three voxels ([`FuseSettings::with_voxel_m`] keeps it so).
    pub outlier_radius_m: f64,
    /// A voxel with fewer other voxels than this within the radius is an outlier (a flying pixel at a depth
    /// edge, a speck of noise): a patch of surface has about 20 within three voxels, an edge half that.
    pub min_neighbours: usize,
    /// Share of a fruit box's half-width and half-height whose inner ellipse labels pixels with the box's
    /// fruit: 0.6 keeps the label off the box's corners (background, a neighbour's edge) and off the
    /// contact of two touching fruit of a truss, whose boxes overlap there.
    pub inner_share: f64,
}

/// The outlier test's radius in voxel edges: three reach the next voxels of the same surface in any
/// direction.
const OUTLIER_RADIUS_VOXELS: f64 = 3.0;

impl Default for FuseSettings {
    fn default() -> Self {
        Self {
            max_depth_m: 0.7,
            voxel_m: 0.002,
            outlier_radius_m: OUTLIER_RADIUS_VOXELS * 0.002,
            min_neighbours: 4,
            inner_share: 0.6,
        }
    }
}

impl FuseSettings {
    /// These settings with another voxel edge, the outlier radius following it (three voxels).
    #[must_use]
    pub fn with_voxel_m(self, voxel_m: f64) -> Self {
        Self {
            voxel_m,
            outlier_radius_m: OUTLIER_RADIUS_VOXELS * voxel_m,
            ..self
        }
    }
}

/// One voxel's running sums.
#[derive(Debug, Clone, Copy)]
struct Voxel {
    sum: [f64; 3],
    rgb: [u64; 3],
    n: u64,
    /// The first pixel that fell in it: frame, u, v.
    first: (u64, u32, u32),
    /// The fruit label of its first labelled sample (0: none).
    label: u32,
}

/// The fused cloud: one point per kept voxel.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FusedCloud {
    /// Mean position of the voxel's samples, track frame, metres.
    pub points: Vec<[f64; 3]>,
    /// Mean colour of its samples.
    pub colours: Vec<[u8; 3]>,
    /// Samples averaged into each point.
    pub samples: Vec<u64>,
    /// The first pixel behind each point (frame, u, v): the pixel → point map that lifts a detector's
    /// boxes or masks onto the cloud.
    pub pixels: Vec<(u64, u32, u32)>,
    /// Frames fused.
    pub frames: u64,
    /// Pixels back-projected.
    pub samples_total: u64,
    /// Voxels removed as outliers.
    pub outliers: usize,
    /// The fruit each point belongs to, when frames were added with their fruit boxes
    /// ([`Fusion::add_labelled`]): boxes of different frames whose pixels fall in one voxel are one fruit;
    /// `-1` for a point no box labelled. Empty when no boxes were given.
    pub instances: Vec<i64>,
}

impl FusedCloud {
    /// Fruit the boxes labelled (0 without boxes).
    #[must_use]
    pub fn fruit_labelled(&self) -> usize {
        self.instances
            .iter()
            .filter(|&&i| i >= 0)
            .map(|&i| i as usize + 1)
            .max()
            .unwrap_or(0)
    }
}

/// Fuses frames one at a time; memory grows with the voxels, not the frames.
#[derive(Debug, Clone)]
pub struct Fusion {
    k: Intrinsics,
    depth_scale_m: f64,
    s: FuseSettings,
    voxels: HashMap<[i64; 3], Voxel>,
    frames: u64,
    samples: u64,
    /// Union–find parents of the fruit labels (index 0 unused: no label).
    parent: Vec<u32>,
}

impl Fusion {
    /// A fusion of frames from a camera with intrinsics `k` and `depth_scale_m` metres per depth unit.
    ///
    /// # Errors
    /// A voxel, radius or depth limit that is not a positive finite number.
    pub fn new(k: Intrinsics, depth_scale_m: f64, s: FuseSettings) -> Result<Self, GrowError> {
        if !(s.inner_share > 0.0 && s.inner_share <= 1.0) {
            return Err(GrowError::BadSetting {
                what: "inner_share",
                value: s.inner_share,
                why: "a share in (0, 1] is needed",
            });
        }
        for (what, v) in [
            ("max_depth_m", s.max_depth_m),
            ("voxel_m", s.voxel_m),
            ("outlier_radius_m", s.outlier_radius_m),
            ("depth_scale_m", depth_scale_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(GrowError::BadSetting {
                    what,
                    value: v,
                    why: "a positive number is needed",
                });
            }
        }
        Ok(Self {
            k,
            depth_scale_m,
            s,
            voxels: HashMap::new(),
            frames: 0,
            samples: 0,
            parent: Vec::new(),
        })
    }

    /// Adds one frame.
    ///
    /// # Errors
    /// A frame without depth or odometry, or whose images are not the camera's size.
    pub fn add(&mut self, frame: &Frame) -> Result<(), GrowError> {
        self.add_labelled(frame, &[])
    }

    /// Adds one frame with its fruit boxes (a detector's): the pixels of each box's inner ellipse
    /// ([`FuseSettings::inner_share`]) whose depth lies within the fruit's size of the box's median depth
    /// carry the box's label into their voxels; a pixel two boxes claim carries none.
    ///
    /// # Errors
    /// As [`Fusion::add`].
    pub fn add_labelled(&mut self, frame: &Frame, fruit: &[BBox]) -> Result<(), GrowError> {
        let index = frame.index;
        let depth = frame.depth.as_ref().ok_or(GrowError::FrameLacks {
            frame: index,
            what: "depth",
        })?;
        let odometry = frame.odometry.ok_or(GrowError::FrameLacks {
            frame: index,
            what: "odometry (the pose along the track)",
        })?;
        let (w, h) = (self.k.width, self.k.height);
        if (depth.width(), depth.height()) != (w, h) || (frame.rgb.width(), frame.rgb.height()) != (w, h) {
            return Err(GrowError::FrameLacks {
                frame: index,
                what: "images of the camera's size",
            });
        }
        let raw = depth.as_raw();
        let rgb = frame.rgb.as_slice();
        let labels = self.label_pixels(raw, fruit);
        let inv = 1.0 / self.s.voxel_m;
        for v in 0..h {
            for u in 0..w {
                let i = (v * w + u) as usize;
                // 1. The pixel's depth, within the gate.
                let z = f64::from(raw[i]) * self.depth_scale_m;
                if raw[i] == 0 || z >= self.s.max_depth_m {
                    continue;
                }
                // 2. Back-projected, then moved along the track.
                let mut p = self.k.deproject(f64::from(u), f64::from(v), z);
                p[0] += odometry.x_m;
                // 3. Into its voxel's sums; two fruit labels meeting in a voxel are one fruit.
                let key = p.map(|c| (c * inv).floor() as i64);
                let vox = self.voxels.entry(key).or_insert(Voxel {
                    sum: [0.0; 3],
                    rgb: [0; 3],
                    n: 0,
                    first: (index, u, v),
                    label: 0,
                });
                for c in 0..3 {
                    vox.sum[c] += p[c];
                    vox.rgb[c] += u64::from(rgb[3 * i + c]);
                }
                vox.n += 1;
                let label = labels.get(i).copied().unwrap_or(0);
                if label != 0 {
                    if vox.label == 0 {
                        vox.label = label;
                    } else if vox.label != label {
                        let (a, b) = (vox.label, label);
                        union(&mut self.parent, a, b);
                    }
                }
                self.samples += 1;
            }
        }
        self.frames += 1;
        Ok(())
    }

    /// Each pixel's fruit label for this frame's boxes (0: none; empty without boxes); new labels are
    /// appended to the union–find.
    fn label_pixels(&mut self, raw: &[u16], fruit: &[BBox]) -> Vec<u32> {
        const CLAIMED_TWICE: u32 = u32::MAX;
        if fruit.is_empty() {
            return Vec::new();
        }
        if self.parent.is_empty() {
            self.parent.push(0);
        }
        let (w, h) = (self.k.width as usize, self.k.height as usize);
        let mut labels = vec![0u32; w * h];
        for b in fruit {
            let label = self.parent.len() as u32;
            self.parent.push(label);
            let (cx, cy) = b.center();
            let (ax, ay) = (
                f64::from(b.width()) / 2.0 * self.s.inner_share,
                f64::from(b.height()) / 2.0 * self.s.inner_share,
            );
            if ax < 0.5 || ay < 0.5 {
                continue;
            }
            let (cx, cy) = (f64::from(cx), f64::from(cy));
            let inside = |u: usize, v: usize| {
                let (du, dv) = ((u as f64 - cx) / ax, (v as f64 - cy) / ay);
                du * du + dv * dv <= 1.0
            };
            let us = (cx - ax).floor().max(0.0) as usize..=((cx + ax).ceil() as usize).min(w - 1);
            let vs = (cy - ay).floor().max(0.0) as usize..=((cy + ay).ceil() as usize).min(h - 1);
            // The box's median depth over its inner ellipse, and the fruit's radius there.
            let mut depths: Vec<u16> = vs
                .clone()
                .flat_map(|v| us.clone().map(move |u| (u, v)))
                .filter(|&(u, v)| inside(u, v))
                .map(|(u, v)| raw[v * w + u])
                .filter(|&d| d > 0)
                .collect();
            if depths.is_empty() {
                continue;
            }
            let mid = depths.len() / 2;
            let median = f64::from(*depths.select_nth_unstable(mid).1) * self.depth_scale_m;
            let radius_m = f64::from(b.width().min(b.height())) / 2.0 * median / self.k.fx;
            let band = radius_m.max(MIN_DEPTH_BAND_M);
            for v in vs.clone() {
                for u in us.clone() {
                    let d = f64::from(raw[v * w + u]) * self.depth_scale_m;
                    if raw[v * w + u] == 0 || !inside(u, v) || (d - median).abs() > band {
                        continue;
                    }
                    let slot = &mut labels[v * w + u];
                    *slot = if *slot == 0 { label } else { CLAIMED_TWICE };
                }
            }
        }
        for l in &mut labels {
            if *l == CLAIMED_TWICE {
                *l = 0;
            }
        }
        labels
    }

    /// The cloud: each voxel's mean point and colour, isolated voxels removed, in voxel order (sorted
    /// keys, so the same frames always give the same file).
    ///
    /// # Errors
    /// The outlier grid cannot be built (a cloud too large for its cell keys).
    pub fn finish(self) -> Result<FusedCloud, GrowError> {
        // 4. Voxel means, in key order.
        let mut voxels: Vec<([i64; 3], Voxel)> = self.voxels.into_iter().collect();
        voxels.sort_unstable_by_key(|(k, _)| *k);
        let means: Vec<[f64; 3]> = voxels
            .iter()
            .map(|(_, v)| v.sum.map(|s| s / v.n as f64))
            .collect();
        // 5. Radius outlier removal: keep voxels with enough others near them.
        let keep: Vec<bool> = if means.is_empty() {
            Vec::new()
        } else {
            let grid = Grid::new(&means, self.s.outlier_radius_m)?;
            (0..means.len())
                .map(|i| grid.count_within(i, self.s.min_neighbours + 1) > self.s.min_neighbours)
                .collect()
        };
        let mut out = FusedCloud {
            frames: self.frames,
            samples_total: self.samples,
            ..FusedCloud::default()
        };
        let labelled = !self.parent.is_empty();
        let mut parent = self.parent;
        let mut compact: HashMap<u32, i64> = HashMap::new();
        for ((_, v), (p, keep)) in voxels.iter().zip(means.iter().zip(keep)) {
            if !keep {
                out.outliers += 1;
                continue;
            }
            if labelled {
                // 6. The voxel's fruit, numbered 0, 1, ... in voxel order.
                let instance = if v.label == 0 {
                    -1
                } else {
                    let root = find(&mut parent, v.label);
                    let next = compact.len() as i64;
                    *compact.entry(root).or_insert(next)
                };
                out.instances.push(instance);
            }
            out.points.push(*p);
            out.colours.push(
                v.rgb
                    .map(|c| (c as f64 / v.n as f64).round().clamp(0.0, 255.0) as u8),
            );
            out.samples.push(v.n);
            out.pixels.push(v.first);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use truss_core::{DepthImage, Odometry, RgbImage};

    const W: u32 = 80;
    const H: u32 = 60;

    /// 1 mm pixels on a plane at 0.5 m, finer than the 2 mm voxels, as a 640-pixel-wide camera's are.
    fn k() -> Intrinsics {
        Intrinsics::centered(W, H, 500.0, 500.0)
    }

    /// A frame at `x_m` along the track seeing the plane z = `z_m` (depth in mm), one colour.
    fn plane_frame(index: u64, x_m: f64, z_m: f64) -> Frame {
        let n = (W * H) as usize;
        let depth = vec![(z_m * 1000.0).round() as u16; n];
        Frame {
            index,
            timestamp_s: index as f64,
            rgb: RgbImage::new(W, H, [200, 30, 20].repeat(n)).unwrap(),
            depth: Some(DepthImage::new(W, H, depth, 0.001).unwrap()),
            odometry: Some(Odometry {
                x_m,
                y_m: 0.0,
                yaw_rad: 0.0,
            }),
        }
    }

    #[test]
    fn two_views_of_one_plane_fuse_onto_it_in_the_track_frame() {
        let s = FuseSettings::default();
        let mut f = Fusion::new(k(), 0.001, s).unwrap();
        f.add(&plane_frame(0, 0.0, 0.5)).unwrap();
        let one = f.clone().finish().unwrap();
        f.add(&plane_frame(1, 0.02, 0.5)).unwrap();
        let c = f.finish().unwrap();
        assert_eq!(c.frames, 2);
        assert_eq!(c.samples_total, 2 * u64::from(W * H));
        // Every point on the plane, coloured as the frames.
        assert!(c.points.iter().all(|p| (p[2] - 0.5).abs() < 1e-9));
        assert!(c.colours.iter().all(|&rgb| rgb == [200, 30, 20]));
        // The plane seen from x = 0 spans x in [-0.0395, 0.0395] m (u from 0 to 79, cx 39.5, f 500, z 0.5);
        // the second view adds 2 cm to the right.
        let max_x = |c: &FusedCloud| c.points.iter().map(|p| p[0]).fold(f64::MIN, f64::max);
        let min_x = c.points.iter().map(|p| p[0]).fold(f64::MAX, f64::min);
        assert!((min_x - (-0.0395)).abs() < s.voxel_m, "{min_x}");
        assert!((max_x(&c) - max_x(&one) - 0.02).abs() < s.voxel_m);
        // The overlap lands in the same voxels: fewer voxels than the two views apart.
        assert!(
            c.points.len() < 2 * one.points.len() * 3 / 4,
            "{} vs {}",
            c.points.len(),
            one.points.len()
        );
        assert_eq!(c.outliers, 0);
        assert_eq!(c.samples.iter().sum::<u64>(), c.samples_total);
    }

    #[test]
    fn a_flying_pixel_is_an_outlier_and_far_depth_is_gated() {
        let mut frame = plane_frame(0, 0.0, 0.5);
        let depth = frame.depth.as_mut().unwrap();
        let mut data = depth.as_raw().to_vec();
        data[(30 * W + 40) as usize] = 300; // 20 cm in front of the plane, alone
        for d in &mut data[..W as usize] {
            *d = 900; // the top row beyond the 70 cm gate
        }
        frame.depth = Some(DepthImage::new(W, H, data, 0.001).unwrap());
        let mut f = Fusion::new(k(), 0.001, FuseSettings::default()).unwrap();
        f.add(&frame).unwrap();
        let c = f.finish().unwrap();
        assert_eq!(c.outliers, 1);
        assert!(c.points.iter().all(|p| (p[2] - 0.5).abs() < 1e-9));
        assert_eq!(c.samples_total, u64::from(W * H - W));
        // The pixel map names the pixel behind the first point: the plane's top-left pixel below the gate.
        let first = c.pixels.iter().min_by_key(|p| (p.2, p.1)).unwrap();
        assert_eq!(*first, (0, 0, 1));
    }

    #[test]
    fn fruit_boxes_of_two_frames_label_one_fruit_and_shared_pixels_none() {
        // Two boxes side by side on the plane in frame 0 (centres u 20 and 55: x -0.0195 and 0.0155 m at
        // f 500, z 0.5); frame 1, 2 cm further on, sees the right one again 20 px to the left.
        let b = |x1: f32| BBox::new(x1, 10.0, x1 + 20.0, 30.0);
        let mut f = Fusion::new(k(), 0.001, FuseSettings::default()).unwrap();
        f.add_labelled(&plane_frame(0, 0.0, 0.5), &[b(45.0), b(10.0)])
            .unwrap();
        f.add_labelled(&plane_frame(1, 0.02, 0.5), &[b(25.0)]).unwrap();
        let c = f.finish().unwrap();
        assert_eq!(c.instances.len(), c.points.len());
        let ids: std::collections::BTreeSet<i64> = c.instances.iter().copied().collect();
        assert_eq!(
            ids,
            [-1, 0, 1].into(),
            "three boxes, two fruit, the rest unlabelled"
        );
        // Every labelled point lies within its box's inner ellipse on the plane: x within 0.6 of the
        // half-width (10 px, 1 cm) of its box's centre.
        for (p, &i) in c.points.iter().zip(&c.instances) {
            if i >= 0 {
                let near = [-0.0195, 0.0155]
                    .iter()
                    .any(|&x0| (p[0] - x0).abs() <= 0.6 * 0.01 + 0.001);
                assert!(near, "labelled point at x {}", p[0]);
            }
        }
        // Two boxes that overlap: the pixels both claim carry no label.
        let mut f = Fusion::new(k(), 0.001, FuseSettings::default()).unwrap();
        f.add_labelled(&plane_frame(0, 0.0, 0.5), &[b(20.0), b(24.0)])
            .unwrap();
        let c = f.finish().unwrap();
        let labelled = c.instances.iter().filter(|&&i| i >= 0).count();
        let mut one = Fusion::new(k(), 0.001, FuseSettings::default()).unwrap();
        one.add_labelled(&plane_frame(0, 0.0, 0.5), &[b(20.0)]).unwrap();
        let alone = one
            .finish()
            .unwrap()
            .instances
            .iter()
            .filter(|&&i| i >= 0)
            .count();
        assert!(labelled < 2 * alone && labelled > 0, "{labelled} vs {alone}");
    }

    #[test]
    fn frames_without_a_pose_and_bad_settings_are_refused() {
        let mut frame = plane_frame(3, 0.0, 0.5);
        frame.odometry = None;
        let mut f = Fusion::new(k(), 0.001, FuseSettings::default()).unwrap();
        let e = f.add(&frame).unwrap_err().to_string();
        assert!(e.contains("frame 3") && e.contains("odometry"), "{e}");
        let bad = FuseSettings {
            voxel_m: 0.0,
            ..FuseSettings::default()
        };
        assert!(Fusion::new(k(), 0.001, bad).is_err());
    }
}
