//! The solid a set of primitives describes: the union of the positive
//! primitives minus the union of the negative ones (spec §7.5).

use super::document::Model;
use super::primitive::Primitive;
use crate::error::{Error, Result};

/// A borrowed view of primitives with their roles: the solid
/// (∪ positives) − (∪ negatives) of spec §7.5.
///
/// # Example
/// ```
/// use prim::model::{Model, PrimType, Primitive};
/// # fn main() -> Result<(), prim::Error> {
/// let ball = |r: f32| Primitive::new(PrimType::Superellipsoid, [r; 3], [1.0, 1.0], [0.0; 3], [0.0; 3]);
/// let mut shell = Model::new(vec![ball(1.0)?]);
/// shell.push_negative(ball(0.8)?);
/// let solid = shell.solid();
/// assert!(solid.contains([0.9, 0.0, 0.0]));
/// assert!(!solid.contains([0.0, 0.0, 0.0])); // carved away
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Solid<'a> {
    primitives: &'a [Primitive],
    negative: Option<&'a [bool]>,
}

impl<'a> Solid<'a> {
    /// The solid of `primitives` with `negative[i]` the role of primitive
    /// `i`. Fails with [`crate::ErrorKind::Parameter`] when the lengths differ.
    pub fn new(primitives: &'a [Primitive], negative: &'a [bool]) -> Result<Solid<'a>> {
        if primitives.len() != negative.len() {
            return Err(Error::parameter(
                "negative",
                format!("{} roles for {} primitives", negative.len(), primitives.len()),
            ));
        }
        Ok(Solid {
            primitives,
            negative: Some(negative),
        })
    }
    /// The union of `primitives`, all positive (a v1.0 model).
    pub fn union(primitives: &'a [Primitive]) -> Solid<'a> {
        Solid {
            primitives,
            negative: None,
        }
    }
    /// Every primitive, in order.
    pub fn primitives(&self) -> &'a [Primitive] {
        self.primitives
    }
    /// Whether primitive `i` is subtracted.
    pub fn is_negative(&self, i: usize) -> bool {
        self.negative.and_then(|n| n.get(i)).copied().unwrap_or(false)
    }
    /// True when some primitive is subtracted.
    pub fn has_negatives(&self) -> bool {
        self.negative.is_some_and(|n| n.iter().any(|&b| b))
    }
    /// The positive primitives, in order.
    pub fn positives(&self) -> impl Iterator<Item = &'a Primitive> + '_ {
        self.primitives
            .iter()
            .enumerate()
            .filter(|(i, _)| !self.is_negative(*i))
            .map(|(_, p)| p)
    }
    /// The negative primitives, in order.
    pub fn negatives(&self) -> impl Iterator<Item = &'a Primitive> + '_ {
        self.primitives
            .iter()
            .enumerate()
            .filter(|(i, _)| self.is_negative(*i))
            .map(|(_, p)| p)
    }
    /// Inside test at a world point (spec §7.5): inside some positive
    /// (g < 1) and outside or on no negative (g > 1 for every negative), so
    /// a negative's surface bounds the solid and is not inside it.
    pub fn contains(&self, p: [f64; 3]) -> bool {
        self.positives().any(|q| q.contains(p)) && self.negatives().all(|q| q.gauge_world(p) > 1.0)
    }
}

impl Model {
    /// The model's solid: its positive primitives minus its negative ones
    /// (spec §7.5).
    pub fn solid(&self) -> Solid<'_> {
        Solid {
            primitives: self.primitives(),
            negative: self.negative_slice(),
        }
    }
    /// True when `p` (world coordinates) is inside the model's solid
    /// ([`Solid::contains`]).
    pub fn contains(&self, p: [f64; 3]) -> bool {
        self.solid().contains(p)
    }
}
