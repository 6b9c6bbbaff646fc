//! Whole-model operations over many records or points at once, for callers
//! that hold arrays (the Python bindings, batch tools).

use super::document::Model;
use super::pose::Pose;
use super::primitive::{Primitive, RawPrimitive};
use crate::error::{Position, Report, Result};
use rayon::prelude::*;

impl Model {
    /// Builds a model from raw records, validating every one (spec §8.10–§8.14).
    ///
    /// All findings of all records are collected into one
    /// [`crate::ErrorKind::Validation`] report, each at its record index.
    ///
    /// ```
    /// use prim::model::{Model, RawPrimitive};
    /// let good = RawPrimitive { type_code: 1, size: [1.0; 3], eps: [0.1, 0.1], translation: [0.0; 3], rotation: [0.0; 3] };
    /// let bad = RawPrimitive { size: [-1.0, 1.0, 1.0], ..good };
    /// assert_eq!(Model::from_raw(&[good]).unwrap().len(), 1);
    /// let err = Model::from_raw(&[good, bad]).unwrap_err();
    /// assert_eq!(err.position().and_then(|p| p.record), Some(1));
    /// ```
    pub fn from_raw(records: &[RawPrimitive]) -> Result<Model> {
        let mut report = Report::default();
        let mut primitives = Vec::new();
        for (i, raw) in records.iter().enumerate() {
            let findings = raw.findings();
            if findings.is_empty() {
                primitives.push(raw.validate()?);
            }
            for f in findings {
                report.push(Position::record(i as u64, None), f.section, f.message);
            }
        }
        if report.is_empty() {
            Ok(Model::new(primitives))
        } else {
            Err(report.into())
        }
    }

    /// The exact inside test of the union at each point: inside some
    /// primitive's gauge, g < 1 (spec §5), as [`Primitive::contains`]. Runs on
    /// the rayon pool.
    pub fn contains_points(&self, points: &[[f64; 3]]) -> Vec<bool> {
        let posed = self.posed();
        points
            .par_iter()
            .map(|&p| {
                posed
                    .iter()
                    .any(|(prim, pose)| prim.gauge_local(pose.to_local(p)) < 1.0)
            })
            .collect()
    }

    /// The signed radial distance of the union at each point: the minimum
    /// over the primitives of [`Primitive::radial_distance_world`] (spec
    /// §5.6), negative inside, in model units; `+∞` for an empty model. Its
    /// sign is the exact inside test; its magnitude is the distance along
    /// the ray from each primitive's centre (exact for spheres, an upper
    /// bound of the Euclidean distance to that primitive elsewhere). Runs on
    /// the rayon pool.
    pub fn radial_distance_points(&self, points: &[[f64; 3]]) -> Vec<f64> {
        let posed = self.posed();
        points
            .par_iter()
            .map(|&p| {
                posed
                    .iter()
                    .map(|(prim, pose)| prim.radial_distance_local(pose.to_local(p)))
                    .fold(f64::INFINITY, f64::min)
            })
            .collect()
    }

    // Each pose once: its rotation matrix costs three `sin_cos`.
    fn posed(&self) -> Vec<(Primitive, Pose)> {
        self.primitives().iter().map(|p| (*p, p.pose())).collect()
    }
}
