"""prim: turn 3D meshes into a handful of parameterized primitives (.prim) and back.

The Python face of the `prim` Rust crate. Everything here calls the Rust
library, so results (bytes, figures, errors) are the `prim` CLI's.

>>> import prim
>>> model = prim.read("chair.prim")                      # doctest: +SKIP
>>> model.primitives["size"]                             # doctest: +SKIP
"""

from ._prim import (
    FORMAT_VERSION,
    PRIMITIVE_DTYPE,
    TYPE_NAMES,
    FormatError,
    InternalError,
    IoError,
    LimitsError,
    Model,
    ParameterError,
    PrimError,
    UnsupportedError,
    ValidationError,
    __version__,
    eval,
    import_file,
    import_mesh,
    read,
    tsdf,
    validate,
)

__all__ = [
    "FORMAT_VERSION",
    "PRIMITIVE_DTYPE",
    "TYPE_NAMES",
    "FormatError",
    "InternalError",
    "IoError",
    "LimitsError",
    "Model",
    "ParameterError",
    "PrimError",
    "UnsupportedError",
    "ValidationError",
    "__version__",
    "eval",
    "import_file",
    "import_mesh",
    "read",
    "tsdf",
    "validate",
]
