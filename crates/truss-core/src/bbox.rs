//! Axis-aligned boxes in pixel coordinates.

/// An axis-aligned box in pixel coordinates, corners `(x1, y1)` (top left) and `(x2, y2)` (bottom right).
///
/// Coordinates are continuous and follow OpenCV: the centre of the top-left pixel is `(0, 0)`, so a box
/// that exactly covers pixel columns `a..=b` spans `x1 = a - 0.5` to `x2 = b + 0.5`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BBox {
    /// Left edge.
    pub x1: f32,
    /// Top edge.
    pub y1: f32,
    /// Right edge.
    pub x2: f32,
    /// Bottom edge.
    pub y2: f32,
}

impl BBox {
    /// A box from its corners; the corners are sorted, so any two opposite corners work.
    #[must_use]
    pub fn new(x1: f32, y1: f32, x2: f32, y2: f32) -> Self {
        Self {
            x1: x1.min(x2),
            y1: y1.min(y2),
            x2: x1.max(x2),
            y2: y1.max(y2),
        }
    }

    /// A box from its left, top, width and height (the MOTChallenge layout).
    #[must_use]
    pub fn from_ltwh(left: f32, top: f32, width: f32, height: f32) -> Self {
        Self::new(left, top, left + width, top + height)
    }

    /// A box from its centre and size (the YOLO layout).
    #[must_use]
    pub fn from_cxcywh(cx: f32, cy: f32, width: f32, height: f32) -> Self {
        Self::new(
            cx - width / 2.0,
            cy - height / 2.0,
            cx + width / 2.0,
            cy + height / 2.0,
        )
    }

    /// Width in pixels (never negative).
    #[must_use]
    pub fn width(&self) -> f32 {
        (self.x2 - self.x1).max(0.0)
    }

    /// Height in pixels (never negative).
    #[must_use]
    pub fn height(&self) -> f32 {
        (self.y2 - self.y1).max(0.0)
    }

    /// Area in square pixels.
    #[must_use]
    pub fn area(&self) -> f32 {
        self.width() * self.height()
    }

    /// Centre `(x, y)`.
    #[must_use]
    pub fn center(&self) -> (f32, f32) {
        ((self.x1 + self.x2) / 2.0, (self.y1 + self.y2) / 2.0)
    }

    /// The box moved by `(dx, dy)` pixels.
    #[must_use]
    pub fn translated(&self, dx: f32, dy: f32) -> Self {
        Self {
            x1: self.x1 + dx,
            y1: self.y1 + dy,
            x2: self.x2 + dx,
            y2: self.y2 + dy,
        }
    }

    /// The overlap of two boxes, or `None` when they do not overlap with positive area.
    #[must_use]
    pub fn intersection(&self, other: &Self) -> Option<Self> {
        let x1 = self.x1.max(other.x1);
        let y1 = self.y1.max(other.y1);
        let x2 = self.x2.min(other.x2);
        let y2 = self.y2.min(other.y2);
        (x2 > x1 && y2 > y1).then_some(Self { x1, y1, x2, y2 })
    }

    /// The smallest box holding both.
    #[must_use]
    pub fn union(&self, other: &Self) -> Self {
        Self {
            x1: self.x1.min(other.x1),
            y1: self.y1.min(other.y1),
            x2: self.x2.max(other.x2),
            y2: self.y2.max(other.y2),
        }
    }

    /// Intersection over union in `[0, 1]`; `0` when either box is empty.
    #[must_use]
    pub fn iou(&self, other: &Self) -> f32 {
        let Some(inter) = self.intersection(other) else {
            return 0.0;
        };
        let inter = inter.area();
        let union = self.area() + other.area() - inter;
        if union > 0.0 {
            (inter / union).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// Whether the point lies inside the box (edges included).
    #[must_use]
    pub fn contains(&self, x: f32, y: f32) -> bool {
        x >= self.x1 && x <= self.x2 && y >= self.y1 && y <= self.y2
    }

    /// The box clipped to an image of `width` by `height` pixels, or `None` when nothing is left.
    #[must_use]
    pub fn clipped(&self, width: u32, height: u32) -> Option<Self> {
        let frame = Self::new(-0.5, -0.5, width as f32 - 0.5, height as f32 - 0.5);
        self.intersection(&frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator so the property tests need no dependency.
    fn boxes() -> Vec<BBox> {
        let mut state = 0x9E37_79B9_u32;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            (state % 10_000) as f32 / 100.0
        };
        (0..200)
            .map(|_| BBox::new(next(), next(), next(), next()))
            .collect()
    }

    #[test]
    fn iou_is_symmetric_and_bounded() {
        let all = boxes();
        for a in &all {
            for b in &all {
                let ab = a.iou(b);
                assert!((0.0..=1.0).contains(&ab), "iou {ab} out of range for {a:?} {b:?}");
                assert!((ab - b.iou(a)).abs() < 1e-6, "iou not symmetric for {a:?} {b:?}");
            }
            if a.area() > 0.0 {
                assert!((a.iou(a) - 1.0).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn iou_of_known_overlap() {
        let a = BBox::new(0.0, 0.0, 10.0, 10.0);
        let b = BBox::new(5.0, 0.0, 15.0, 10.0);
        // 50 shared over 150 covered.
        assert!((a.iou(&b) - 1.0 / 3.0).abs() < 1e-6);
        assert_eq!(a.iou(&BBox::new(20.0, 20.0, 30.0, 30.0)), 0.0);
        assert_eq!(BBox::new(1.0, 1.0, 1.0, 5.0).iou(&a), 0.0);
    }

    #[test]
    fn layouts_agree() {
        let a = BBox::from_ltwh(10.0, 20.0, 30.0, 40.0);
        let b = BBox::from_cxcywh(25.0, 40.0, 30.0, 40.0);
        assert_eq!(a, b);
        assert_eq!(a.center(), (25.0, 40.0));
        assert_eq!(BBox::new(5.0, 6.0, 1.0, 2.0), BBox::new(1.0, 2.0, 5.0, 6.0));
    }

    #[test]
    fn clipping_to_the_image() {
        let b = BBox::new(-20.0, 10.0, 30.0, 800.0).clipped(1280, 720);
        assert_eq!(b, Some(BBox::new(-0.5, 10.0, 30.0, 719.5)));
        assert_eq!(BBox::new(-20.0, 10.0, -5.0, 30.0).clipped(1280, 720), None);
    }
}
