//! The five tomato keypoints of seed 001 (§III.A), their order and mirror pairs: one definition for the
//! simulator's ground truth, the picking pipeline, the keypoint metrics and the pose models' labels.

/// Keypoints per tomato (seed 001 §III.A: the four vertices of the fruit outline's axes, the one at the
/// calyx replaced by the two points where the calyx meets the fruit surface).
pub const TOMATO_KEYPOINTS: usize = 5;

/// One of the five tomato keypoints; its discriminant is its index in a keypoint list.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TomatoKeypoint {
    /// P1: where the calyx meets the fruit, on the image's left of the growth axis.
    P1,
    /// P2: where the calyx meets the fruit, on the image's right.
    P2,
    /// The outline's vertex opposite the calyx (the blossom end): the triangle's apex, where the growth
    /// vector q1 starts.
    Bottom,
    /// The other axis's vertex on the image's left.
    Left,
    /// The other axis's vertex on the image's right.
    Right,
}

impl TomatoKeypoint {
    /// Every keypoint in index order.
    pub const ALL: [Self; TOMATO_KEYPOINTS] = [Self::P1, Self::P2, Self::Bottom, Self::Left, Self::Right];

    /// The keypoint's index in a keypoint list.
    #[must_use]
    pub fn index(self) -> usize {
        self as usize
    }

    /// The keypoint's name in files and dataset descriptions.
    #[must_use]
    pub fn name(self) -> &'static str {
        TOMATO_KEYPOINT_NAMES[self.index()]
    }
}

/// The keypoint names in index order ([`TomatoKeypoint`]).
pub const TOMATO_KEYPOINT_NAMES: [&str; TOMATO_KEYPOINTS] = ["p1", "p2", "bottom", "left", "right"];

/// ultralytics' `flip_idx`: each keypoint's mirror under a horizontal flip (left and right swap).
pub const TOMATO_FLIP_IDX: [usize; TOMATO_KEYPOINTS] = [1, 0, 2, 4, 3];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_names_and_mirrors_agree() {
        use TomatoKeypoint::{Bottom, Left, P1, P2, Right};
        let mirror = |k: TomatoKeypoint| TomatoKeypoint::ALL[TOMATO_FLIP_IDX[k.index()]];
        for (k, m) in [(P1, P2), (P2, P1), (Bottom, Bottom), (Left, Right), (Right, Left)] {
            assert_eq!(mirror(k), m);
        }
        for (i, k) in TomatoKeypoint::ALL.into_iter().enumerate() {
            assert_eq!(k.index(), i);
        }
        assert_eq!(
            (P1.name(), Bottom.name(), Right.name()),
            ("p1", "bottom", "right")
        );
    }
}
