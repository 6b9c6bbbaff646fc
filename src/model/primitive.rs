//! The primitive record as a validated value: type, size, shape exponents and pose.
//!
//! spec §4 (record fields), §5 (the shapes), §6 (pose), §8.10–§8.14 (value rules).

use crate::error::{Error, Position, Report, Result};

/// Smallest shape exponent a file may store (spec §8.12).
pub const EPS_MIN: f32 = 0.001;
/// Largest shape exponent a file may store (spec §8.12).
pub const EPS_MAX: f32 = 8.0;
/// Lower end of the Ellipse / Round class interval `[0.5, 2]` (spec §5.1).
pub const CLASS_LOW: f32 = 0.5;
/// Upper end of the Ellipse / Round class interval `[0.5, 2]` (spec §5.1).
pub const CLASS_HIGH: f32 = 2.0;
/// Type code reserved for a future supertoroid (spec §4.2); never valid in v1.
pub const RESERVED_SUPERTOROID: u8 = 10;

/// The class of an exponent: which of the three intervals it lies in (spec §5.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ExponentClass {
    /// ε ∈ (0, 0.5): the exact max-norm (rectangle for ε2, prism for ε1).
    Low,
    /// ε ∈ [0.5, 2]: the superellipse formula, convex.
    Mid,
    /// ε ∈ (2, ∞): the superellipse formula, concave (star / pinched).
    High,
}

impl ExponentClass {
    /// The class of `eps` by the intervals (0, 0.5), [0.5, 2], (2, ∞).
    pub fn of(eps: f32) -> ExponentClass {
        if eps < CLASS_LOW {
            ExponentClass::Low
        } else if eps <= CLASS_HIGH {
            ExponentClass::Mid
        } else {
            ExponentClass::High
        }
    }
    /// The class index used in type codes: Low 0, Mid 1, High 2.
    pub fn index(self) -> u8 {
        match self {
            ExponentClass::Low => 0,
            ExponentClass::Mid => 1,
            ExponentClass::High => 2,
        }
    }
    /// Whether `eps` lies in this class's interval.
    pub fn contains(self, eps: f32) -> bool {
        ExponentClass::of(eps) == self
    }
}

/// The ten type codes of spec §4.2: the raw superquadric and the nine primitives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum PrimType {
    /// 0: raw superquadric (smooth formula with any ε).
    Superquadric = 0,
    /// 1: cuboid (Rect profile, Prism combination).
    Cuboid = 1,
    /// 2: superelliptic cylinder (Ellipse profile, Prism).
    SuperellipticCylinder = 2,
    /// 3: star prism (Star profile, Prism).
    StarPrism = 3,
    /// 4: rectangular dome (Rect profile, Round); a rectangular bipyramid at ε1 = 2.
    RectangularDome = 4,
    /// 5: superellipsoid (Ellipse profile, Round); ellipsoid at ε1 = ε2 = 1.
    Superellipsoid = 5,
    /// 6: round star (Star profile, Round).
    RoundStar = 6,
    /// 7: pinched rectangle (Rect profile, Star combination).
    PinchedRectangle = 7,
    /// 8: pinched ellipse (Ellipse profile, Star combination).
    PinchedEllipse = 8,
    /// 9: star (Star profile, Star combination).
    Star = 9,
}

impl PrimType {
    /// All ten codes in order.
    pub const ALL: [PrimType; 10] = [
        PrimType::Superquadric,
        PrimType::Cuboid,
        PrimType::SuperellipticCylinder,
        PrimType::StarPrism,
        PrimType::RectangularDome,
        PrimType::Superellipsoid,
        PrimType::RoundStar,
        PrimType::PinchedRectangle,
        PrimType::PinchedEllipse,
        PrimType::Star,
    ];

    /// The type for a code, or `None` for an unknown or reserved code.
    pub fn from_code(code: u8) -> Option<PrimType> {
        PrimType::ALL.get(code as usize).copied()
    }
    /// The type code (spec §4.2).
    pub fn code(self) -> u8 {
        self as u8
    }
    /// A stable lower-case name, used in JSON, node names and reports.
    pub fn name(self) -> &'static str {
        match self {
            PrimType::Superquadric => "superquadric",
            PrimType::Cuboid => "cuboid",
            PrimType::SuperellipticCylinder => "superelliptic_cylinder",
            PrimType::StarPrism => "star_prism",
            PrimType::RectangularDome => "rectangular_dome",
            PrimType::Superellipsoid => "superellipsoid",
            PrimType::RoundStar => "round_star",
            PrimType::PinchedRectangle => "pinched_rectangle",
            PrimType::PinchedEllipse => "pinched_ellipse",
            PrimType::Star => "star",
        }
    }
    /// The type whose [`PrimType::name`] is `name`.
    pub fn from_name(name: &str) -> Option<PrimType> {
        PrimType::ALL.iter().copied().find(|t| t.name() == name)
    }
    /// Classifies exponents into one of the nine types (codes 1–9), spec §5.3:
    /// code = 3·class(ε1) + class(ε2) + 1.
    pub fn classify(eps1: f32, eps2: f32) -> PrimType {
        let code = 3 * ExponentClass::of(eps1).index() + ExponentClass::of(eps2).index() + 1;
        PrimType::ALL[code as usize]
    }
    /// The classes (ε1 class, ε2 class) of a matched type, `None` for the raw superquadric.
    pub fn classes(self) -> Option<(ExponentClass, ExponentClass)> {
        let c = self.code();
        if c == 0 {
            return None;
        }
        let z = (c - 1) / 3;
        let xy = (c - 1) % 3;
        let class = |i| match i {
            0 => ExponentClass::Low,
            1 => ExponentClass::Mid,
            _ => ExponentClass::High,
        };
        Some((class(z), class(xy)))
    }
}

impl std::fmt::Display for PrimType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.code(), self.name())
    }
}

/// Which field of a record a finding is about, in record order (spec §4.1);
/// lets the format layer turn a finding into a byte offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    /// The type code byte.
    Type,
    /// `a`, `b`, `c` (index 0–2).
    Size(u8),
    /// `ε1`, `ε2` (index 0–1).
    Eps(u8),
    /// `tx`, `ty`, `tz` (index 0–2).
    Translation(u8),
    /// `rx`, `ry`, `rz` (index 0–2).
    Rotation(u8),
}

impl Field {
    /// Byte offset of the field inside a v1.0 record (spec §4.1).
    pub fn offset(self) -> u64 {
        match self {
            Field::Type => 0,
            Field::Size(i) => 1 + 4 * i as u64,
            Field::Eps(i) => 13 + 4 * i as u64,
            Field::Translation(i) => 21 + 4 * i as u64,
            Field::Rotation(i) => 33 + 4 * i as u64,
        }
    }
}

/// One rule broken by a record's values: the field, the spec §, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldFinding {
    /// The offending field.
    pub field: Field,
    /// The rule's section.
    pub section: &'static str,
    /// What is wrong.
    pub message: String,
}

/// The raw values of one record, before validation (spec §4.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawPrimitive {
    /// Type code (§4.2).
    pub type_code: u8,
    /// Semi-axes a, b, c (§4.3).
    pub size: [f32; 3],
    /// Shape exponents ε1, ε2 (§4.4).
    pub eps: [f32; 2],
    /// Translation tx, ty, tz (§4.5).
    pub translation: [f32; 3],
    /// Euler angles rx, ry, rz in radians, applied as Rz·Ry·Rx (§4.6, §6).
    pub rotation: [f32; 3],
}

impl RawPrimitive {
    /// Every value rule (spec §8.10–§8.14) this record breaks, in field order.
    pub fn findings(&self) -> Vec<FieldFinding> {
        let mut out = Vec::new();
        let mut push = |field, section, message: String| {
            out.push(FieldFinding {
                field,
                section,
                message,
            })
        };
        let kind = PrimType::from_code(self.type_code);
        if kind.is_none() {
            let why = if self.type_code == RESERVED_SUPERTOROID {
                "type code 10 is reserved for the supertoroid and not defined in v1".to_string()
            } else {
                format!("unknown type code {}", self.type_code)
            };
            push(Field::Type, "§8.14", why);
        }
        let floats = self
            .size
            .iter()
            .enumerate()
            .map(|(i, v)| (Field::Size(i as u8), *v))
            .chain(self.eps.iter().enumerate().map(|(i, v)| (Field::Eps(i as u8), *v)))
            .chain(
                self.translation
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (Field::Translation(i as u8), *v)),
            )
            .chain(
                self.rotation
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (Field::Rotation(i as u8), *v)),
            );
        for (field, v) in floats {
            if !v.is_finite() {
                push(field, "§8.10", format!("value {v} is not finite"));
            }
        }
        for (i, s) in self.size.iter().enumerate() {
            if s.is_finite() && *s <= 0.0 {
                push(Field::Size(i as u8), "§8.11", format!("semi-axis {s} is not positive"));
            }
        }
        for (i, e) in self.eps.iter().enumerate() {
            if !e.is_finite() {
                continue;
            }
            if !(EPS_MIN..=EPS_MAX).contains(e) {
                push(
                    Field::Eps(i as u8),
                    "§8.12",
                    format!("ε{} = {e} outside [{EPS_MIN}, {EPS_MAX}]", i + 1),
                );
            } else if let Some((c1, c2)) = kind.and_then(PrimType::classes) {
                let class = if i == 0 { c1 } else { c2 };
                if !class.contains(*e) {
                    push(
                        Field::Eps(i as u8),
                        "§8.13",
                        format!(
                            "ε{} = {e} is not in the {:?} interval that type {} requires",
                            i + 1,
                            class,
                            kind.map(|k| k.to_string()).unwrap_or_default()
                        ),
                    );
                }
            }
        }
        out
    }

    /// Validates the record's values (spec §8.10–§8.14).
    pub fn validate(&self) -> Result<Primitive> {
        let findings = self.findings();
        if findings.is_empty() {
            // The type code is known when there is no finding.
            let kind = PrimType::from_code(self.type_code).ok_or_else(|| Error::internal("type code"))?;
            Ok(Primitive { kind, raw: *self })
        } else {
            let mut report = Report::default();
            for f in findings {
                report.push(Position::default(), f.section, f.message);
            }
            Err(report.into())
        }
    }
}

/// A validated primitive: every value finite, semi-axes positive, exponents
/// within bounds and inside the intervals of its type (spec §8.10–§8.14).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    kind: PrimType,
    raw: RawPrimitive,
}

impl Primitive {
    /// Builds and validates a primitive. `rotation` is (rx, ry, rz) in radians,
    /// applied as R = Rz(rz)·Ry(ry)·Rx(rx) (spec §6).
    pub fn new(
        kind: PrimType,
        size: [f32; 3],
        eps: [f32; 2],
        translation: [f32; 3],
        rotation: [f32; 3],
    ) -> Result<Primitive> {
        RawPrimitive {
            type_code: kind.code(),
            size,
            eps,
            translation,
            rotation,
        }
        .validate()
    }
    /// The type.
    pub fn kind(&self) -> PrimType {
        self.kind
    }
    /// Semi-axes (a, b, c).
    pub fn size(&self) -> [f32; 3] {
        self.raw.size
    }
    /// Shape exponents (ε1, ε2).
    pub fn eps(&self) -> [f32; 2] {
        self.raw.eps
    }
    /// Translation T.
    pub fn translation(&self) -> [f32; 3] {
        self.raw.translation
    }
    /// Euler angles (rx, ry, rz), radians.
    pub fn rotation(&self) -> [f32; 3] {
        self.raw.rotation
    }
    /// The raw record values.
    pub fn raw(&self) -> RawPrimitive {
        self.raw
    }
    /// The pose of this primitive.
    pub fn pose(&self) -> crate::model::Pose {
        crate::model::Pose::new(self.raw.translation, self.raw.rotation)
    }
}
