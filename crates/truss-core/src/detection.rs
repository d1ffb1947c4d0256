//! Object classes and detections.

use crate::{BBox, CoreError};

/// What a detection is of. The three classes of seed 000 (trusses, and mature / immature single fruits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Class {
    /// A tomato truss (cluster).
    Truss,
    /// A mature (red) single fruit.
    FruitMature,
    /// An immature (green) single fruit.
    FruitImmature,
}

impl Class {
    /// Every class, in index order (the order of a YOLO model's outputs).
    pub const ALL: [Self; 3] = [Self::Truss, Self::FruitMature, Self::FruitImmature];

    /// The class's name as used in files and model metadata.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Truss => "truss",
            Self::FruitMature => "fruit_mature",
            Self::FruitImmature => "fruit_immature",
        }
    }

    /// The class's index (position in [`Class::ALL`]).
    #[must_use]
    pub fn index(self) -> usize {
        self as usize
    }

    /// Whether the class is a single fruit.
    #[must_use]
    pub fn is_fruit(self) -> bool {
        !matches!(self, Self::Truss)
    }

    /// Parses a class name.
    ///
    /// # Errors
    /// [`CoreError::UnknownClass`] when the name is none of the names of [`Class::name`].
    pub fn from_name(name: &str) -> Result<Self, CoreError> {
        Self::ALL
            .into_iter()
            .find(|c| c.name() == name)
            .ok_or_else(|| CoreError::UnknownClass {
                name: name.to_owned(),
            })
    }
}

impl std::fmt::Display for Class {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One detected object in one image: what it is, how sure the detector is, and where.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// The object's class.
    pub class: Class,
    /// Detector confidence in `[0, 1]`.
    pub score: f32,
    /// The object's box in image pixels.
    pub bbox: BBox,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for c in Class::ALL {
            assert_eq!(Class::from_name(c.name()), Ok(c));
            assert_eq!(Class::ALL[c.index()], c);
        }
        assert!(Class::from_name("banana").is_err());
        assert!(Class::FruitMature.is_fruit() && !Class::Truss.is_fruit());
    }
}
