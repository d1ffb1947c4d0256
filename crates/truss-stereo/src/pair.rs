//! A stereo pair from rig to located fruit: the rig (the original cameras and the rectification between
//! them), a pair of images rectified for matching, and the fruit located in it.

use truss_core::{BBox, Camera, Detection, Distortion, FruitCentre, Intrinsics, LocatedDetection, RgbImage};

use crate::{
    Disparity, EdgeRefine, GrayImage, Located, PairParams, Rectification, RectifyMap, RefineImages,
    RimFitParams, RimParams, SgmParams, StereoError, locate_fruits, pair_boxes, rectify_stereo,
};

/// The original cameras of a stereo pair and the rectification between them.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoRig {
    /// The left camera.
    pub left: Intrinsics,
    /// The left camera's distortion.
    pub left_distortion: Distortion,
    /// The right camera.
    pub right: Intrinsics,
    /// The right camera's distortion.
    pub right_distortion: Distortion,
    /// The rectification of the pair.
    pub rectification: Rectification,
}

impl StereoRig {
    /// The rig of a camera's stereo block, rectified with [`rectify_stereo`]; `None` for a camera without one.
    ///
    /// # Errors
    /// As [`rectify_stereo`].
    pub fn from_camera(camera: &Camera) -> Result<Option<Self>, StereoError> {
        let Some(st) = camera.stereo else {
            return Ok(None);
        };
        let rectification = rectify_stereo(
            &camera.intrinsics,
            &camera.distortion,
            &st.right,
            &st.right_distortion,
            &st.rotation,
            &st.translation_m,
        )?;
        Ok(Some(Self {
            left: camera.intrinsics,
            left_distortion: camera.distortion,
            right: st.right,
            right_distortion: st.right_distortion,
            rectification,
        }))
    }

    /// The rig of two ROS camera_info files: each camera, its rotation into the rectified frame (`R`) and its
    /// rectified projection (`P`), see [`Rectification::from_projections`].
    ///
    /// # Errors
    /// As [`Rectification::from_projections`].
    pub fn from_projections(
        (left, left_distortion): (Intrinsics, Distortion),
        (right, right_distortion): (Intrinsics, Distortion),
        [r1, r2]: [[[f64; 3]; 3]; 2],
        [p1, p2]: [[[f64; 4]; 3]; 2],
    ) -> Result<Self, StereoError> {
        Ok(Self {
            left,
            left_distortion,
            right,
            right_distortion,
            rectification: Rectification::from_projections(r1, r2, p1, p2)?,
        })
    }

    /// Where a box of the original left (`right = false`) or right image lands in its rectified image: the
    /// bounding box of its rectified corners; `None` when a corner leaves the rectified camera.
    #[must_use]
    pub fn rectify_box(&self, b: BBox, right: bool) -> Option<BBox> {
        let (k, d) = if right {
            (&self.right, &self.right_distortion)
        } else {
            (&self.left, &self.left_distortion)
        };
        let corners = [[b.x1, b.y1], [b.x2, b.y1], [b.x1, b.y2], [b.x2, b.y2]];
        let m: Vec<[f64; 2]> = corners
            .iter()
            .map(|c| {
                self.rectification
                    .rectify_point(k, d, right, [f64::from(c[0]), f64::from(c[1])])
            })
            .collect::<Option<_>>()?;
        let (x1, x2) = m
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p[0]), hi.max(p[0])));
        let (y1, y2) = m
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
        Some(BBox::new(x1 as f32, y1 as f32, x2 as f32, y2 as f32))
    }
}

/// A pair ready for matching: rectified colour and gray images, their geometry, and the rig they were
/// rectified with (none for a pair given rectified).
#[derive(Debug, Clone, PartialEq)]
pub struct RectifiedPair {
    /// Rectified left image.
    pub left_rgb: RgbImage,
    /// Rectified right image.
    pub right_rgb: RgbImage,
    /// Its luma, the matcher's input.
    pub left: GrayImage,
    /// Its luma, the matcher's input.
    pub right: GrayImage,
    /// Rectified left intrinsics (shared by the right camera) and baseline, when known.
    pub geometry: Option<(Intrinsics, f64)>,
    /// The rig the images were rectified with.
    rig: Option<StereoRig>,
}

/// [`StereoError::SizeMismatch`] unless both images have the same size.
fn same_size(left: &RgbImage, right: &RgbImage) -> Result<(u32, u32), StereoError> {
    let (w, h) = (left.width(), left.height());
    if (right.width(), right.height()) != (w, h) {
        return Err(StereoError::size_mismatch(
            (w, h),
            (right.width(), right.height()),
        ));
    }
    Ok((w, h))
}

impl RectifiedPair {
    /// A pair that is rectified already, with its rectified geometry where known.
    ///
    /// # Errors
    /// [`StereoError::SizeMismatch`] for images of different sizes.
    pub fn as_given(
        left_rgb: RgbImage,
        right_rgb: RgbImage,
        geometry: Option<(Intrinsics, f64)>,
    ) -> Result<Self, StereoError> {
        same_size(&left_rgb, &right_rgb)?;
        Ok(Self {
            left: GrayImage::from_rgb(&left_rgb),
            right: GrayImage::from_rgb(&right_rgb),
            left_rgb,
            right_rgb,
            geometry,
            rig: None,
        })
    }

    /// The pair rectified with `rig` (bilinear remap of the colour images and of their luma).
    ///
    /// # Errors
    /// [`StereoError::SizeMismatch`] for images of different sizes, [`StereoError::CameraSize`] when a camera
    /// is calibrated for another image size.
    pub fn rectify(left_rgb: &RgbImage, right_rgb: &RgbImage, rig: StereoRig) -> Result<Self, StereoError> {
        let (w, h) = same_size(left_rgb, right_rgb)?;
        for (k, camera) in [(&rig.left, "left"), (&rig.right, "right")] {
            if (k.width, k.height) != (w, h) {
                return Err(StereoError::CameraSize {
                    camera,
                    width: k.width,
                    height: k.height,
                    image_width: w,
                    image_height: h,
                });
            }
        }
        let rect = &rig.rectification;
        let ml = RectifyMap::new(&rig.left, &rig.left_distortion, &rect.r1, &rect.p1);
        let mr = RectifyMap::new(&rig.right, &rig.right_distortion, &rect.r2, &rect.p2);
        Ok(Self {
            left: ml.remap(&GrayImage::from_rgb(left_rgb))?,
            right: mr.remap(&GrayImage::from_rgb(right_rgb))?,
            left_rgb: RgbImage::new(w, h, ml.remap_interleaved(left_rgb.as_bytes(), 3))?,
            right_rgb: RgbImage::new(w, h, mr.remap_interleaved(right_rgb.as_bytes(), 3))?,
            geometry: Some((rect.left_intrinsics(w, h), rect.baseline())),
            rig: Some(rig),
        })
    }

    /// Detections of the original left (`right = false`) or right image moved into the rectified one; those
    /// that leave the rectified camera are dropped.
    #[must_use]
    pub fn rectify_detections(&self, detections: Vec<Detection>, right: bool) -> Vec<Detection> {
        detections
            .into_iter()
            .filter_map(|d| {
                let bbox = match &self.rig {
                    Some(rig) => rig.rectify_box(d.bbox, right)?,
                    None => d.bbox,
                };
                Some(Detection { bbox, ..d })
            })
            .collect()
    }

    /// The fruit of the left boxes: 1. pair them with the right boxes ([`pair_boxes`], within the matcher's
    /// range); 2. locate each ([`locate_fruits`], refined on the rectified images with the default
    /// settings). Returns the pairs (index of the right partner) and the fruit, one per left box.
    #[must_use]
    pub fn locate(
        &self,
        (k, baseline_m): (&Intrinsics, f64),
        disparity: &Disparity,
        params: &SgmParams,
        (left, right): (&[BBox], &[BBox]),
    ) -> (Vec<Option<usize>>, Vec<Option<Located>>) {
        let pair_params = PairParams::for_range(params.min_disparity, params.num_disparities);
        let pairs = pair_boxes(left, right, Some(disparity), &pair_params);
        let images = RefineImages {
            left: &self.left_rgb,
            right: &self.right_rgb,
            rim: RimParams::default(),
            edges: EdgeRefine::default(),
            fit: RimFitParams::default(),
        };
        let located = locate_fruits(
            k,
            baseline_m,
            (left, right),
            &pairs,
            Some(disparity),
            Some(images),
        );
        (pairs, located)
    }

    /// [`RectifiedPair::locate`] for detections of `frame`: the rows of `detections_3d.csv`, one per left
    /// detection, with its fruit where it was located.
    #[must_use]
    pub fn locate_detections(
        &self,
        geometry: (&Intrinsics, f64),
        disparity: &Disparity,
        params: &SgmParams,
        frame: u64,
        (left, right): (&[Detection], &[Detection]),
    ) -> Vec<LocatedDetection> {
        let lb: Vec<BBox> = left.iter().map(|d| d.bbox).collect();
        let rb: Vec<BBox> = right.iter().map(|d| d.bbox).collect();
        let (_, located) = self.locate(geometry, disparity, params, (&lb, &rb));
        left.iter()
            .zip(located)
            .map(|(d, l)| LocatedDetection {
                frame,
                detection: *d,
                fruit: l.map(|l| FruitCentre {
                    right: l.right.map(|j| rb[j]),
                    disparity_px: l.disparity_px,
                    centre_m: l.sphere.centre_m,
                    diameter_m: 2.0 * l.sphere.radius_m,
                    method: l.method.name(),
                }),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use truss_core::Class;

    use super::*;

    #[test]
    fn pairs_check_their_sizes() {
        let (a, b) = (RgbImage::black(8, 6), RgbImage::black(8, 5));
        assert!(matches!(
            RectifiedPair::as_given(a.clone(), b, None),
            Err(StereoError::SizeMismatch { right_height: 5, .. })
        ));
        let k = Intrinsics::centered(16, 12, 20.0, 20.0);
        let mut camera = Camera::pinhole(k);
        assert_eq!(StereoRig::from_camera(&camera), Ok(None));
        camera.stereo = Some(truss_core::Stereo {
            baseline_m: 0.06,
            right: k,
            right_distortion: Distortion::default(),
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation_m: [-0.06, 0.0, 0.0],
        });
        let rig = StereoRig::from_camera(&camera).ok().flatten();
        assert!(rig.is_some());
        if let Some(rig) = rig {
            assert!(matches!(
                RectifiedPair::rectify(&a, &a, rig),
                Err(StereoError::CameraSize {
                    camera: "left",
                    width: 16,
                    image_width: 8,
                    ..
                })
            ));
        }
    }

    #[test]
    fn a_pair_given_rectified_keeps_its_boxes() {
        let img = RgbImage::black(8, 6);
        let pair = RectifiedPair::as_given(img.clone(), img, None);
        assert!(pair.is_ok());
        let Ok(pair) = pair else { return };
        let d = Detection {
            class: Class::FruitMature,
            score: 0.5,
            bbox: BBox::new(1.0, 2.0, 3.0, 4.0),
        };
        assert_eq!(pair.rectify_detections(vec![d], true), vec![d]);
        assert_eq!(pair.left, GrayImage::black(8, 6));
    }
}
