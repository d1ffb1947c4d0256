//! What a stereo pair leaves behind, one row per point, asked-for box and located fruit: the rows of
//! `points.csv` / `points.ply`, `boxes.csv` and `detections_3d.csv`, shared by the stereo crate that
//! computes them and the files that hold them.

use crate::{BBox, Detection};

/// One valid pixel of a disparity map in 3D, in the rectified left camera's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CloudPoint {
    /// Pixel column in the rectified left image.
    pub u: u32,
    /// Pixel row in the rectified left image.
    pub v: u32,
    /// The matcher's disparity there, pixels.
    pub disparity_px: f32,
    /// The point, metres.
    pub position_m: [f64; 3],
    /// The rectified left image's colour there.
    pub rgb: [u8; 3],
}

/// A box whose 3D centre was asked for, in rectified left pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxCentre {
    /// `x1, y1, x2, y2` as given.
    pub corners: [f32; 4],
    /// The centre of its disparities in the rectified left camera's frame, metres; `None` where it has no
    /// valid disparity.
    pub centre_m: Option<[f64; 3]>,
}

/// A fruit detection of the left view and where it was located.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocatedDetection {
    /// The frame of the detection.
    pub frame: u64,
    /// The detection, its box in rectified left pixels.
    pub detection: Detection,
    /// Where the fruit is; `None` when it could not be located.
    pub fruit: Option<FruitCentre>,
}

/// A located fruit in the rectified left camera's frame: its centre and size (the sphere or, for rim-fitted
/// fruit, the ellipsoid truss-stereo fitted; the diameter is then the larger across the line of sight).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FruitCentre {
    /// Its partner box in the right view (rectified pixels), when paired.
    pub right: Option<BBox>,
    /// The pair's box-centre disparity, or the matcher's, pixels.
    pub disparity_px: f32,
    /// Centre, metres.
    pub centre_m: [f64; 3],
    /// Diameter, metres.
    pub diameter_m: f64,
    /// How it was located (e.g. `rim_fit`, `disparity`).
    pub method: &'static str,
}
