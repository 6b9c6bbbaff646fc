//! The tessellator: profile × meridian grids, split into patches at sharp
//! features, with flat caps and pole fans.

use super::curve::{Curves, Density, Sample};
use super::sink::{primitive_name, MeshSink};
use super::TessOptions;
use crate::error::{Error, Position, Result};
use crate::model::{Combine, Pose, Primitive};
use crate::Limits;

/// A reusable tessellator: keeps its sample and index buffers between calls.
///
/// ```
/// use prim::model::{PrimType, Primitive};
/// use prim::tess::{MeshBuffers, TessOptions, Tessellator};
/// # fn main() -> Result<(), prim::Error> {
/// let cube = Primitive::new(PrimType::Cuboid, [1.0; 3], [0.1, 0.1], [0.0; 3], [0.0; 3])?;
/// let mut tess = Tessellator::new();
/// let mut out = MeshBuffers::new();
/// tess.tessellate_all(&[cube], &TessOptions::DEFAULT, &mut out)?;
/// assert_eq!(out.triangles.len(), 12);
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Default)]
pub struct Tessellator {
    curves: Curves,
    ids: Vec<u32>,
    cols: Vec<usize>,
    creases: Vec<usize>,
}

/// What the tessellator needs about one primitive, in f64.
struct Frame {
    size: [f64; 3],
    pose: Pose,
    /// Features narrower than this (model units) are dropped: their f32
    /// world positions could coincide.
    min_width: f64,
}

impl Frame {
    /// The world position of the grid point (meridian sample, profile point).
    fn position(&self, m: &Sample, p: [f64; 2]) -> [f32; 3] {
        let r = m.p[0];
        let local = [self.size[0] * r * p[0], self.size[1] * r * p[1], self.size[2] * m.p[1]];
        self.pose.to_world(local).map(|c| c as f32)
    }
    /// The unit world normal from a meridian side normal (n_r, n_w) and a
    /// profile side normal at profile point `p`.
    ///
    /// ∇g = (g_h·∇h, g_w) with ∇h = N/(N·P) (h is homogeneous of degree 1,
    /// so ∇h·P = h = 1) and (g_h, g_w) ∝ (n_r, n_w); at a cusp of the
    /// profile N·P → 0 and the normal tends to (N, 0).
    fn normal(&self, meridian: [f64; 2], profile: [f64; 2], p: [f64; 2]) -> [f32; 3] {
        let [nr, nz] = meridian;
        let n = if nr == 0.0 {
            [0.0, 0.0, nz]
        } else {
            let d = profile[0] * p[0] + profile[1] * p[1];
            let scale = profile[0].hypot(profile[1]) * p[0].hypot(p[1]);
            if d > 1e-12 * scale {
                [nr * profile[0] / d, nr * profile[1] / d, nz]
            } else {
                [nr * profile[0], nr * profile[1], 0.0]
            }
        };
        // Where a profile cusp meets the rim of a near-flat cap (ε1 → 0), n_r
        // underflows towards 0 while N·P = 0 drops n_w: the vector is tiny
        // and its squares would vanish. Scaled up it keeps its direction;
        // exactly zero, the cap's normal (0, 0, n_w) is one of the vertex's
        // normals. (Only such vectors are rescaled, so every other normal
        // keeps its bits.)
        let big = n.iter().fold(0.0f64, |b, c| b.max(c.abs()));
        let n = if big == 0.0 {
            [0.0, 0.0, nz]
        } else if big < 1e-100 {
            n.map(|c| c / big)
        } else {
            n
        };
        let m = [n[0] / self.size[0], n[1] / self.size[1], n[2] / self.size[2]];
        let w = self.pose.rotate(m);
        let l = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        if l > 0.0 && l.is_finite() {
            [(w[0] / l) as f32, (w[1] / l) as f32, (w[2] / l) as f32]
        } else {
            // Unreachable for finite sizes and a unit meridian normal; the
            // pose's axis of the cap keeps even this outward.
            let c = self.pose.rotate([0.0, 0.0, nz.signum()]);
            [c[0] as f32, c[1] as f32, c[2] as f32]
        }
    }
}

impl Tessellator {
    /// A tessellator with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// Tessellates every primitive into `sink`, naming primitive i
    /// `"{i}:{type name}"`.
    pub fn tessellate_all<S: MeshSink + ?Sized>(
        &mut self,
        primitives: &[Primitive],
        options: &TessOptions,
        sink: &mut S,
    ) -> Result<()> {
        for (i, p) in primitives.iter().enumerate() {
            self.tessellate(p, &primitive_name(i, p.kind()), options, sink)?;
        }
        Ok(())
    }

    /// Tessellates one primitive into `sink` between `begin_primitive(name, kind)`
    /// and `end_primitive`; on failure calls `sink.abort()` and returns the error.
    pub fn tessellate<S: MeshSink + ?Sized>(
        &mut self,
        primitive: &Primitive,
        name: &str,
        options: &TessOptions,
        sink: &mut S,
    ) -> Result<()> {
        options.validate()?;
        sink.begin_primitive(name, primitive.kind())?;
        match self.emit(primitive, options, sink) {
            Ok(()) => sink.end_primitive(),
            Err(e) => {
                sink.abort();
                Err(e)
            }
        }
    }

    /// Samples the two curves of a primitive; returns the smallest feature
    /// width kept (model units).
    fn sample(&mut self, primitive: &Primitive, options: &TessOptions) -> f64 {
        let rules = primitive.gauge_rules();
        let s = primitive.size().map(|v| v as f64);
        let (profile_density, meridian_density) = match options.tolerance {
            // 0.4 + 0.4 of the tolerance leaves room for the error of splitting
            // the (non-planar) quads into triangles.
            Some(t) => (Density::Tolerance(0.4 * t), Density::Tolerance(0.4 * t)),
            None => (Density::Segments(options.segments), Density::Segments(options.segments)),
        };
        // Below this width (model units) the two sides of a star's arm or
        // fin would round to one f32 position far from the origin.
        let t = primitive.translation();
        let reach = t.iter().fold(0.0f64, |m, v| m.max(v.abs() as f64)) + s[0].max(s[1]).max(s[2]);
        let min_width = 4.0 * f32::EPSILON as f64 * reach;
        let spacing = self
            .curves
            .sample_profile(rules.profile, s[0], s[1], profile_density, min_width);
        let radius = self.curves.profile_radius;
        self.curves
            .sample_meridian(rules.meridian, radius, s[2], meridian_density, spacing, min_width);
        min_width
    }

    fn emit<S: MeshSink + ?Sized>(&mut self, primitive: &Primitive, options: &TessOptions, sink: &mut S) -> Result<()> {
        let min_width = self.sample(primitive, options);
        let frame = Frame {
            size: primitive.size().map(|v| v as f64),
            pose: primitive.pose(),
            min_width,
        };
        let np = self.curves.profile.len();
        let nm = self.curves.meridian.len();
        // Rough upper bound, checked before any output.
        let estimate = 2 * np as u64 * nm as u64;
        Limits::check(
            Position::default(),
            "triangles",
            estimate,
            Limits::DEFAULT.max_triangles,
        )?;
        let rect_profile = matches!(primitive.gauge_rules().profile, Combine::Max);

        // s-patches: meridian ranges between creases.
        let mut k0 = 0;
        for k in 1..nm {
            if k != nm - 1 && !self.curves.meridian[k].crease {
                continue;
            }
            let (a, b) = (&self.curves.meridian[k0], &self.curves.meridian[k]);
            let flat_cap = k - k0 == 1 && (k0 == 0 || k == nm - 1) && a.after[0] == 0.0 && b.before[0] == 0.0;
            if flat_cap {
                self.cap(&frame, k0, k, rect_profile, sink)?;
            } else {
                self.band(&frame, k0, k, sink)?;
            }
            k0 = k;
        }
        Ok(())
    }

    /// A flat cap between a pole and a rim row: a fan from the centre, or for
    /// a rectangle a fan from one corner (2 triangles).
    fn cap<S: MeshSink + ?Sized>(
        &mut self,
        frame: &Frame,
        k0: usize,
        k1: usize,
        rect_profile: bool,
        sink: &mut S,
    ) -> Result<()> {
        let curves = &self.curves;
        let bottom = k0 == 0;
        let (rim, pole, side) = if bottom {
            (&curves.meridian[k1], &curves.meridian[k0], curves.meridian[k1].before)
        } else {
            (&curves.meridian[k0], &curves.meridian[k1], curves.meridian[k0].after)
        };
        self.ids.clear();
        for s in &curves.profile {
            let id = sink.add_vertex(frame.position(rim, s.p), frame.normal(side, s.after, s.p))?;
            self.ids.push(id);
        }
        let n = self.ids.len();
        let ids = &self.ids;
        if rect_profile {
            for j in 1..n - 1 {
                let t = if bottom {
                    [ids[0], ids[j + 1], ids[j]]
                } else {
                    [ids[0], ids[j], ids[j + 1]]
                };
                sink.add_triangle(t)?;
            }
        } else {
            let p0 = curves.profile[0].p;
            let c = sink.add_vertex(frame.position(pole, p0), frame.normal(side, p0, p0))?;
            for j in 0..n {
                let (a, b) = (ids[j], ids[(j + 1) % n]);
                sink.add_triangle(if bottom { [c, b, a] } else { [a, b, c] })?;
            }
        }
        Ok(())
    }

    /// A band of the surface between meridian rows k0 and k1 (either may be a
    /// pole), split into one patch per smooth piece of the profile.
    fn band<S: MeshSink + ?Sized>(&mut self, frame: &Frame, k0: usize, k1: usize, sink: &mut S) -> Result<()> {
        let np = self.curves.profile.len();
        let mut creases = std::mem::take(&mut self.creases);
        creases.clear();
        creases.extend((0..np).filter(|&j| self.curves.profile[j].crease));
        let result = self.bands(frame, k0, k1, &creases, sink);
        self.creases = creases;
        result
    }

    fn bands<S: MeshSink + ?Sized>(
        &mut self,
        frame: &Frame,
        k0: usize,
        k1: usize,
        creases: &[usize],
        sink: &mut S,
    ) -> Result<()> {
        let np = self.curves.profile.len();
        if creases.is_empty() {
            self.cols.clear();
            self.cols.extend(0..np);
            self.patch(frame, k0, k1, true, sink)
        } else {
            for (i, &j0) in creases.iter().enumerate() {
                let j1 = creases[(i + 1) % creases.len()];
                let len = (j1 + np - j0) % np;
                let len = if len == 0 { np } else { len };
                self.cols.clear();
                self.cols.extend((0..=len).map(|d| (j0 + d) % np));
                self.patch(frame, k0, k1, false, sink)?;
            }
            Ok(())
        }
    }

    /// One patch: meridian rows k0..=k1 × the profile columns in `self.cols`
    /// (`closed`: the last column connects back to the first).
    ///
    /// On a ring close to an apex, the samples of a star's arm may be
    /// narrower than [`Frame::min_width`]; such a ring keeps only its wider
    /// columns (always the first and last, the arm tips), and the strip to
    /// the next ring is zipped between the two column subsets.
    fn patch<S: MeshSink + ?Sized>(
        &mut self,
        frame: &Frame,
        k0: usize,
        k1: usize,
        closed: bool,
        sink: &mut S,
    ) -> Result<()> {
        let curves = &self.curves;
        let nm = curves.meridian.len();
        let cols = &self.cols;
        let nc = cols.len();
        let last_col = nc - 1;
        let profile_side = |c: usize| -> [f64; 2] {
            let s = &curves.profile[cols[c]];
            if !closed && c == last_col {
                s.before
            } else {
                s.after
            }
        };
        // Width of each column's feature at r = 1: its distance to the
        // nearer axis (a star's arm is thin across its axis).
        let width = |c: usize| -> f64 {
            if closed || c == 0 || c == last_col {
                f64::INFINITY
            } else {
                let p = curves.profile[cols[c]].p;
                (frame.size[0] * p[0]).abs().min((frame.size[1] * p[1]).abs())
            }
        };
        let row_lo = if k0 == 0 { 1 } else { k0 };
        let row_hi = if k1 == nm - 1 { nm - 2 } else { k1 };
        self.ids.clear();
        for k in row_lo..=row_hi {
            let m = &curves.meridian[k];
            let side = if k == k1 { m.before } else { m.after };
            for (c, &j) in cols.iter().enumerate() {
                if m.p[0] * width(c) < frame.min_width {
                    self.ids.push(u32::MAX);
                    continue;
                }
                let p = curves.profile[j].p;
                let id = sink.add_vertex(frame.position(m, p), frame.normal(side, profile_side(c), p))?;
                self.ids.push(id);
            }
        }
        let ids = &self.ids;
        let at = |row: usize, c: usize| ids[(row - row_lo) * nc + (c % nc)];
        let thinned = ids.contains(&u32::MAX);
        // The kept columns of a row, with the first repeated at the end for
        // a closed patch.
        let kept = |row: usize| -> Vec<usize> {
            let mut v: Vec<usize> = (0..nc).filter(|&c| at(row, c) != u32::MAX).collect();
            if closed {
                v.push(nc);
            }
            v
        };
        let pairs = if closed { nc } else { nc - 1 };
        for k in row_lo..row_hi {
            if !thinned {
                for c in 0..pairs {
                    let (v00, v01, v10, v11) = (at(k, c), at(k, c + 1), at(k + 1, c), at(k + 1, c + 1));
                    sink.add_triangle([v00, v01, v11])?;
                    sink.add_triangle([v00, v11, v10])?;
                }
                continue;
            }
            // Zip two rows whose column sets differ (nested subsets that
            // share the first and last column).
            let (a, b) = (kept(k), kept(k + 1));
            let (mut i, mut j) = (0, 0);
            while i + 1 < a.len() || j + 1 < b.len() {
                let next_a = a.get(i + 1).copied().unwrap_or(usize::MAX);
                let next_b = b.get(j + 1).copied().unwrap_or(usize::MAX);
                let (a0, b0) = (at(k, a[i]), at(k + 1, b[j]));
                if next_a == next_b {
                    let (a1, b1) = (at(k, next_a), at(k + 1, next_b));
                    sink.add_triangle([a0, a1, b1])?;
                    sink.add_triangle([a0, b1, b0])?;
                    i += 1;
                    j += 1;
                } else if next_a < next_b {
                    sink.add_triangle([a0, at(k, next_a), b0])?;
                    i += 1;
                } else {
                    sink.add_triangle([a0, at(k + 1, next_b), b0])?;
                    j += 1;
                }
            }
        }
        // Pole fans.
        for (pole_k, ring, bottom) in [(0, row_lo, true), (nm - 1, row_hi, false)] {
            let is_pole = if bottom { k0 == 0 } else { k1 == nm - 1 };
            if !is_pole {
                continue;
            }
            let pole = &curves.meridian[pole_k];
            let side = if bottom { pole.after } else { pole.before };
            let smooth = side[0] == 0.0;
            let mut shared = None;
            let ring_cols: Vec<usize> = if thinned { kept(ring) } else { Vec::new() };
            for f in 0..if thinned {
                ring_cols.len().saturating_sub(1)
            } else {
                pairs
            } {
                let (ca, cb) = if thinned {
                    (ring_cols[f], ring_cols[f + 1])
                } else {
                    (f, f + 1)
                };
                let pa = curves.profile[cols[ca % nc]].p;
                let pb = curves.profile[cols[cb % nc]].p;
                let id = match (smooth, shared) {
                    (true, Some(id)) => id,
                    _ => {
                        let normal = if smooth {
                            frame.normal(side, profile_side(ca % nc), pa)
                        } else {
                            // An apex: each fan triangle gets the mean of its
                            // two edges' limit normals.
                            let na = frame.normal(side, profile_side(ca % nc), pa);
                            let nb = frame.normal(side, profile_side(cb % nc), pb);
                            normalize([na[0] + nb[0], na[1] + nb[1], na[2] + nb[2]])
                        };
                        let id = sink.add_vertex(frame.position(pole, pa), normal)?;
                        shared = Some(id);
                        id
                    }
                };
                let (a, b) = (at(ring, ca), at(ring, cb));
                sink.add_triangle(if bottom { [id, b, a] } else { [a, b, id] })?;
            }
        }
        Ok(())
    }

    /// The number of (vertices, triangles) [`Tessellator::tessellate`] emits
    /// for `primitive`, without emitting them.
    pub fn count(&mut self, primitive: &Primitive, options: &TessOptions) -> Result<(u64, u64)> {
        let mut counter = Counter::default();
        self.tessellate(primitive, "", options, &mut counter)?;
        Ok((counter.vertices, counter.triangles))
    }
}

fn normalize(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if l > 0.0 {
        [v[0] / l, v[1] / l, v[2] / l]
    } else {
        [0.0, 0.0, 1.0]
    }
}

#[derive(Default)]
struct Counter {
    vertices: u64,
    triangles: u64,
}

impl MeshSink for Counter {
    fn begin_primitive(&mut self, _: &str, _: crate::model::PrimType) -> Result<()> {
        Ok(())
    }
    fn add_vertex(&mut self, _: [f32; 3], _: [f32; 3]) -> Result<u32> {
        self.vertices += 1;
        u32::try_from(self.vertices - 1).map_err(|_| Error::internal("vertex count"))
    }
    fn add_triangle(&mut self, _: [u32; 3]) -> Result<()> {
        self.triangles += 1;
        Ok(())
    }
    fn end_primitive(&mut self) -> Result<()> {
        Ok(())
    }
    fn abort(&mut self) {}
}
