//! The five tomato keypoints of seed 001 (§III.A), their order and mirror pairs: one definition for the
//! simulator's ground truth, the picking pipeline, the keypoint metrics and the pose models' labels.

/// Keypoints per tomato (seed 001 §III.A: the four vertices of the fruit outline's axes, the one at the
/// calyx replaced by the two points where the calyx meets the fruit surface).
pub const TOMATO_KEYPOINTS: usize = 5;

/// One of the five tomato keypoints; its discriminant is its index in a keypoint list.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TomatoKeypoint {
    /// P1: where the calyx meets the fruit, on the image's left of the growth axis.
    CalyxLeft,
    /// P2: where the calyx meets the fruit, on the image's right.
    CalyxRight,
    /// The outline's vertex opposite the calyx (the blossom end): the triangle's apex, where the growth
    /// vector q1 starts.
    Bottom,
    /// The other axis's vertex on the image's left.
    SideLeft,
    /// The other axis's vertex on the image's right.
    SideRight,
}

impl TomatoKeypoint {
    /// Every keypoint in index order.
    pub const ALL: [Self; TOMATO_KEYPOINTS] = [
        Self::CalyxLeft,
        Self::CalyxRight,
        Self::Bottom,
        Self::SideLeft,
        Self::SideRight,
    ];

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
pub const TOMATO_KEYPOINT_NAMES: [&str; TOMATO_KEYPOINTS] =
    ["calyx_left", "calyx_right", "bottom", "side_left", "side_right"];

/// ultralytics' `flip_idx`: each keypoint's mirror under a horizontal flip (left and right swap).
pub const TOMATO_FLIP_IDX: [usize; TOMATO_KEYPOINTS] = [1, 0, 2, 4, 3];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_names_and_mirrors_agree() {
        for (i, k) in TomatoKeypoint::ALL.into_iter().enumerate() {
            assert_eq!(k.index(), i);
            let mirror = TomatoKeypoint::ALL[TOMATO_FLIP_IDX[i]];
            // A flip swaps left and right and keeps the bottom; flipping twice is the identity.
            assert_eq!(TOMATO_FLIP_IDX[mirror.index()], i);
            assert_eq!(
                k.name().replace("left", "right"),
                mirror.name().replace("left", "right")
            );
        }
        assert_eq!(TomatoKeypoint::Bottom.name(), "bottom");
    }
}
