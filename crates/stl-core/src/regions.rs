//! Region shapes and the environment that resolves `in(NAME)`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::StlError;

/// A planar region shape.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// The axis-aligned box `[min[0], max[0]] x [min[1], max[1]]`.
    Box {
        /// Lower-left corner.
        min: [f64; 2],
        /// Upper-right corner.
        max: [f64; 2],
    },
    /// The disc of `radius` around `center`.
    Circle {
        /// Centre.
        center: [f64; 2],
        /// Radius, `>= 0`.
        radius: f64,
    },
}

impl Shape {
    /// Signed Euclidean distance of `p` to the shape's boundary: positive inside, negative
    /// outside, zero on the boundary.
    ///
    /// ```
    /// use stl_core::Shape;
    /// let b = Shape::Box { min: [0.0, 0.0], max: [4.0, 2.0] };
    /// assert_eq!(b.signed_distance([1.0, 1.0]), 1.0);
    /// assert_eq!(b.signed_distance([7.0, 6.0]), -5.0);
    /// ```
    pub fn signed_distance(&self, p: [f64; 2]) -> f64 {
        match *self {
            Shape::Box { min, max } => {
                let dx = (min[0] - p[0]).max(p[0] - max[0]);
                let dy = (min[1] - p[1]).max(p[1] - max[1]);
                if dx <= 0.0 && dy <= 0.0 {
                    // Inside: distance to the nearest side.
                    -(dx.max(dy))
                } else {
                    -(dx.max(0.0).hypot(dy.max(0.0)))
                }
            }
            Shape::Circle { center, radius } => radius - (p[0] - center[0]).hypot(p[1] - center[1]),
        }
    }

    /// Checks that the shape is finite and not inside out.
    pub fn validate(&self, name: &str) -> Result<(), StlError> {
        let bad = |reason: &str| {
            Err(StlError::InvalidShape {
                name: name.to_string(),
                reason: reason.to_string(),
            })
        };
        match *self {
            Shape::Box { min, max } => {
                if !min.iter().chain(&max).all(|v| v.is_finite()) {
                    bad("non-finite corner")
                } else if min[0] > max[0] || min[1] > max[1] {
                    bad("min corner exceeds max corner")
                } else {
                    Ok(())
                }
            }
            Shape::Circle { center, radius } => {
                if !(center[0].is_finite() && center[1].is_finite() && radius.is_finite()) {
                    bad("non-finite centre or radius")
                } else if radius < 0.0 {
                    bad("negative radius")
                } else {
                    Ok(())
                }
            }
        }
    }
}

/// Resolves region names to shapes. Implement it for your own map type, or use [`RegionMap`].
pub trait Regions {
    /// The shape of region `name`, if it exists.
    fn shape(&self, name: &str) -> Option<Shape>;

    /// The names of the regions labelled `label`, sorted (what `in(@label)` means); none by
    /// default.
    fn labelled(&self, label: &str) -> Vec<String> {
        let _ = label;
        Vec::new()
    }
}

/// A plain name-to-shape map.
///
/// ```
/// use stl_core::{RegionMap, Regions, Shape};
/// let mut env = RegionMap::default();
/// env.insert("A", Shape::Circle { center: [0.0, 0.0], radius: 1.0 }).unwrap();
/// assert!(env.shape("A").is_some());
/// assert!(env.shape("B").is_none());
/// ```
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RegionMap {
    shapes: BTreeMap<String, Shape>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    labels: BTreeMap<String, String>,
}

impl RegionMap {
    /// Adds (or replaces) a region after checking its shape.
    pub fn insert(&mut self, name: impl Into<String>, shape: Shape) -> Result<(), StlError> {
        let name = name.into();
        shape.validate(&name)?;
        self.shapes.insert(name, shape);
        Ok(())
    }

    /// Adds (or replaces) a region that carries `label` (`in(@label)` then holds in it).
    ///
    /// ```
    /// use stl_core::{RegionMap, Regions, Shape};
    /// let mut env = RegionMap::default();
    /// env.insert_labelled("C1", "charger", Shape::Circle { center: [0.0, 0.0], radius: 1.0 }).unwrap();
    /// assert_eq!(env.labelled("charger"), vec!["C1".to_string()]);
    /// ```
    pub fn insert_labelled(
        &mut self,
        name: impl Into<String>,
        label: impl Into<String>,
        shape: Shape,
    ) -> Result<(), StlError> {
        let name = name.into();
        self.insert(name.clone(), shape)?;
        self.labels.insert(name, label.into());
        Ok(())
    }

    /// The regions, by name.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Shape)> {
        self.shapes.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// Checks every shape (after deserialisation, say).
    pub fn validate(&self) -> Result<(), StlError> {
        self.shapes.iter().try_for_each(|(n, s)| s.validate(n))
    }
}

impl Regions for RegionMap {
    fn shape(&self, name: &str) -> Option<Shape> {
        self.shapes.get(name).copied()
    }

    fn labelled(&self, label: &str) -> Vec<String> {
        self.labels
            .iter()
            .filter(|(_, l)| l.as_str() == label)
            .map(|(n, _)| n.clone())
            .collect()
    }
}

/// An environment with no regions, for formulas over linear predicates only.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoRegions;

impl Regions for NoRegions {
    fn shape(&self, _: &str) -> Option<Shape> {
        None
    }
}
