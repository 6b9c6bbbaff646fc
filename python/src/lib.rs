//! Python bindings of `prim` (PyO3): the `prim._prim` extension module that
//! `python/prim/__init__.py` re-exports.
//!
//! The bindings are glue: every computation is a call into the `prim`
//! library, so results are the CLI's. Long calls run with the GIL released
//! (`Python::detach`); library errors become the exception classes below,
//! carrying the same message and position as the CLI prints.

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use prim::fit::FitOptions;
use prim::format::{self, json, ReadOptions, Storage, WriteOptions};
use prim::import::{
    fidelity, import_mesh as lib_import_mesh, import_mesh_with_groups, stamp_source, ImportOptions, Stage,
};
use prim::io::{read_mesh, read_model, validate_file, write_model, FileFormat, MeshReadOptions};
use prim::metrics::{evaluate, tess_options_for, EvalOptions, EvalShape};
use prim::model::{Model, RawPrimitive, RecordStorage, TriMesh};
use prim::sdf::{compute_tsdf, TsdfOptions};
use prim::tess::{tessellate_labelled, TessOptions};
use prim::{Error, ErrorKind, Position};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict, PyList, PyString};

create_exception!(prim, PrimError, PyException, "Base class of every error prim raises.");
create_exception!(
    prim,
    IoError,
    PrimError,
    "The operating system refused a read or write."
);
create_exception!(prim, FormatError, PrimError, "The input's bytes or text are malformed.");
create_exception!(
    prim,
    ValidationError,
    PrimError,
    "The input parses but breaks validation rules."
);
create_exception!(
    prim,
    ParameterError,
    PrimError,
    "An argument or option is out of range."
);
create_exception!(
    prim,
    LimitsError,
    PrimError,
    "The input asks for more than the limits allow."
);
create_exception!(
    prim,
    UnsupportedError,
    PrimError,
    "The input uses something this build does not support."
);
create_exception!(
    prim,
    InternalError,
    PrimError,
    "A bug in prim (please report it with the input)."
);

/// A [`Position`] as a dict of the fields it knows (`path`, `byte`, `line`, `record`).
fn position_dict<'py>(py: Python<'py>, p: &Position) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    if let Some(path) = &p.path {
        d.set_item("path", path.display().to_string())?;
    }
    for (k, v) in [("byte", p.byte), ("line", p.line), ("record", p.record)] {
        if let Some(v) = v {
            d.set_item(k, v)?;
        }
    }
    Ok(d)
}

/// A finding as `{"position": {...}, "section": "§8.11", "message": "..."}`, as `prim validate --json`.
fn finding_dict<'py>(py: Python<'py>, f: &prim::Finding) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("position", position_dict(py, &f.position)?)?;
    d.set_item("section", f.section)?;
    d.set_item("message", &f.message)?;
    Ok(d)
}

/// The exception for a library error: the class by [`ErrorKind`], the
/// message its `Display`, and `kind`, `section`, `position`, `findings`
/// (validation) and `name` (parameter) as attributes.
fn to_py(e: Error) -> PyErr {
    let message = e.to_string();
    let err = match e.kind() {
        ErrorKind::Io { .. } => IoError::new_err(message),
        ErrorKind::Format { .. } => FormatError::new_err(message),
        ErrorKind::Validation(_) => ValidationError::new_err(message),
        ErrorKind::Parameter { .. } => ParameterError::new_err(message),
        ErrorKind::Limits { .. } => LimitsError::new_err(message),
        ErrorKind::Unsupported { .. } => UnsupportedError::new_err(message),
        _ => InternalError::new_err(message),
    };
    Python::attach(|py| {
        let set = || -> PyResult<()> {
            let v = err.value(py);
            v.setattr("kind", e.kind_name())?;
            v.setattr("section", e.section())?;
            let position = e.position().map(|p| position_dict(py, p)).transpose()?;
            v.setattr("position", position)?;
            let findings = PyList::empty(py);
            if let ErrorKind::Validation(r) = e.kind() {
                for f in &r.findings {
                    findings.append(finding_dict(py, f)?)?;
                }
            }
            v.setattr("findings", findings)?;
            let name = match e.kind() {
                ErrorKind::Parameter { name, .. } => Some(*name),
                _ => None,
            };
            v.setattr("name", name)?;
            Ok(())
        };
        // An attribute that cannot be set leaves the exception and its message intact.
        let _ = set();
    });
    err
}

/// `prim::Result` → `PyResult` through [`to_py`].
trait OrRaise<T> {
    fn or_raise(self) -> PyResult<T>;
}

impl<T> OrRaise<T> for prim::Result<T> {
    fn or_raise(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

fn parameter(name: &'static str, message: impl Into<String>) -> PyErr {
    to_py(Error::parameter(name, message))
}

/// A record storage by its name (`plain`, `deflate`, `f16`, `quantized`).
fn record_storage(name: &str) -> PyResult<RecordStorage> {
    RecordStorage::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = RecordStorage::ALL.iter().map(|s| s.name()).collect();
        parameter("records", format!("expected one of {}, got {name:?}", names.join(", ")))
    })
}

/// A write's storage: the named one, or the model's own for `None`.
fn storage(records: Option<&str>) -> PyResult<Storage> {
    records.map_or(Ok(Storage::AsModel), |name| record_storage(name).map(Storage::Use))
}

/// `numpy.require(obj, dtype, ["C", "A"])`: a C-contiguous, aligned array of
/// `dtype`, without a copy when `obj` already is one (a field of a packed
/// structured array is not aligned).
fn contiguous<'py>(obj: &Bound<'py, PyAny>, dtype: &str) -> PyResult<Bound<'py, PyAny>> {
    let np = obj.py().import("numpy")?;
    np.call_method1("require", (obj, dtype, ["C", "A"]))
}

/// An (N, 3) array of any real dtype as points.
fn points3<T: numpy::Element + Copy>(obj: &Bound<'_, PyAny>, dtype: &str, name: &'static str) -> PyResult<Vec<[T; 3]>> {
    let arr = contiguous(obj, dtype)?;
    let arr: PyReadonlyArray2<T> = arr
        .extract()
        .map_err(|_| parameter(name, "expected an array of shape (N, 3)"))?;
    if arr.shape()[1] != 3 {
        return Err(parameter(name, format!("expected shape (N, 3), got {:?}", arr.shape())));
    }
    let flat = arr.as_slice().map_err(|e| parameter(name, e.to_string()))?;
    Ok(flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// A mesh from (V, 3) vertices and (F, 3) integer faces.
fn mesh_from_arrays(vertices: &Bound<'_, PyAny>, faces: &Bound<'_, PyAny>) -> PyResult<TriMesh> {
    let positions = points3::<f32>(vertices, "float32", "vertices")?;
    let kind: String = faces
        .py()
        .import("numpy")?
        .call_method1("asarray", (faces,))?
        .getattr("dtype")?
        .getattr("kind")?
        .extract()?;
    if kind != "i" && kind != "u" {
        return Err(parameter(
            "faces",
            format!("expected integer indices, got dtype kind {kind:?}"),
        ));
    }
    let faces = points3::<i64>(faces, "int64", "faces")?;
    let triangles = faces
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let mut out = [0u32; 3];
            for (o, &v) in out.iter_mut().zip(t) {
                *o = u32::try_from(v).map_err(|_| {
                    to_py(Error::format(
                        Position::record(i as u64, None),
                        None,
                        format!("triangle {i} {t:?} has an index outside 0..2³²"),
                    ))
                })?;
            }
            Ok(out)
        })
        .collect::<PyResult<Vec<_>>>()?;
    TriMesh::new(positions, triangles).or_raise()
}

/// A flat `Vec<[T; 3]>` as an (N, 3) array, without copying.
fn array_n3<'py, T: numpy::Element>(py: Python<'py>, v: Vec<[T; 3]>) -> PyResult<Bound<'py, PyAny>> {
    let n = v.len();
    Ok(PyArray1::from_vec(py, v.into_flattened()).reshape([n, 3])?.into_any())
}

/// `str` or `os.PathLike` → path.
fn path_arg(obj: &Bound<'_, PyAny>) -> PyResult<Option<PathBuf>> {
    if obj.is_instance_of::<PyString>() || obj.hasattr("__fspath__")? {
        Ok(Some(obj.extract::<PathBuf>()?))
    } else {
        Ok(None)
    }
}

/// The structured dtype of [`Model::primitives`]: one packed 46-byte row per
/// primitive, the fields of a spec §4 record and the primitive's role
/// (`negative`: subtracted from the solid, spec §7.5).
fn primitive_dtype<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
    let fields = vec![
        ("type", "u1", None),
        ("size", "<f4", Some((3,))),
        ("eps", "<f4", Some((2,))),
        ("translation", "<f4", Some((3,))),
        ("rotation", "<f4", Some((3,))),
        ("negative", "?", None),
    ];
    let list = PyList::empty(py);
    for (name, ty, shape) in fields {
        match shape {
            Some(s) => list.append((name, ty, s))?,
            None => list.append((name, ty))?,
        }
    }
    py.import("numpy")?.call_method1("dtype", (list,))
}

const ROW_BYTES: usize = 1 + 11 * 4 + 1;

/// A `.prim` document: primitives, optional names, metadata and record storage.
///
/// Immutable: build a new one with `Model.from_arrays`.
#[pyclass(module = "prim", name = "Model", frozen, eq)]
#[derive(PartialEq)]
struct PyModel {
    inner: Model,
}

#[pymethods]
impl PyModel {
    /// Builds a model from per-primitive arrays (or from one structured array
    /// as `Model.primitives` returns), validating every record.
    #[staticmethod]
    #[pyo3(signature = (r#type, size=None, eps=None, translation=None, rotation=None, *, negative=None, names=None, metadata=None, records="plain"))]
    #[allow(clippy::too_many_arguments)]
    fn from_arrays<'py>(
        py: Python<'py>,
        r#type: &Bound<'py, PyAny>,
        size: Option<&Bound<'py, PyAny>>,
        eps: Option<&Bound<'py, PyAny>>,
        translation: Option<&Bound<'py, PyAny>>,
        rotation: Option<&Bound<'py, PyAny>>,
        negative: Option<&Bound<'py, PyAny>>,
        names: Option<Vec<Option<String>>>,
        metadata: Option<std::collections::BTreeMap<String, String>>,
        records: &str,
    ) -> PyResult<PyModel> {
        let structured = r#type.hasattr("dtype")? && !r#type.getattr("dtype")?.getattr("names")?.is_none();
        let field = |given: Option<&Bound<'py, PyAny>>, name: &str| -> PyResult<Bound<'py, PyAny>> {
            match (given, structured) {
                (Some(g), false) => Ok(g.clone()),
                (None, true) => r#type.get_item(name),
                _ => Err(PyTypeError::new_err(
                    "give either one structured array or the five arrays type, size, eps, translation, rotation",
                )),
            }
        };
        let kinds_obj = if structured {
            r#type.get_item("type")?
        } else {
            r#type.clone()
        };
        let kinds = contiguous(&kinds_obj, "int64")?;
        let kinds: PyReadonlyArray1<i64> = kinds
            .extract()
            .map_err(|_| parameter("type", "expected a 1-D array of type codes"))?;
        let kinds = kinds.as_slice().map_err(|e| parameter("type", e.to_string()))?.to_vec();
        let size = points3::<f32>(&field(size, "size")?, "float32", "size")?;
        let rotation = points3::<f32>(&field(rotation, "rotation")?, "float32", "rotation")?;
        let translation = points3::<f32>(&field(translation, "translation")?, "float32", "translation")?;
        let eps_arr = contiguous(&field(eps, "eps")?, "float32")?;
        let eps_arr: PyReadonlyArray2<f32> = eps_arr
            .extract()
            .map_err(|_| parameter("eps", "expected an array of shape (N, 2)"))?;
        if eps_arr.shape()[1] != 2 {
            return Err(parameter(
                "eps",
                format!("expected shape (N, 2), got {:?}", eps_arr.shape()),
            ));
        }
        let eps: Vec<[f32; 2]> = eps_arr
            .as_slice()
            .map_err(|e| parameter("eps", e.to_string()))?
            .chunks_exact(2)
            .map(|c| [c[0], c[1]])
            .collect();
        let n = kinds.len();
        for (name, len) in [
            ("size", size.len()),
            ("eps", eps.len()),
            ("translation", translation.len()),
            ("rotation", rotation.len()),
        ] {
            if len != n {
                return Err(parameter(
                    "primitives",
                    format!("{name} has {len} rows but type has {n}"),
                ));
            }
        }
        let raws: Vec<RawPrimitive> = (0..n)
            .map(|i| RawPrimitive {
                // A code past u8 is an unknown type: validation reports it at its record.
                type_code: u8::try_from(kinds[i]).unwrap_or(u8::MAX),
                size: size[i],
                eps: eps[i],
                translation: translation[i],
                rotation: rotation[i],
            })
            .collect();
        let mut model = py.detach(|| Model::from_raw(&raws)).or_raise()?;
        // The role column: given, or the structured array's `negative` field
        // when it has one (an array without it is all positive).
        let has_field = structured && r#type.getattr("dtype")?.getattr("names")?.contains("negative")?;
        let negative = match (negative, has_field) {
            (Some(g), _) => Some(g.clone()),
            (None, true) => Some(r#type.get_item("negative")?),
            (None, false) => None,
        };
        if let Some(negative) = negative {
            let flags = contiguous(&negative, "bool")?;
            let flags: PyReadonlyArray1<bool> = flags
                .extract()
                .map_err(|_| parameter("negative", "expected a 1-D array of booleans"))?;
            let flags = flags.as_slice().map_err(|e| parameter("negative", e.to_string()))?;
            if flags.len() != n {
                return Err(parameter(
                    "primitives",
                    format!("negative has {} rows but type has {n}", flags.len()),
                ));
            }
            for (i, &f) in flags.iter().enumerate() {
                if f {
                    model.set_negative(i, true).or_raise()?;
                }
            }
        }
        if let Some(names) = names {
            if names.len() != n {
                return Err(parameter("names", format!("{} names for {n} primitives", names.len())));
            }
            for (i, name) in names.into_iter().enumerate() {
                if let Some(name) = name {
                    model.set_name(i, name).or_raise()?;
                }
            }
        }
        for (k, v) in metadata.unwrap_or_default() {
            model.set_metadata(k, v).or_raise()?;
        }
        if let Storage::Use(s) = storage(Some(records))? {
            model.set_storage(s);
        }
        Ok(PyModel { inner: model })
    }

    /// The primitives as a structured NumPy array (a copy), one row per
    /// primitive: `type` (uint8 code), `size` (3 float32), `eps` (2),
    /// `translation` (3), `rotation` (3, radians, R = Rz·Ry·Rx).
    #[getter]
    fn primitives<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut bytes = Vec::new();
        for (p, negative) in self.inner.primitives().iter().zip(self.inner.negatives()) {
            bytes.push(p.kind().code());
            for v in p
                .size()
                .iter()
                .chain(&p.eps())
                .chain(&p.translation())
                .chain(&p.rotation())
            {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
            bytes.push(u8::from(negative));
        }
        debug_assert_eq!(bytes.len(), ROW_BYTES * self.inner.len());
        let buffer = PyByteArray::new(py, &bytes);
        py.import("numpy")?
            .call_method1("frombuffer", (buffer, primitive_dtype(py)?))
    }

    /// The metadata as a dict of str → str (a copy), keys in canonical order.
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in self.inner.metadata() {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// The per-primitive names (`None` where a primitive has none).
    #[getter]
    fn names(&self) -> Vec<Option<String>> {
        self.inner.names().map(|n| n.map(str::to_string)).collect()
    }

    /// The record storage the model was read with or will be written with:
    /// `plain`, `deflate` or `f16`.
    #[getter]
    fn records(&self) -> &'static str {
        self.inner.storage().name()
    }

    /// The conservative world bounding box `(lo, hi)` (spec §5.5), or `None` when empty.
    fn bounding_box(&self) -> Option<([f64; 3], [f64; 3])> {
        self.inner.bounding_box()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "<prim.Model: {} primitive(s): {}; {} metadata entries, records {}>",
            self.inner.len(),
            prim::import::describe_counts(&self.inner.count_by_type()),
            self.inner.metadata().len(),
            self.inner.storage().name()
        )
    }

    /// The `.prim` bytes (`records`: `plain`, `deflate`, `f16`, or `None`
    /// for the model's own storage).
    #[pyo3(signature = (records=None))]
    fn to_bytes<'py>(&self, py: Python<'py>, records: Option<&str>) -> PyResult<Bound<'py, PyBytes>> {
        let opts = WriteOptions::DEFAULT.with_storage(storage(records)?);
        let bytes = py.detach(|| format::to_vec(&self.inner, &opts)).or_raise()?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// The lossless `.prim.json` text (spec §11).
    fn to_json(&self) -> String {
        json::to_string(&self.inner)
    }

    /// Writes a `.prim` or `.prim.json` file (by extension), atomically.
    #[pyo3(signature = (path, records=None))]
    fn write(&self, py: Python<'_>, path: PathBuf, records: Option<&str>) -> PyResult<()> {
        let opts = WriteOptions::DEFAULT.with_storage(storage(records)?);
        py.detach(|| write_model(&path, &self.inner, &opts)).or_raise()
    }

    /// Tessellates every primitive (as `prim export`): returns `(vertices`
    /// float32 (V, 3), `faces` uint32 (F, 3) counter-clockwise from outside,
    /// `primitive_ids` uint32 (F,)). `merge=True` merges each primitive's
    /// vertices that share a position (closed 2-manifolds by index).
    #[pyo3(signature = (segments=TessOptions::DEFAULT_SEGMENTS, tolerance=None, merge=false))]
    fn tessellate<'py>(
        &self,
        py: Python<'py>,
        segments: u32,
        tolerance: Option<f64>,
        merge: bool,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let opts = TessOptions::DEFAULT.with_segments(segments).with_tolerance(tolerance);
        let mesh = py
            .detach(|| tessellate_labelled(self.inner.primitives(), &opts, merge))
            .or_raise()?;
        Ok((
            array_n3(py, mesh.positions)?,
            array_n3(py, mesh.triangles)?,
            PyArray1::from_vec(py, mesh.primitive_ids).into_any(),
        ))
    }

    /// The tessellation as a `trimesh.Trimesh` (`process=False`), with
    /// `face_attributes["primitive_id"]`. Needs `trimesh`.
    #[pyo3(signature = (segments=TessOptions::DEFAULT_SEGMENTS, tolerance=None, merge=true))]
    fn to_trimesh<'py>(
        &self,
        py: Python<'py>,
        segments: u32,
        tolerance: Option<f64>,
        merge: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let trimesh = py.import("trimesh")?;
        let (v, f, ids) = self.tessellate(py, segments, tolerance, merge)?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("vertices", v)?;
        kwargs.set_item("faces", f)?;
        kwargs.set_item("process", false)?;
        let attrs = PyDict::new(py);
        attrs.set_item("primitive_id", ids)?;
        kwargs.set_item("face_attributes", attrs)?;
        trimesh.getattr("Trimesh")?.call((), Some(&kwargs))
    }

    /// The exact inside test of the union at (N, 3) points: bool (N,),
    /// true where some primitive's gauge is below 1 (spec §5).
    fn inside<'py>(&self, py: Python<'py>, points: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let points = points3::<f64>(points, "float64", "points")?;
        let inside = py.detach(|| self.inner.contains_points(&points));
        Ok(PyArray1::from_vec(py, inside).into_any())
    }

    /// The union's signed radial distance at (N, 3) points: float64 (N,),
    /// negative inside (spec §5.6; exact for spheres, an upper bound of the
    /// Euclidean distance elsewhere; `inf` for an empty model).
    fn sdf<'py>(&self, py: Python<'py>, points: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let points = points3::<f64>(points, "float64", "points")?;
        let d = py.detach(|| self.inner.radial_distance_points(&points));
        Ok(PyArray1::from_vec(py, d).into_any())
    }
}

/// Reads a `.prim` / `.prim.json` file (by extension) or `.prim` / JSON bytes.
#[pyfunction]
fn read(py: Python<'_>, source: &Bound<'_, PyAny>) -> PyResult<PyModel> {
    let model = match path_arg(source)? {
        Some(path) => py.detach(|| read_model(&path)),
        None => {
            let bytes: Vec<u8> = source
                .extract()
                .map_err(|_| PyTypeError::new_err("read() takes a path or bytes"))?;
            py.detach(|| {
                if bytes.starts_with(&format::MAGIC) {
                    format::from_bytes(&bytes, &ReadOptions::DEFAULT)
                } else {
                    json::from_slice(&bytes, &ReadOptions::DEFAULT)
                }
            })
        }
    };
    Ok(PyModel {
        inner: model.or_raise()?,
    })
}

/// Checks a `.prim` / `.prim.json` file against every rule of spec §8, as
/// `prim validate --json`: the list of findings (empty means valid), each
/// `{"position": {...}, "section": "§8.11", "message": ...}`.
/// At most `max_findings` are listed (`prim validate --max-findings`).
#[pyfunction]
#[pyo3(signature = (path, *, max_findings=prim::Limits::DEFAULT.max_findings))]
fn validate<'py>(py: Python<'py>, path: PathBuf, max_findings: u64) -> PyResult<Bound<'py, PyList>> {
    let opts = ReadOptions::DEFAULT.with_limits(prim::Limits::DEFAULT.with_max_findings(max_findings));
    let report = py.detach(|| validate_file(&path, &opts)).or_raise()?;
    let list = PyList::empty(py);
    for f in &report.findings {
        let mut f = f.clone();
        f.position.path = None;
        list.append(finding_dict(py, &f)?)?;
    }
    Ok(list)
}

/// The keyword arguments of `import_mesh` / `import_file` that set import
/// options, each the CLI flag of the same name (`max_resolution` is
/// `--max-resolution`; `parts=False` is `--no-parts`, `hints=False`
/// `--no-hints`, `copies=False` `--no-copies`, `strays=False` `--no-strays`, `evidence_prune=False`
/// `--no-evidence-prune`, `union_refit=False` `--no-union-refit`).
const IMPORT_KEYWORDS: [&str; 16] = [
    "resolution",
    "max_resolution",
    "parts",
    "hints",
    "copies",
    "mode",
    "fit_set",
    "raw",
    "max_primitives",
    "prune_after_match",
    "evidence_tolerance",
    "evidence_prune",
    "merge_tolerance",
    "strays",
    "union_refit",
    "prune_in_fit",
];

/// Extracts keyword `key` of `kwargs` (`None` when absent or `None`), with a
/// [`ParameterError`] naming it when its type is wrong.
fn keyword<'py, T: FromPyObjectOwned<'py>>(kwargs: &Bound<'py, PyDict>, key: &'static str) -> PyResult<Option<T>> {
    match kwargs.get_item(key)? {
        Some(v) if !v.is_none() => v
            .extract::<T>()
            .map(Some)
            .map_err(|e| parameter(key, Into::<PyErr>::into(e).to_string())),
        _ => Ok(None),
    }
}

/// The import options of the keyword arguments, built as `prim import`
/// builds them from its flags (so the same settings give the same bytes),
/// and checked as the CLI checks them.
fn import_options(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<ImportOptions> {
    let empty = PyDict::new(py);
    let kwargs = kwargs.unwrap_or(&empty);
    for key in kwargs.keys() {
        let key: String = key.extract()?;
        if !IMPORT_KEYWORDS.contains(&key.as_str()) {
            return Err(PyTypeError::new_err(format!(
                "unexpected keyword argument {key:?} (import options: {})",
                IMPORT_KEYWORDS.join(", ")
            )));
        }
    }
    let mut options = ImportOptions::DEFAULT;
    let resolution: Option<usize> = keyword(kwargs, "resolution")?;
    let max_resolution: Option<usize> = keyword(kwargs, "max_resolution")?;
    match (resolution, max_resolution) {
        (Some(_), Some(_)) => {
            return Err(parameter(
                "max_resolution",
                "give resolution (one grid size) or max_resolution (the cap of the adaptive one), not both",
            ))
        }
        (Some(n), None) => {
            options.tsdf = options.tsdf.with_resolution(n);
            options.max_resolution = None;
        }
        (None, cap) => options.max_resolution = cap.or(ImportOptions::DEFAULT.max_resolution),
    }
    options.split_parts = keyword(kwargs, "parts")?.unwrap_or(true);
    options.hints = keyword(kwargs, "hints")?.unwrap_or(true);
    options.copies = keyword(kwargs, "copies")?.unwrap_or(true);
    options.fit = match keyword::<String>(kwargs, "mode")?.as_deref() {
        None | Some("default") => FitOptions::DEFAULT,
        Some("mp") => FitOptions::MP,
        Some(other) => return Err(parameter("mode", format!("expected default or mp, got {other:?}"))),
    };
    if let Some(settings) = keyword::<Bound<'_, PyDict>>(kwargs, "fit_set")? {
        let dumps = py.import("json")?.getattr("dumps")?;
        for (name, value) in settings.iter() {
            let name: String = name.extract()?;
            // Values are JSON or a bare word, as `--fit-set NAME=VALUE`.
            let text: String = if value.is_instance_of::<PyString>() {
                value.extract()?
            } else if value.is_none() {
                "null".to_string()
            } else {
                dumps.call1((value,))?.extract()?
            };
            options.fit = options.fit.with_setting(name.trim(), text.trim()).or_raise()?;
        }
    }
    options.raw = keyword(kwargs, "raw")?.unwrap_or(false);
    options.max_primitives = keyword(kwargs, "max_primitives")?;
    if options.max_primitives == Some(0) {
        return Err(parameter("max_primitives", "must be at least 1"));
    }
    let share = |key: &'static str, value: f64, below_one: bool| -> PyResult<f64> {
        let ok = value.is_finite() && value >= 0.0 && (!below_one || value < 1.0);
        let range = if below_one { "in [0, 1)" } else { "≥ 0" };
        ok.then_some(value)
            .ok_or_else(|| parameter(key, format!("must be {range}, got {value}")))
    };
    if let Some(v) = keyword(kwargs, "prune_after_match")? {
        options.prune_after_match = share("prune_after_match", v, true)?;
    }
    let tolerance =
        keyword(kwargs, "evidence_tolerance")?.unwrap_or(ImportOptions::DEFAULT.prune_by_evidence.unwrap_or(0.0));
    let tolerance = share("evidence_tolerance", tolerance, false)?;
    options.prune_by_evidence = keyword(kwargs, "evidence_prune")?.unwrap_or(true).then_some(tolerance);
    if let Some(v) = keyword(kwargs, "merge_tolerance")? {
        options.merge_tolerance = Some(share("merge_tolerance", v, false)?);
    }
    if !keyword(kwargs, "strays")?.unwrap_or(true) {
        options.strays = None;
    }
    options.refine_union = keyword(kwargs, "union_refit")?.unwrap_or(true);
    options.prune_in_fit = keyword(kwargs, "prune_in_fit")?.unwrap_or(false);
    Ok(options)
}

/// Calls a Python progress callback `(stage, done, total)` at most every
/// 0.1 s (and at each stage's end), with the GIL re-acquired; the first
/// exception it raises is kept and raised when the import returns.
struct Progress {
    callback: Option<Py<PyAny>>,
    last: Mutex<Option<Instant>>,
    error: Mutex<Option<PyErr>>,
}

impl Progress {
    const INTERVAL: Duration = Duration::from_millis(100);

    fn new(callback: Option<Py<PyAny>>) -> Progress {
        Progress {
            callback,
            last: Mutex::new(None),
            error: Mutex::new(None),
        }
    }

    fn report(&self, stage: Stage, done: usize, total: usize) {
        let Some(cb) = &self.callback else { return };
        {
            let Ok(mut last) = self.last.lock() else { return };
            let due = last.is_none_or(|t| t.elapsed() >= Self::INTERVAL);
            if !(due || done >= total) {
                return;
            }
            *last = Some(Instant::now());
        }
        let name = match stage {
            Stage::Tsdf => "tsdf",
            Stage::Fit => "fit",
            Stage::Match => "match",
        };
        Python::attach(|py| {
            let result = py
                .check_signals()
                .and_then(|()| cb.call1(py, (name, done, total)).map(drop));
            if let Err(e) = result {
                if let Ok(mut slot) = self.error.lock() {
                    slot.get_or_insert(e);
                }
            }
        });
    }

    fn finish(self) -> PyResult<()> {
        match self.error.into_inner() {
            Ok(Some(e)) => Err(e),
            _ => Ok(()),
        }
    }
}

/// Imports a mesh given as arrays: parts, a TSDF per part, superquadric fit,
/// nine-type match (as `prim import`, whose flags are the keyword arguments
/// in `options`, see [`IMPORT_KEYWORDS`]).
#[pyfunction]
#[pyo3(signature = (vertices, faces, *, progress=None, **options))]
fn import_mesh(
    py: Python<'_>,
    vertices: &Bound<'_, PyAny>,
    faces: &Bound<'_, PyAny>,
    progress: Option<Py<PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyModel> {
    let mesh = mesh_from_arrays(vertices, faces)?;
    let options = import_options(py, options)?;
    let progress = Progress::new(progress);
    let result = py.detach(|| lib_import_mesh(&mesh, &options, &|s, d, t| progress.report(s, d, t)));
    progress.finish()?;
    Ok(PyModel {
        inner: result.or_raise()?.model,
    })
}

/// Imports a mesh file as `prim import FILE -o OUT.prim` does, with the same
/// `source.*` (and with `eval=True`, `fidelity.*`) metadata, so
/// `model.to_bytes()` equals the CLI's output file byte for byte. Writes
/// `output` too when given. `compress=True` is the CLI's `--compress`
/// (`records="deflate"`); `records` picks any storage.
#[pyfunction]
#[pyo3(signature = (path, *, output=None, eval=false, compress=false, records=None, progress=None, **options))]
#[allow(clippy::too_many_arguments)]
fn import_file(
    py: Python<'_>,
    path: PathBuf,
    output: Option<PathBuf>,
    eval: bool,
    compress: bool,
    records: Option<&str>,
    progress: Option<Py<PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyModel> {
    let options = import_options(py, options)?;
    let storage = match (records, compress) {
        (None, compress) => {
            if compress {
                RecordStorage::Deflate
            } else {
                RecordStorage::Plain
            }
        }
        (Some(name), false) => record_storage(name)?,
        (Some(_), true) => return Err(parameter("records", "give compress=True or records=..., not both")),
    };
    let progress = Progress::new(progress);
    let result = py.detach(|| -> prim::Result<Model> {
        let read = read_mesh(&path, &MeshReadOptions::DEFAULT)?;
        let bytes = prim::io::read_input(&path, &prim::Limits::DEFAULT)?;
        // The file's objects and nodes are hints, as for `prim import`.
        let mut model =
            import_mesh_with_groups(&read.mesh, &read.groups, &options, &|s, d, t| progress.report(s, d, t))
                .map_err(|e| e.with_path(&path))?
                .model;
        stamp_source(&mut model, &path, &bytes, read.mesh.triangle_count())?;
        // As the CLI: nothing to measure in an empty model (the file is the same as without eval).
        if eval && !model.is_empty() {
            let (_, entries) = fidelity(&model, &read.mesh, &EvalOptions::DEFAULT)?;
            for (k, v) in entries {
                model.set_metadata(k, v)?;
            }
        }
        model.set_storage(storage);
        if let Some(out) = &output {
            write_model(out, &model, &WriteOptions::DEFAULT)?;
        }
        Ok(model)
    });
    progress.finish()?;
    Ok(PyModel {
        inner: result.or_raise()?,
    })
}

/// A candidate or reference of `eval`: a path (`.prim` / `.prim.json` or a
/// mesh file) or a `Model`'s primitives.
enum EvalSource {
    Path(PathBuf),
    Model(Model),
}

/// The evaluation shape of a model's solid (positives minus negatives), as
/// `prim eval` samples a `.prim`.
fn solid_shape(model: &Model) -> prim::Result<EvalShape<'static>> {
    EvalShape::from_solid(model.solid(), &tess_options_for(model.primitives()))
}

impl EvalSource {
    fn from_py(obj: &Bound<'_, PyAny>, name: &'static str) -> PyResult<EvalSource> {
        if let Ok(model) = obj.cast::<PyModel>() {
            return Ok(EvalSource::Model(model.get().inner.clone()));
        }
        match path_arg(obj)? {
            Some(path) => Ok(EvalSource::Path(path)),
            None => Err(PyTypeError::new_err(format!("{name} must be a path or a prim.Model"))),
        }
    }

    fn path(&self) -> Option<String> {
        match self {
            EvalSource::Path(p) => Some(p.display().to_string()),
            EvalSource::Model(_) => None,
        }
    }

    fn load(&self) -> prim::Result<EvalShape<'static>> {
        match self {
            // As `prim eval`: a `.prim` / `.prim.json` by its solid, anything else as a mesh.
            EvalSource::Path(path) => match FileFormat::from_path(path) {
                Some(f) if f.is_prim() => solid_shape(&read_model(path)?).map_err(|e| e.with_path(path)),
                _ => EvalShape::from_mesh(read_mesh(path, &MeshReadOptions::DEFAULT)?.mesh)
                    .map_err(|e| e.with_path(path)),
            },
            EvalSource::Model(model) => solid_shape(model),
        }
    }
}

/// Compares a candidate with a reference (paths or `Model`s) with the
/// `prim eval` conventions: the dict `prim eval --json` prints (without
/// `checks`), figures in the reference's frame.
#[pyfunction]
#[pyo3(signature = (candidate, reference, *, points=EvalOptions::DEFAULT_POINTS, seed=EvalOptions::DEFAULT_SEED,
    tau=EvalOptions::DEFAULT_TAUS.to_vec(), iou_points=EvalOptions::DEFAULT_IOU_POINTS, concatenated=false))]
// One argument per `prim eval` flag: the Python signature is the list.
#[allow(clippy::too_many_arguments)]
fn eval<'py>(
    py: Python<'py>,
    candidate: &Bound<'py, PyAny>,
    reference: &Bound<'py, PyAny>,
    points: usize,
    seed: u64,
    tau: Vec<f64>,
    iou_points: usize,
    concatenated: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let opts = EvalOptions::DEFAULT
        .with_points(points)
        .with_seed(seed)
        .with_iou_points(iou_points)
        .with_concatenated(concatenated)
        .with_taus(tau);
    opts.validate().or_raise()?;
    let cand = EvalSource::from_py(candidate, "candidate")?;
    let refr = EvalSource::from_py(reference, "reference")?;
    let report = py.detach(|| evaluate(&cand.load()?, &refr.load()?, &opts)).or_raise()?;
    let text = serde_json::to_string(&report).map_err(|e| to_py(Error::internal(e.to_string())))?;
    let out = py.import("json")?.call_method1("loads", (text,))?;
    out.set_item("candidate", cand.path())?;
    out.set_item("reference", refr.path())?;
    Ok(out)
}

/// Samples the truncated signed distance of a mesh given as arrays, as `prim
/// tsdf`: returns `(grid` float32 (N, N, N) indexed `[ix, iy, iz]` on
/// linspace(-1, 1, N) per axis, negative inside, `normalization` dict with
/// `centre`, `scale` (normalized = (input - centre) * scale), `spacing` and
/// `truncation` (normalized units)).
#[pyfunction]
#[pyo3(signature = (vertices, faces, resolution=TsdfOptions::DEFAULT_RESOLUTION, truncation=TsdfOptions::DEFAULT_TRUNCATION_VOXELS))]
fn tsdf<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    resolution: usize,
    truncation: f64,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
    let mesh = mesh_from_arrays(vertices, faces)?;
    let opts = TsdfOptions::DEFAULT
        .with_resolution(resolution)
        .with_truncation_voxels(truncation);
    let grid = py.detach(|| compute_tsdf(&mesh, &opts)).or_raise()?;
    let n = grid.n();
    let norm = grid.normalization();
    let info = PyDict::new(py);
    info.set_item("centre", norm.centre)?;
    info.set_item("scale", norm.scale)?;
    info.set_item("spacing", grid.spacing())?;
    info.set_item("truncation", grid.truncation())?;
    let values = grid.values().to_vec();
    let array = PyArray1::from_vec(py, values).reshape([n, n, n])?.into_any();
    Ok((array, info))
}

/// The names of the type codes 0–9 (`TYPE_NAMES[code]`).
fn type_names() -> Vec<&'static str> {
    prim::model::type_names().to_vec()
}

#[pymodule]
fn _prim(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<PyModel>()?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(import_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(import_file, m)?)?;
    m.add_function(wrap_pyfunction!(eval, m)?)?;
    m.add_function(wrap_pyfunction!(tsdf, m)?)?;
    m.add("TYPE_NAMES", type_names())?;
    m.add("PRIMITIVE_DTYPE", primitive_dtype(py)?)?;
    m.add("FORMAT_VERSION", (format::VERSION_MAJOR, format::VERSION_MINOR))?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    for (name, class) in [
        ("PrimError", py.get_type::<PrimError>()),
        ("IoError", py.get_type::<IoError>()),
        ("FormatError", py.get_type::<FormatError>()),
        ("ValidationError", py.get_type::<ValidationError>()),
        ("ParameterError", py.get_type::<ParameterError>()),
        ("LimitsError", py.get_type::<LimitsError>()),
        ("UnsupportedError", py.get_type::<UnsupportedError>()),
        ("InternalError", py.get_type::<InternalError>()),
    ] {
        m.add(name, class)?;
    }
    Ok(())
}
