//! The one error type of truss-grow.

/// What a growth computation refuses.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum GrowError {
    /// Too few points or samples for a fit.
    #[error("{what}: {got} points, at least {need} needed")]
    TooFewPoints {
        /// The fit or step.
        what: &'static str,
        /// Points given.
        got: usize,
        /// Points needed.
        need: usize,
    },
    /// A coordinate or value that is not finite.
    #[error("{what}: value {index} is not finite")]
    NotFinite {
        /// The input.
        what: &'static str,
        /// Index of the offending value.
        index: usize,
    },
    /// A setting out of its domain.
    #[error("{what} = {value} is out of range ({why})")]
    BadSetting {
        /// The setting.
        what: &'static str,
        /// Its value.
        value: f64,
        /// The domain.
        why: &'static str,
    },
    /// A fit that did not give a valid shape (e.g. the algebraic quadric is not an ellipsoid).
    #[error("{what}: {why}")]
    Degenerate {
        /// The fit.
        what: &'static str,
        /// Why.
        why: &'static str,
    },
    /// A frame that cannot be fused.
    #[error("frame {frame}: no {what}")]
    FrameLacks {
        /// The frame's index.
        frame: u64,
        /// What it lacks.
        what: &'static str,
    },
    /// A cloud of unknown unit without a reference ball to scale it.
    #[error(
        "no reference sphere found and the cloud's scale is unknown (give a metric cloud or put the ball in view)"
    )]
    NoReference,
}
