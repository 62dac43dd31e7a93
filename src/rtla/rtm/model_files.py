"""Reading a model folder without trusting it: ``model.npz`` arrays and the arm's files.

:func:`read_model_arrays` reads ``model.npz`` member by member from the zip directory:
every member must be a plain ``.npy`` array listed in ``model.json``'s ``arrays``
with the same shape and dtype, its uncompressed size must match that shape (checked
before anything is decompressed, so a decompression bomb is refused unread), its
dtype must be numeric (no object arrays: nothing is ever unpickled) and floats must
be finite. :func:`model_arm_spec` makes the arm spec of a model self-contained: a URDF
path resolves inside the model folder, never against the current directory.

Every refusal is a :class:`~rtla.errors.ConfigurationError` naming the file.
"""

from __future__ import annotations

import math
import os
import shutil
import struct
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from rtla.errors import ConfigurationError

#: Largest total uncompressed size of ``model.npz`` that is read (bytes).
MAX_MODEL_BYTES = 4 * 1024**3
#: Largest ``.npy`` header accepted (bytes; numpy writes 128).
MAX_HEADER_BYTES = 65536
#: Name a URDF is copied to inside a model folder (``urdf:arm.urdf:BASE:TIP``).
MODEL_URDF = "arm.urdf"

_READ_ERRORS = (
    zipfile.BadZipFile,
    zlib.error,
    OSError,
    EOFError,
    ValueError,
    NotImplementedError,
    RuntimeError,
    struct.error,
    SyntaxError,
)


def declared_arrays(
    document: dict[str, Any], where: Path
) -> dict[str, tuple[tuple[int, ...], str]]:
    """``model.json``'s ``arrays`` as ``{name: (shape, dtype)}``, checked for types."""
    listed = document.get("arrays")
    if not isinstance(listed, dict):
        raise ConfigurationError(f"{where} lacks the array list 'arrays' (names, shapes, dtypes)")
    declared = {}
    for name, entry in listed.items():
        shape = entry.get("shape") if isinstance(entry, dict) else None
        dtype = entry.get("dtype") if isinstance(entry, dict) else None
        if (
            not isinstance(shape, list)
            or not all(type(n) is int and n >= 0 for n in shape)
            or not isinstance(dtype, str)
        ):
            raise ConfigurationError(
                f"{where}: array {name!r} needs a shape (list of integers >= 0) and a dtype"
            )
        declared[str(name)] = (tuple(shape), dtype)
    return declared


def _numeric_dtype(text: str, where: str) -> np.dtype:
    try:
        dtype = np.dtype(text)
    except TypeError:
        raise ConfigurationError(f"{where}: dtype {text!r} is not a numpy dtype") from None
    if dtype.kind not in "biuf" or dtype.hasobject or dtype.fields is not None:
        raise ConfigurationError(f"{where}: dtype {text!r} is not a plain number type")
    return dtype


def read_model_arrays(
    path: Path, declared: dict[str, tuple[tuple[int, ...], str]]
) -> dict[str, np.ndarray]:
    """The arrays of ``model.npz``, each checked against ``declared`` before it is read."""
    if path.stat().st_size == 0:
        raise ConfigurationError(
            f"{path} is empty (0 bytes): the model was never written completely; train it again"
        )
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
            names = [info.filename.removesuffix(".npy") for info in members]
            if len(set(names)) != len(names) or any(
                not info.filename.endswith(".npy") for info in members
            ):
                raise ConfigurationError(f"{path} holds members that are not distinct .npy arrays")
            if sorted(names) != sorted(declared):
                raise ConfigurationError(
                    f"{path} holds arrays {sorted(names)} but model.json lists {sorted(declared)}"
                )
            total = sum(info.file_size for info in members)
            if total > MAX_MODEL_BYTES:
                raise ConfigurationError(
                    f"{path} would uncompress to {total / 1e9:.1f} GB "
                    f"(more than {MAX_MODEL_BYTES / 1e9:.1f} GB): refused"
                )
            return {
                name: _read_member(archive, info, name, declared[name], path)
                for name, info in zip(names, members, strict=True)
            }
    except ConfigurationError:
        raise
    except _READ_ERRORS as error:
        raise ConfigurationError(
            f"{path} is not a readable model array file ({type(error).__name__}: {error})"
        ) from None


def _read_member(
    archive: zipfile.ZipFile,
    info: zipfile.ZipInfo,
    name: str,
    declared: tuple[tuple[int, ...], str],
    path: Path,
) -> np.ndarray:
    shape, dtype_text = declared
    where = f"{path} array {name!r}"
    dtype = _numeric_dtype(dtype_text, where)
    nbytes = math.prod(shape) * dtype.itemsize
    if not nbytes <= info.file_size <= nbytes + MAX_HEADER_BYTES:
        raise ConfigurationError(
            f"{where}: {info.file_size} bytes in the archive, but shape {list(shape)} of "
            f"{dtype_text} needs {nbytes} plus a header"
        )
    with archive.open(info) as handle:
        version = np.lib.format.read_magic(handle)
        if version == (1, 0):
            header = np.lib.format.read_array_header_1_0(handle, max_header_size=MAX_HEADER_BYTES)
        elif version in ((2, 0), (3, 0)):
            header = np.lib.format.read_array_header_2_0(handle, max_header_size=MAX_HEADER_BYTES)
        else:
            raise ConfigurationError(f"{where}: unknown .npy version {version}")
        file_shape, fortran, file_dtype = header
        if tuple(file_shape) != shape or file_dtype != dtype:
            raise ConfigurationError(
                f"{where}: the file holds shape {list(file_shape)} {file_dtype}, model.json "
                f"says {list(shape)} {dtype_text}"
            )
        data = handle.read(nbytes + 1)
    if len(data) != nbytes:
        raise ConfigurationError(f"{where}: {len(data)} data bytes, shape needs {nbytes}")
    array = np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C").copy()
    if dtype.kind == "f" and not np.all(np.isfinite(array)):
        raise ConfigurationError(f"{where} holds NaN or inf: refused")
    return array


def model_arm_spec(spec: Any, directory: Path) -> str:
    """The arm spec of a model folder with a URDF path resolved inside ``directory``.

    A ``urdf:PATH:BASE:TIP`` spec must name a file inside the model folder (a
    relative path, resolved against the folder, symbolic links followed); packaged
    robots and planar arms name no file.
    """
    if not isinstance(spec, str):
        raise ConfigurationError(f"{directory}: the model's arm must be an arm spec string")
    kind, _, rest = spec.strip().partition(":")
    if kind != "urdf":
        return spec
    parts = rest.rsplit(":", 2)
    if len(parts) != 3 or not all(parts):
        return spec  # malformed: arm_from_spec names the problem
    relative, base, tip = parts
    folder = directory.resolve()
    target = (folder / relative).resolve()
    if Path(relative).is_absolute() or not target.is_relative_to(folder):
        raise ConfigurationError(
            f"{directory}: the model's URDF {relative!r} is outside the model folder "
            f"(a model names only files inside its folder)"
        )
    return f"urdf:{target}:{base}:{tip}"


def portable_arm_spec(arm: Any, directory: Path) -> str:
    """The arm spec to store in ``directory``'s ``model.json``; a URDF is copied in.

    A URDF chain's file is copied to ``directory / arm.urdf`` (unless it is that
    file already) and the spec names it relative to the folder.
    """
    source = arm.urdf_source
    spec = str(arm.spec)
    if source is None or not spec.startswith("urdf:"):
        return spec
    path, base, tip = source
    target = directory / MODEL_URDF
    if not (target.exists() and os.path.samefile(path, target)):
        tmp = directory / (MODEL_URDF + ".tmp")
        shutil.copyfile(path, tmp)
        os.replace(tmp, target)
    return f"urdf:{MODEL_URDF}:{base}:{tip}"
