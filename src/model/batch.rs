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

    /// The exact inside test of the model's solid at each point, as
    /// [`Model::contains`]: inside some positive primitive's gauge (g < 1)
    /// and outside every negative one (g > 1), spec §5 and §7.5. Runs on the
    /// rayon pool.
    pub fn contains_points(&self, points: &[[f64; 3]]) -> Vec<bool> {
        let (positive, negative) = self.posed();
        points
            .par_iter()
            .map(|&p| {
                positive.iter().any(|(q, pose)| q.gauge_local(pose.to_local(p)) < 1.0)
                    && negative.iter().all(|(q, pose)| q.gauge_local(pose.to_local(p)) > 1.0)
            })
            .collect()
    }

    /// The signed radial distance of the model's solid at each point, in
    /// model units, negative inside: `max(d⁺, −d⁻)` with `d⁺` the minimum of
    /// [`Primitive::radial_distance_world`] (spec §5.6) over the positive
    /// primitives and `d⁻` the same over the negative ones; `+∞` for a model
    /// with no positive primitive. Its sign is the exact inside test of
    /// [`Model::contains_points`] (0 on a negative's surface); its magnitude
    /// is the distance along the ray from each primitive's centre (exact for
    /// spheres, an upper bound of the Euclidean distance to one primitive
    /// elsewhere), not a Euclidean distance to the solid. Runs on the rayon
    /// pool.
    pub fn radial_distance_points(&self, points: &[[f64; 3]]) -> Vec<f64> {
        let (positive, negative) = self.posed();
        let nearest = |set: &[(Primitive, Pose)], p: [f64; 3]| {
            set.iter()
                .map(|(q, pose)| q.radial_distance_local(pose.to_local(p)))
                .fold(f64::INFINITY, f64::min)
        };
        points
            .par_iter()
            .map(|&p| {
                let d = nearest(&positive, p);
                if negative.is_empty() {
                    d
                } else {
                    d.max(-nearest(&negative, p))
                }
            })
            .collect()
    }

    // Each pose once (its rotation matrix costs three `sin_cos`), positives
    // and negatives apart.
    fn posed(&self) -> PosedSets {
        let mut sets = PosedSets::default();
        for (p, negative) in self.primitives().iter().zip(self.negatives()) {
            let set = if negative { &mut sets.1 } else { &mut sets.0 };
            set.push((*p, p.pose()));
        }
        sets
    }
}

/// The positive and the negative primitives of a model, each with its pose.
type PosedSets = (Vec<(Primitive, Pose)>, Vec<(Primitive, Pose)>);
