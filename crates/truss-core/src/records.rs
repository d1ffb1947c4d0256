//! What a count leaves behind, one row per counted truss and per counted fruit: the rows of a count's
//! `tuples.csv` and `fruits.csv`, shared by the counter that makes them, the files that hold them, the
//! evaluation that scores them and the viewers that draw them.

/// One counted truss: seed 000's retained tuple (eq. 1) with the truss's final fruit counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TupleRow {
    /// 0-based frame whose tuple was retained.
    pub frame: u64,
    /// The truss's track id.
    pub id: u64,
    /// Box centre x, pixels.
    pub x_px: f64,
    /// Box centre y, pixels.
    pub y_px: f64,
    /// Box centre x in the camera frame, metres (eq. 2).
    pub x_m: f64,
    /// Box centre y in the camera frame, metres (eq. 2).
    pub y_m: f64,
    /// Box width, pixels.
    pub w_px: f64,
    /// Box height, pixels.
    pub h_px: f64,
    /// Box width at the truss's depth, metres.
    pub w_m: f64,
    /// Box height at the truss's depth, metres.
    pub h_m: f64,
    /// Counted mature fruit.
    pub mature: u32,
    /// Counted immature fruit.
    pub immature: u32,
    /// Mean depth of its fruit, metres (D).
    pub depth_m: f64,
    /// Robot position along the track at the retained frame, metres (S; odometry, corrected when enabled).
    pub odometry_m: f64,
}

/// A counted fruit: where it is and how ripe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FruitRecord {
    /// The truss it was counted for.
    pub truss_id: u64,
    /// Along the travel, metres from the run's start (odometry plus camera x): the track frame.
    pub x_m: f64,
    /// Down from the camera's height, metres.
    pub y_m: f64,
    /// Away from the camera path, metres: the depth of its visible surface.
    pub z_m: f64,
    /// Counted as mature (majority of its views).
    pub mature: bool,
    /// Frames it was seen in.
    pub views: u32,
}
