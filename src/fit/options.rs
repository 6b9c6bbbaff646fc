//! [`FitOptions`]: every setting of the fit, with Marching-Primitives' released
//! defaults available as [`FitOptions::MP`].

use crate::error::{Error, Result};

/// Which preset a [`FitOptions`] started from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum FitMode {
    /// Marching-Primitives as released (`MPS.m`): no pruning, no
    /// canonicalization, σ² starting at e^(2·trunc).
    Mp,
    /// The settings that measure best on the mesh corpus (see docs/benchmarks.md).
    Default,
}

impl FitMode {
    /// The mode's name as used on the command line and in metadata (`mp`, `default`).
    pub fn name(self) -> &'static str {
        match self {
            FitMode::Mp => "mp",
            FitMode::Default => "default",
        }
    }
}

/// How the EM noise variance σ² starts.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Sigma2Init {
    /// MP's `exp(truncation)^2` ≈ 1 (normalized units²): on the first step every
    /// interior voxel gets a weight near 0.
    Mp,
    /// `factor · truncation²`: interior voxels count from the first step.
    Truncation(f64),
}

/// How a region's first primitive is placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Init {
    /// MP: ε = (1, 1), semi-axes = `scale_init_ratio` × ROI extent, no
    /// rotation, centred on the region voxel nearest the centroid. On a
    /// region that fills most of its ROI the start lies deep inside, where
    /// every active voxel is interior and weighs next to nothing, and the fit
    /// stops at once on a tiny primitive (a cost near 0): the marching loop
    /// then eats the part in slices.
    Mp,
    /// The region's inertia ellipsoid: centre = centroid, axes = principal
    /// axes, semi-axes = √(3λ) (a box's half-widths) plus the region's
    /// erosion (|τ|) and half a voxel, ε = (1, 1). A fit from it that the
    /// accept rule rejects (a ring's ellipsoid covers its hole) is retried
    /// from MP's start.
    Moments,
}

/// The upper bound on each semi-axis during a region's fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum ScaleLimit {
    /// MP: the mean of |Rᵀ(corner − t)| along the axis over the ROI's 8
    /// corners. For a part turned off the grid axes that mean is below the
    /// part's own semi-axis (an ellipsoid 0.6 × 0.35 × 0.25 at Euler angles
    /// (−0.2, 0.8, 0.1): 0.80 against 1.03 in grid units), so the long axis
    /// stops at the bound, inside the ROI: the ROI never grows, and the fit
    /// makes up for the short axis with a boxy ε1, leaving the poles to later
    /// rounds.
    Mp,
    /// The largest of those |Rᵀ(corner − t)|: how far the ROI reaches along
    /// the axis. A primitive may then leave the ROI, which grows (MP's own
    /// rule for a fit that does not fit its ROI).
    Reach,
}

/// The distance the residuals compare with the TSDF.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Distance {
    /// MP's radial distance |X|(1 − 1/g): overestimates off the principal
    /// directions by |X|/|X·n|, so thin, long parts come out too fat.
    Radial,
    /// The first-order distance (g − 1)/|∇g|: exact beside flat faces and for spheres.
    Taubin,
}

/// Settings of [`fit`](super::fit). Lengths are in the grid's normalized
/// units unless a field says "× truncation" or "× spacing".
///
/// Build from [`FitOptions::DEFAULT`] or [`FitOptions::MP`] and adjust with the
/// `with_*` methods; [`fit`](super::fit) checks every value and returns
/// [`ErrorKind::Parameter`](crate::ErrorKind::Parameter) for a bad one.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct FitOptions {
    /// The preset these options started from (recorded in reports and metadata).
    pub mode: FitMode,
    /// Threshold levels τ = ratᵏ·min(TSDF), k = 0..levels. Default 0.6 (MP `dratio = 3/5`).
    pub threshold_ratio: f64,
    /// Number of threshold levels. Default 9.
    pub threshold_levels: u32,
    /// Stop once τ > −stop_ratio·truncation. Default 0.3.
    pub stop_ratio: f64,
    /// Marching rounds bound: rounds run while the round counter (from 1) is below it
    /// (MP `maxDivision`). Default 50.
    pub max_rounds: u32,
    /// Smallest region, in voxels, as ceil(N / divisor) (MP `minArea = ceil(N/20)`). Default 20.
    pub min_region_divisor: u32,
    /// Regions of fewer voxels than this are masked without a fit, as a
    /// rejected fit's region is (0, the default, and MP: every region of at
    /// least ceil(N / [`FitOptions::min_region_divisor`]) voxels is fitted).
    /// A region of a few voxels costs a whole EM run over its padded ROI's
    /// band, thousands of active voxels.
    pub min_fit_voxels: usize,
    /// ROI padding in voxels = ceil(factor·truncation / spacing) (MP `12`). Default 12.
    pub padding_factor: f64,
    /// Initial semi-axes as a fraction of the ROI extent (MP `scaleInitRatio`). Default 0.1.
    pub scale_init_ratio: f64,
    /// How a region's first primitive is placed (MP: [`Init::Mp`]).
    pub init: Init,
    /// After an ROI growth, continue from the primitive that left the old ROI
    /// instead of refitting from the start (MP refits from scratch).
    pub warm_growth: bool,
    /// Evaluate the superquadric's two superellipse levels in f32 in the
    /// solver and the gathers (f64 as MP: MATLAB computes in double). Twice
    /// the vector lanes; the TSDF itself is f32.
    pub single_precision: bool,
    /// Keep fitting when the primitive leaves its ROI only on sides where the
    /// ROI already meets the grid's border (MP stops the EM there, although
    /// such a side cannot grow).
    pub fit_past_border: bool,
    /// At most this many ROI growths per region (`None` = until the fit stays
    /// inside or meets the grid border, as MP).
    pub max_roi_growths: Option<u32>,
    /// Fit each M-step on about this many active voxels (`None` = all, as
    /// MP): a fixed random subsample of the band, the voxels whose hash of
    /// the grid index lies below a threshold set at the run's first E-step
    /// and lowered only when the band outgrows 1.5× the cap, so one run sees
    /// the same voxels from round to round. Eleven parameters need far fewer
    /// residuals than a large part's tens of thousands of band voxels; the
    /// acceptance and the masks still see every voxel.
    pub max_active: Option<usize>,
    /// A staged active set: the EM rounds fit on about this many active
    /// voxels (a subset of [`FitOptions::max_active`]'s: the same hash order,
    /// a lower threshold) until they converge, then go on with the full
    /// `max_active` set for one more round, which that round, the polish
    /// and the dual's refit see. `None` (the default, and MP): every round
    /// on the full set. Most rounds only walk the primitive towards its
    /// place, and eleven parameters need far fewer residuals for that than
    /// for the final precision; but with 1 500 the fit took about a quarter
    /// less CPU and moved openscad_CSG's CD-L2 from 0.006 to 0.029 ×10⁻³
    /// and the teapot's and Duck's F1@0.01 by 0.02–0.03, so it stays off
    /// (docs/bench-fit-speed.md).
    pub early_active: Option<usize>,
    /// The upper bound on the semi-axes during a region's fit (MP: [`ScaleLimit::Mp`]).
    pub scale_limit: ScaleLimit,
    /// Lower bound on ε1, ε2. MP uses 0, which overflows 2/ε; default 0.01.
    pub eps_min: f64,
    /// Upper bound on ε1, ε2. Default 2 (up to 4 reaches the star classes).
    pub eps_max: f64,
    /// EM rounds per fit (MP `maxIter`). Default 15.
    pub max_em_iterations: u32,
    /// Levenberg–Marquardt iterations per M-step (MP `maxOptiIter = 2`). Default 5.
    pub lm_iterations: u32,
    /// LM iterations for each switch candidate (MP: the same `maxOptiIter = 2`). Default 2.
    pub switch_lm_iterations: u32,
    /// LM iterations of a final polish after the EM loop, on fresh weights (0 = off, as MP).
    pub polish_iterations: u32,
    /// The solver stops when a step's predicted decrease of the cost is at
    /// most this share of the cost (0: only after its iterations or 8
    /// rejected retries, as MP's fixed 2 iterations).
    pub lm_gain_tolerance: f64,
    /// Active set: voxels with |d| < multiplier·truncation (MP `activeMultiplier`). Default 3.
    pub active_multiplier: f64,
    /// Outlier prior of the inlier/outlier mixture (MP `w`). Default 0.99.
    pub outlier_prior: f64,
    /// Initial σ².
    pub sigma2_init: Sigma2Init,
    /// The distance in the residuals (the active set, inside tests and masks
    /// always use the radial distance, as MP does).
    pub distance: Distance,
    /// Stop when the average cost is below this (MP `tolerance`). Default 1e-6.
    pub tolerance: f64,
    /// Stop when the relative cost change is below this after the switches (MP `relative_tolerance`). Default 1e-4.
    pub relative_tolerance: f64,
    /// Try the switch step when the relative change is below this (MP `switch_tolerance`). Default 0.1.
    pub switch_tolerance: f64,
    /// Switch steps per fit (MP `maxSwitch`). Default 2.
    pub max_switch: u32,
    /// Minimum EM rounds before the relative-change stop (MP `iter_min`). Default 2.
    pub min_em_iterations: u32,
    /// A fit is valid when its axis end points stay within the ROI ± margin·truncation. Default 1.
    pub validity_margin: f64,
    /// Reject a primitive when more than this share of its inside lies outside the shape. Default 0.3.
    pub max_outside_ratio: f64,
    /// An accepted primitive masks interior voxels with d < mask_range·spacing (MP `nanRange = 0.5·interval`).
    pub mask_range: f64,
    /// Prune primitives whose unique volume share is below this (0 = off; MP has no prune).
    pub prune_unique_volume: f64,
    /// Also prune by occupancy: drop primitives while the voxel IoU of the union
    /// against {TSDF ≤ 0} falls by at most this (`None` = off; MP has no prune).
    pub prune_iou_tolerance: Option<f64>,
    /// Then prune by evidence: drop primitives while the union's distance
    /// misfit to the TSDF rises by at most this share of it (`None` = off;
    /// MP has no prune). The residual distance of [`FitOptions::distance`].
    pub prune_evidence: Option<f64>,
    /// Canonicalize duals (ε2 ≤ 1 where that lowers the residual) and axis order (a ≥ b,
    /// smallest rotation among the symmetric poses).
    pub canonicalize: bool,
}

impl FitOptions {
    /// Marching-Primitives as released (`MPS.m` defaults).
    pub const MP: FitOptions = FitOptions {
        mode: FitMode::Mp,
        threshold_ratio: 0.6,
        threshold_levels: 9,
        stop_ratio: 0.3,
        max_rounds: 50,
        min_region_divisor: 20,
        min_fit_voxels: 0,
        padding_factor: 12.0,
        scale_init_ratio: 0.1,
        init: Init::Mp,
        warm_growth: false,
        fit_past_border: false,
        single_precision: false,
        max_roi_growths: None,
        max_active: None,
        early_active: None,
        scale_limit: ScaleLimit::Mp,
        eps_min: 0.01,
        eps_max: 2.0,
        max_em_iterations: 15,
        lm_iterations: 2,
        switch_lm_iterations: 2,
        polish_iterations: 0,
        lm_gain_tolerance: 0.0,
        active_multiplier: 3.0,
        outlier_prior: 0.99,
        sigma2_init: Sigma2Init::Mp,
        distance: Distance::Radial,
        tolerance: 1e-6,
        relative_tolerance: 1e-4,
        switch_tolerance: 0.1,
        max_switch: 2,
        min_em_iterations: 2,
        validity_margin: 1.0,
        max_outside_ratio: 0.3,
        mask_range: 0.5,
        prune_unique_volume: 0.0,
        prune_iou_tolerance: None,
        prune_evidence: None,
        canonicalize: false,
    };

    /// The settings that measure best (docs/benchmarks.md).
    pub const DEFAULT: FitOptions = FitOptions {
        mode: FitMode::Default,
        // Measured on random superquadrics (tests/fit.rs `dev_sweep`): 5 LM
        // iterations per M-step recover 10/10 single shapes as one primitive
        // (MP's 2: 3/10 without pruning, 7/10 with it) and converge in fewer EM rounds.
        lm_iterations: 5,
        // σ² = trunc² lets interior voxels weigh from the first E-step; it
        // recovers the hard single-shape case MP's σ² ≈ 1 splits in two.
        sigma2_init: Sigma2Init::Truncation(1.0),
        polish_iterations: 20,
        // At a minimum every retry is rejected: 8 passes over the data for
        // nothing, a third of all trials before this stop. 10⁻⁶ is MATLAB
        // lsqnonlin's default function tolerance, and about the noise of a
        // cost summed from the single-precision kernel.
        lm_gain_tolerance: 1e-6,
        // Pruning by evidence alone (the union's TSDF misfit may not rise):
        // on the 13 meshes of docs/design.md §8 it gave a lower or equal CD-L2 than
        // unique volume < 10 % followed by the occupancy-IoU budget of 0.002
        // on all 13 and a higher IoU on 10 (equal on 2; lamp 0.810 → 0.803)
        // (table_medium CD-L2 0.829 → 0.052, Duck 0.162 → 0.057), with 1–2.8×
        // the primitives (docs/benchmarks.md, the ablation). The
        // unique-volume rule (alone or before the evidence) removes real
        // parts covered mostly by their neighbours (spot 0.023 → 0.056).
        prune_unique_volume: 0.0,
        prune_iou_tolerance: None,
        prune_evidence: Some(0.0),
        canonicalize: true,
        init: Init::Moments,
        warm_growth: true,
        fit_past_border: true,
        single_precision: true,
        // Leftover regions of a few voxels grew 3–5 times over explained
        // voxels and were then rejected; two growths keep every part on the
        // 13 docs/design.md §8 meshes (plane CD-L2 0.210 → 0.096 ×10⁻³, ketchup 3.9 → 1.1 s).
        max_roi_growths: Some(2),
        max_active: Some(6000),
        // MP's mean-corner bound is why a turned ellipsoid came back as
        // three primitives (see `ScaleLimit::Mp`; tests/parsimony.rs).
        scale_limit: ScaleLimit::Reach,
        // Kept at MP's values although the small leftover regions they let
        // through cost most of the fit's time on simple meshes (ketchup: 3 of
        // 3.5 s): regions of ≥ ceil(N/5) voxels lost a cabinet part (CD-L2
        // 0.70 → 3.13 ×10⁻³), and a 1.5-voxel mask lost parts of plane, bench
        // and cabinet (13 docs/design.md §8 meshes, 100k points).
        ..FitOptions::MP
    };

    /// The preset of a mode.
    pub const fn for_mode(mode: FitMode) -> FitOptions {
        match mode {
            FitMode::Mp => FitOptions::MP,
            FitMode::Default => FitOptions::DEFAULT,
        }
    }

    /// Sets [`FitOptions::prune_unique_volume`].
    pub const fn with_prune_unique_volume(mut self, share: f64) -> Self {
        self.prune_unique_volume = share;
        self
    }
    /// Sets [`FitOptions::prune_iou_tolerance`].
    pub const fn with_prune_iou_tolerance(mut self, tolerance: Option<f64>) -> Self {
        self.prune_iou_tolerance = tolerance;
        self
    }
    /// Sets [`FitOptions::prune_evidence`].
    pub const fn with_prune_evidence(mut self, tolerance: Option<f64>) -> Self {
        self.prune_evidence = tolerance;
        self
    }
    /// Sets [`FitOptions::canonicalize`].
    pub const fn with_canonicalize(mut self, on: bool) -> Self {
        self.canonicalize = on;
        self
    }
    /// Sets [`FitOptions::sigma2_init`].
    pub const fn with_sigma2_init(mut self, init: Sigma2Init) -> Self {
        self.sigma2_init = init;
        self
    }
    /// Sets [`FitOptions::init`].
    pub const fn with_init(mut self, init: Init) -> Self {
        self.init = init;
        self
    }
    /// Sets [`FitOptions::max_active`].
    pub const fn with_max_active(mut self, cap: Option<usize>) -> Self {
        self.max_active = cap;
        self
    }
    /// Sets [`FitOptions::early_active`].
    pub const fn with_early_active(mut self, cap: Option<usize>) -> Self {
        self.early_active = cap;
        self
    }
    /// Sets [`FitOptions::max_roi_growths`].
    pub const fn with_max_roi_growths(mut self, n: Option<u32>) -> Self {
        self.max_roi_growths = n;
        self
    }
    /// Sets [`FitOptions::warm_growth`].
    pub const fn with_warm_growth(mut self, on: bool) -> Self {
        self.warm_growth = on;
        self
    }
    /// Sets [`FitOptions::distance`].
    pub const fn with_distance(mut self, distance: Distance) -> Self {
        self.distance = distance;
        self
    }
    /// Sets [`FitOptions::polish_iterations`].
    pub const fn with_polish_iterations(mut self, n: u32) -> Self {
        self.polish_iterations = n;
        self
    }
    /// Sets [`FitOptions::lm_iterations`].
    pub const fn with_lm_iterations(mut self, n: u32) -> Self {
        self.lm_iterations = n;
        self
    }
    /// Sets [`FitOptions::max_em_iterations`].
    pub const fn with_max_em_iterations(mut self, n: u32) -> Self {
        self.max_em_iterations = n;
        self
    }
    /// Sets [`FitOptions::eps_max`].
    pub const fn with_eps_max(mut self, eps: f64) -> Self {
        self.eps_max = eps;
        self
    }
    /// Sets [`FitOptions::max_rounds`].
    pub const fn with_max_rounds(mut self, n: u32) -> Self {
        self.max_rounds = n;
        self
    }

    /// Sets one field by its name (as in [`FitOptions::metadata`], without
    /// `fit.`) from text: JSON (`5`, `0.01`, `null`, `true`,
    /// `{"truncation": 1.0}`), or a bare word for a string value (`taubin`).
    /// Then checks every value ([`FitOptions::validate`]).
    ///
    /// Errors: [`ErrorKind::Parameter`](crate::ErrorKind::Parameter) for an
    /// unknown name, a value of the wrong type or one out of range.
    pub fn with_setting(self, name: &str, value: &str) -> Result<Self> {
        let mut map = match serde_json::to_value(self) {
            Ok(serde_json::Value::Object(map)) => map,
            _ => return Err(Error::internal("fit settings do not serialize to an object")),
        };
        if name == "mode" || !map.contains_key(name) {
            let known: Vec<&str> = map.keys().map(String::as_str).filter(|k| *k != "mode").collect();
            return Err(Error::parameter(
                "setting",
                format!("unknown fit setting `{name}` (known: {})", known.join(", ")),
            ));
        }
        let parsed = serde_json::from_str(value).unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
        map.insert(name.to_string(), parsed);
        let out: FitOptions = serde_json::from_value(serde_json::Value::Object(map))
            .map_err(|e| Error::parameter("setting", format!("`{name}={value}`: {e}")))?;
        out.validate()?;
        Ok(out)
    }

    /// Checks every value: finite, in range.
    pub fn validate(&self) -> Result<()> {
        let pos = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::parameter(name, format!("{v} must be positive and finite")))
            }
        };
        let unit = |name: &'static str, v: f64, closed_hi: bool| {
            let ok = v.is_finite() && v >= 0.0 && if closed_hi { v <= 1.0 } else { v < 1.0 };
            if ok {
                Ok(())
            } else {
                Err(Error::parameter(name, format!("{v} must lie in [0, 1]")))
            }
        };
        unit("threshold_ratio", self.threshold_ratio, false)?;
        pos("threshold_ratio", self.threshold_ratio)?;
        pos("stop_ratio", self.stop_ratio)?;
        pos("padding_factor", self.padding_factor)?;
        pos("scale_init_ratio", self.scale_init_ratio)?;
        pos("eps_min", self.eps_min)?;
        pos("active_multiplier", self.active_multiplier)?;
        pos("tolerance", self.tolerance)?;
        pos("relative_tolerance", self.relative_tolerance)?;
        pos("switch_tolerance", self.switch_tolerance)?;
        pos("mask_range", self.mask_range)?;
        unit("outlier_prior", self.outlier_prior, false)?;
        unit("max_outside_ratio", self.max_outside_ratio, true)?;
        unit("prune_unique_volume", self.prune_unique_volume, false)?;
        if !(self.lm_gain_tolerance.is_finite() && (0.0..1.0).contains(&self.lm_gain_tolerance)) {
            return Err(Error::parameter("lm_gain_tolerance", "must lie in [0, 1)"));
        }
        if !(self.validity_margin.is_finite() && self.validity_margin >= 0.0) {
            return Err(Error::parameter("validity_margin", "must be ≥ 0 and finite"));
        }
        if !(self.eps_max.is_finite() && self.eps_max > self.eps_min && self.eps_max <= 4.0) {
            return Err(Error::parameter(
                "eps_max",
                format!("{} must lie in (eps_min, 4]", self.eps_max),
            ));
        }
        if self.threshold_levels == 0 {
            return Err(Error::parameter("threshold_levels", "at least one level"));
        }
        if self.min_region_divisor == 0 {
            return Err(Error::parameter("min_region_divisor", "must be ≥ 1"));
        }
        if self.max_em_iterations == 0 || self.lm_iterations == 0 || self.switch_lm_iterations == 0 {
            return Err(Error::parameter(
                "max_em_iterations",
                "EM and LM iterations must be ≥ 1",
            ));
        }
        if self.max_active.is_some_and(|m| m < 64) {
            return Err(Error::parameter("max_active", "at least 64 voxels"));
        }
        if self.early_active.is_some_and(|m| m < 64) {
            return Err(Error::parameter("early_active", "at least 64 voxels"));
        }
        if let Some(t) = self.prune_iou_tolerance {
            unit("prune_iou_tolerance", t, false)?;
        }
        if let Some(t) = self.prune_evidence {
            if !(t.is_finite() && t >= 0.0) {
                return Err(Error::parameter(
                    "prune_evidence",
                    format!("{t} must be ≥ 0 and finite"),
                ));
            }
        }
        if let Sigma2Init::Truncation(f) = self.sigma2_init {
            pos("sigma2_init", f)?;
        }
        Ok(())
    }

    /// The settings as `fit.*` metadata entries (key, value), sorted by key;
    /// strings are stored bare (`mp`), numbers, booleans and `null` as JSON text.
    pub fn metadata(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        if let Ok(serde_json::Value::Object(map)) = serde_json::to_value(self) {
            for (k, v) in map {
                let text = match v {
                    serde_json::Value::String(s) => s,
                    other => other.to_string(),
                };
                out.push((format!("fit.{k}"), text));
            }
        }
        out
    }
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions::DEFAULT
    }
}
