//! Calibration from chessboard views: the corners of each camera's views, collected image by image, the
//! calibration of one camera or of a pair from them, and the camera and summary a calibration gives.

use truss_core::{Camera, Stereo};

use crate::{
    BoardSize, CalibParams, CameraCalibration, CornerParams, GrayImage, StereoCalibration, StereoError,
    calibrate_camera, calibrate_stereo, find_chessboard,
};

/// The chessboard corners of one camera's views, added image by image (all of one size); a view where the
/// board is not found stays as a gap, so the views of two cameras stay paired.
#[derive(Debug, Clone)]
pub struct BoardViews {
    board: BoardSize,
    params: CornerParams,
    /// The first image's size.
    size: Option<(u32, u32)>,
    /// Each view's corners, `None` where the board was not found.
    corners: Vec<Option<Vec<[f64; 2]>>>,
}

impl BoardViews {
    /// No views yet, of `board`, found with `params`.
    #[must_use]
    pub fn new(board: BoardSize, params: CornerParams) -> Self {
        Self {
            board,
            params,
            size: None,
            corners: Vec::new(),
        }
    }

    /// Finds the board in the next view ([`find_chessboard`]); returns why it was not found, in which case
    /// the view is kept as a gap.
    ///
    /// # Errors
    /// [`StereoError::SizeMismatch`] for an image of another size than the first (it is not added).
    pub fn add(&mut self, img: &GrayImage) -> Result<Option<StereoError>, StereoError> {
        let s = (img.width(), img.height());
        let first = *self.size.get_or_insert(s);
        if first != s {
            return Err(StereoError::size_mismatch(first, s));
        }
        let (corners, skipped) = match find_chessboard(img, self.board, &self.params) {
            Ok(c) => (Some(c), None),
            Err(e) => (None, Some(e)),
        };
        self.corners.push(corners);
        Ok(skipped)
    }

    /// The views' image size (`0 x 0` before the first view).
    #[must_use]
    pub fn size(&self) -> (u32, u32) {
        self.size.unwrap_or((0, 0))
    }

    /// The corners of the views where the board was found.
    #[must_use]
    pub fn found(&self) -> Vec<Vec<[f64; 2]>> {
        self.corners.iter().flatten().cloned().collect()
    }

    /// Calibrates the camera from the views where the board was found (`object`: the board's corners).
    ///
    /// # Errors
    /// As [`calibrate_camera`].
    pub fn calibrate(
        &self,
        object: &[[f64; 3]],
        params: &CalibParams,
    ) -> Result<CameraCalibration, StereoError> {
        let (w, h) = self.size();
        calibrate_camera(object, &self.found(), w, h, params)
    }
}

/// A calibrated stereo pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PairCalibration {
    /// The left camera.
    pub left: CameraCalibration,
    /// The right camera.
    pub right: CameraCalibration,
    /// The right camera's pose relative to the left one.
    pub stereo: StereoCalibration,
    /// The pairs of views both cameras saw the board in, from which all three were calibrated.
    pub views: usize,
}

/// Calibrates a stereo pair from the views where both cameras saw the board: 1. each camera on its own,
/// 2. the pair ([`calibrate_stereo`]).
///
/// # Errors
/// [`StereoError::SizeMismatch`] when the cameras' images differ in size, [`StereoError::Calibrating`]
/// naming the camera whose calibration failed.
pub fn calibrate_pair(
    left: &BoardViews,
    right: &BoardViews,
    object: &[[f64; 3]],
    params: &CalibParams,
) -> Result<PairCalibration, StereoError> {
    let (size, right_size) = (left.size(), right.size());
    if right_size != size {
        return Err(StereoError::size_mismatch(size, right_size));
    }
    let (lv, rv): (Vec<_>, Vec<_>) = left
        .corners
        .iter()
        .zip(&right.corners)
        .filter_map(|(l, r)| Some((l.clone()?, r.clone()?)))
        .unzip();
    let calibrating = |what: &'static str| {
        move |e: StereoError| StereoError::Calibrating {
            what,
            source: Box::new(e),
        }
    };
    // 1. Each camera.
    let cl = calibrate_camera(object, &lv, size.0, size.1, params).map_err(calibrating("left camera"))?;
    let cr = calibrate_camera(object, &rv, size.0, size.1, params).map_err(calibrating("right camera"))?;
    // 2. The pair.
    let stereo = calibrate_stereo(object, &lv, &rv, &cl, &cr, params).map_err(calibrating("stereo pair"))?;
    Ok(PairCalibration {
        left: cl,
        right: cr,
        stereo,
        views: lv.len(),
    })
}

impl CameraCalibration {
    /// The calibrated camera, without a stereo block.
    #[must_use]
    pub fn camera(&self) -> Camera {
        let mut camera = Camera::pinhole(self.intrinsics);
        camera.distortion = self.distortion;
        camera
    }

    /// `{"views": N, "rms_px": …, "fx": …, "fy": …, "cx": …, "cy": …}` with six decimals, as
    /// `truss calib --json` prints a camera calibrated from `views` views.
    #[must_use]
    pub fn summary_json(&self, views: usize) -> String {
        let k = self.intrinsics;
        format!(
            "{{\"views\": {views}, \"rms_px\": {:.6}, \"fx\": {:.6}, \"fy\": {:.6}, \"cx\": {:.6}, \"cy\": {:.6}}}",
            self.rms_px, k.fx, k.fy, k.cx, k.cy
        )
    }
}

impl StereoCalibration {
    /// The baseline: the length of the translation, in the board's unit.
    #[must_use]
    pub fn baseline(&self) -> f64 {
        let t = self.translation;
        (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt()
    }

    /// The left camera with the stereo block of this calibration of the `left` and `right` cameras.
    #[must_use]
    pub fn camera(&self, left: &CameraCalibration, right: &CameraCalibration) -> Camera {
        let mut camera = left.camera();
        camera.stereo = Some(Stereo {
            baseline_m: self.baseline(),
            right: right.intrinsics,
            right_distortion: right.distortion,
            rotation: self.rotation,
            translation_m: self.translation,
        });
        camera
    }

    /// `{"views": N, "left": {…}, "right": {…}, "stereo_rms_px": …, "baseline_m": …}` (the cameras as
    /// [`CameraCalibration::summary_json`]), as `truss calib --json` prints a pair calibrated from `views`
    /// pairs of views.
    #[must_use]
    pub fn summary_json(&self, left: &CameraCalibration, right: &CameraCalibration, views: usize) -> String {
        format!(
            "{{\"views\": {views}, \"left\": {}, \"right\": {}, \"stereo_rms_px\": {:.6}, \"baseline_m\": {:.6}}}",
            left.summary_json(views),
            right.summary_json(views),
            self.rms_px,
            self.baseline()
        )
    }
}

impl PairCalibration {
    /// The left camera with the pair's stereo block.
    #[must_use]
    pub fn camera(&self) -> Camera {
        self.stereo.camera(&self.left, &self.right)
    }

    /// As [`StereoCalibration::summary_json`].
    #[must_use]
    pub fn summary_json(&self) -> String {
        self.stereo.summary_json(&self.left, &self.right, self.views)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_keep_gaps_and_refuse_other_sizes() {
        let board = BoardSize { cols: 9, rows: 6 };
        let mut views = BoardViews::new(board, CornerParams::default());
        let blank = GrayImage::black(64, 48);
        // No board: kept as a gap, with the reason.
        assert!(matches!(
            views.add(&blank),
            Ok(Some(StereoError::BoardNotFound { .. }))
        ));
        assert_eq!(
            (views.size(), views.corners.len(), views.found().len()),
            ((64, 48), 1, 0)
        );
        assert!(matches!(
            views.add(&GrayImage::black(32, 48)),
            Err(StereoError::SizeMismatch { right_width: 32, .. })
        ));
        assert_eq!(views.corners.len(), 1, "a refused view is not added");
        let mut other = BoardViews::new(board, CornerParams::default());
        assert!(matches!(other.add(&GrayImage::black(32, 24)), Ok(Some(_))));
        let object = board.object_points(0.025);
        assert!(matches!(
            calibrate_pair(&views, &other, &object, &CalibParams::default()),
            Err(StereoError::SizeMismatch { .. })
        ));
        // Same sizes, no board anywhere: the left camera's calibration fails, and says so.
        let err = calibrate_pair(&views, &views, &object, &CalibParams::default());
        assert!(
            matches!(
                &err,
                Err(StereoError::Calibrating {
                    what: "left camera",
                    ..
                })
            ),
            "{err:?}"
        );
    }
}
