"""Type stubs of the `prim._prim` extension module (re-exported by `prim`)."""

import os
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, TypedDict, Union, final

from typing_extensions import Unpack

import numpy as np
import numpy.typing as npt

PathLike = Union[str, "os.PathLike[str]"]
ArrayLike = npt.ArrayLike
ProgressCallback = Callable[[str, int, int], Any]
"""Called as ``progress(stage, done, total)``, stage one of ``"tsdf"``, ``"fit"``, ``"match"``."""

__version__: str
FORMAT_VERSION: Tuple[int, int]
"""The `.prim` format version this build writes, ``(major, minor)``."""
TYPE_NAMES: List[str]
"""``TYPE_NAMES[code]`` is the name of type code 0–9 (``"superquadric"``, ``"cuboid"``, ...)."""
PRIMITIVE_DTYPE: np.dtype
"""The structured dtype of :attr:`Model.primitives`: ``type`` u1, ``size`` 3×f4, ``eps`` 2×f4,
``translation`` 3×f4, ``rotation`` 3×f4 (radians, R = Rz·Ry·Rx), ``negative`` bool (subtracted
from the solid, spec §7.5)."""
RecordStorage = str
"""A record storage name: ``"plain"``, ``"deflate"``, ``"f16"`` or ``"quantized"`` (spec §7.1, §7.4, §7.6)."""

class PrimError(Exception):
    """Base class of every error prim raises.

    Attributes: ``kind`` (``"io"``, ``"format"``, ``"validation"``, ``"parameter"``, ``"limits"``,
    ``"unsupported"``, ``"internal"``), ``section`` (spec §, or None), ``position`` (dict with any
    of ``path``, ``byte``, ``line``, ``record``, or None), ``findings`` (list of finding dicts,
    for validation errors) and ``name`` (the offending parameter, for parameter errors).
    """

    kind: str
    section: Optional[str]
    position: Optional[Dict[str, Any]]
    findings: List[Dict[str, Any]]
    name: Optional[str]

class IoError(PrimError):
    """The operating system refused a read or write."""

class FormatError(PrimError):
    """The input's bytes or text are malformed (the file's fault)."""

class ValidationError(PrimError):
    """The input parses but breaks validation rules; ``findings`` lists every one."""

class ParameterError(PrimError):
    """An argument or option is out of range (the caller's fault)."""

class LimitsError(PrimError):
    """The input asks for more than the configured limits allow."""

class UnsupportedError(PrimError):
    """The input uses something this build does not support."""

class InternalError(PrimError):
    """A bug in prim (please report it with the input)."""

@final
class Model:
    """A `.prim` document: primitives, optional names, metadata and record storage. Immutable."""

    @staticmethod
    def from_arrays(
        type: ArrayLike,
        size: Optional[ArrayLike] = None,
        eps: Optional[ArrayLike] = None,
        translation: Optional[ArrayLike] = None,
        rotation: Optional[ArrayLike] = None,
        *,
        negative: Optional[ArrayLike] = None,
        names: Optional[Sequence[Optional[str]]] = None,
        metadata: Optional[Mapping[str, str]] = None,
        records: RecordStorage = "plain",
    ) -> "Model":
        """Builds a model from type codes (N,), size (N, 3), eps (N, 2), translation (N, 3) and
        rotation (N, 3), or from one structured array of :data:`PRIMITIVE_DTYPE` (its ``negative``
        field, when present, gives the roles). ``negative`` (N,) bool marks subtracted primitives
        (spec §7.5). Every record is validated (spec §8.10–§8.14); :class:`ValidationError` lists
        every finding by record."""
    @property
    def primitives(self) -> np.ndarray:
        """The primitives as a structured array of :data:`PRIMITIVE_DTYPE` (a copy)."""
    @property
    def metadata(self) -> Dict[str, str]:
        """The metadata (a copy), keys in canonical order."""
    @property
    def names(self) -> List[Optional[str]]:
        """Per-primitive names, None where a primitive has none."""
    @property
    def records(self) -> str:
        """The record storage: ``"plain"``, ``"deflate"``, ``"f16"`` or ``"quantized"``."""
    def bounding_box(self) -> Optional[Tuple[List[float], List[float]]]:
        """The conservative world bounding box ``(lo, hi)``, or None when empty."""
    def __len__(self) -> int: ...
    def __eq__(self, other: object, /) -> bool: ...
    def to_bytes(self, records: Optional[RecordStorage] = None) -> bytes:
        """The `.prim` bytes; ``records`` None keeps the model's storage."""
    def to_json(self) -> str:
        """The lossless `.prim.json` text (spec §11)."""
    def write(self, path: PathLike, records: Optional[RecordStorage] = None) -> None:
        """Writes `.prim` or `.prim.json` (by extension), atomically."""
    def tessellate(
        self, segments: int = 64, tolerance: Optional[float] = None, merge: bool = False
    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(vertices`` float32 (V, 3), ``faces`` uint32 (F, 3), ``primitive_ids`` uint32 (F,)).
        ``merge=True`` merges each primitive's vertices that share a position."""
    def to_trimesh(self, segments: int = 64, tolerance: Optional[float] = None, merge: bool = True) -> Any:
        """A ``trimesh.Trimesh`` with ``face_attributes["primitive_id"]`` (needs trimesh)."""
    def inside(self, points: ArrayLike) -> np.ndarray:
        """Exact inside test of the solid (positives minus negatives) at (N, 3) points: bool (N,)."""
    def sdf(self, points: ArrayLike) -> np.ndarray:
        """Signed radial distance of the solid at (N, 3) points: float64 (N,), negative inside;
        ``max(d+, -d-)`` over positives and negatives, its sign the exact inside test."""

def read(source: Union[PathLike, bytes, bytearray, memoryview]) -> Model:
    """Reads a `.prim` / `.prim.json` file (by extension) or `.prim` / JSON bytes."""

def validate(path: PathLike, *, max_findings: int = 1000) -> List[Dict[str, Any]]:
    """Every finding of spec §8 (empty means valid), as `prim validate --json`."""

class ImportOptions(TypedDict, total=False):
    """The keyword options of :func:`import_mesh` and :func:`import_file`: `prim import`'s flags
    (a name for type checkers only: the module has no such class at run time).

    Defaults: ``resolution`` None (each part's grid adapts, up to ``max_resolution`` 160; a
    number is ``--resolution``, one grid size, and excludes ``max_resolution``), ``parts`` True
    (False: ``--no-parts``), ``hints`` True (False: ``--no-hints``; the file's objects and nodes,
    :func:`import_file` only), ``copies`` True (False: ``--no-copies``; a part that is a translated
    copy of an earlier one is fitted instead of taking that part's fit, moved), ``mode`` ``"default"`` (or ``"mp"``), ``fit_set`` None
    (``--fit-set NAME=VALUE``), ``raw`` False, ``max_primitives`` None, ``prune_after_match``
    0.02 (in [0, 1)), ``evidence_tolerance`` 0.0, ``evidence_prune`` True (False:
    ``--no-evidence-prune``), ``merge_tolerance`` None (off), ``strays`` True (False:
    ``--no-strays``), ``union_refit`` True (False: ``--no-union-refit``), ``prune_in_fit`` False.
    """

    resolution: Optional[int]
    max_resolution: Optional[int]
    parts: bool
    hints: bool
    copies: bool
    mode: str
    fit_set: Optional[Mapping[str, Any]]
    raw: bool
    max_primitives: Optional[int]
    prune_after_match: float
    evidence_tolerance: float
    evidence_prune: bool
    merge_tolerance: Optional[float]
    strays: bool
    union_refit: bool
    prune_in_fit: bool

def import_mesh(
    vertices: ArrayLike,
    faces: ArrayLike,
    *,
    progress: Optional[ProgressCallback] = None,
    **options: Unpack[ImportOptions],
) -> Model:
    """Imports a mesh given as (V, 3) vertices and (F, 3) integer faces, as `prim import`
    with the flags of :class:`ImportOptions`."""

def import_file(
    path: PathLike,
    *,
    output: Optional[PathLike] = None,
    eval: bool = False,
    compress: bool = False,
    records: Optional[RecordStorage] = None,
    progress: Optional[ProgressCallback] = None,
    **options: Unpack[ImportOptions],
) -> Model:
    """Imports a mesh file exactly as `prim import FILE -o OUT.prim` (same bytes); the options
    are :func:`import_mesh`'s. ``compress=True`` is ``--compress`` (``records="deflate"``)."""

def eval(
    candidate: Union[PathLike, Model],
    reference: Union[PathLike, Model],
    *,
    points: int = 100000,
    seed: int = 0,
    tau: Sequence[float] = (0.01, 0.02, 0.05),
    iou_points: int = 100000,
    concatenated: bool = False,
) -> Dict[str, Any]:
    """The figures of `prim eval --json` (CD-L1, CD-L2 ×10³, F1 per τ, NC, IoU, conventions)."""

def tsdf(
    vertices: ArrayLike, faces: ArrayLike, resolution: int = 100, truncation: float = 1.2
) -> Tuple[np.ndarray, Dict[str, Any]]:
    """``(grid`` float32 (N, N, N) indexed [ix, iy, iz], ``normalization`` dict with ``centre``,
    ``scale``, ``spacing``, ``truncation``)."""
