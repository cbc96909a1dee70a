"""Compact job results: a JSON-able result dict <-> one compressed blob, streamed back as JSON.

A result (e.g. a workspace map of 10⁶ poses: ``points`` (n, 3), ``feasible`` (n,), ``margin``
(n,) with nulls) is stored as a ``numpy.savez_compressed`` archive (encoding ``npz-v1``):

    meta   uint8 (k,)   the result as UTF-8 JSON, every long homogeneous list replaced by a
                        placeholder ``{"$npz": "a0", "null": true}``
    a0…    the lists as arrays: float64 (NaN where the list had null, when ``null``), int64, bool;
           1-D for a list of scalars, 2-D for a rectangular list of lists

Floats round-trip exactly (``float.__repr__`` of the same float64). :func:`iter_result_json`
writes the JSON back in chunks (a 10⁶-pose map is never one string in the server), and
:func:`result_field` reads one top-level value from ``meta`` alone (the plot of a map).
Encoding runs in the job worker, so the server only ever holds the compressed blob.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Iterator
from typing import Any

import numpy as np

ENCODING = "npz-v1"
MIN_ARRAY = 16  # shorter lists stay in the JSON
CHUNK = 8192  # array elements (rows) per streamed piece
_KEY = "$npz"


def _kind(values: list[Any]) -> str | None:
    """'f' (floats, nulls allowed, at least one float), 'i' (ints), 'b' (bools) or None."""
    types = {type(v) for v in values}
    if types == {bool}:
        return "b"
    if types == {int}:
        return "i"
    if types and types <= {float, type(None)} and float in types:
        return "f"
    return None


def _as_array(value: list[Any]) -> tuple[np.ndarray, bool] | None:
    """(array, has_nulls) for a long homogeneous 1-D or rectangular 2-D list, else None."""
    if len(value) < MIN_ARRAY:
        return None
    first = value[0]
    if isinstance(first, list):
        width = len(first)
        if width == 0 or any(not isinstance(r, list) or len(r) != width for r in value):
            return None
        flat = [x for r in value for x in r]
        kind = _kind(flat)
        shape: tuple[int, ...] = (len(value), width)
    else:
        flat = value
        kind = _kind(flat)
        shape = (len(value),)
    if kind is None:
        return None
    if kind == "f":
        nulls = any(x is None for x in flat)
        arr = np.array(
            [math.nan if x is None else x for x in flat] if nulls else flat, dtype=np.float64
        )
        if not nulls and not np.all(np.isfinite(arr)):
            return None  # NaN/inf are not JSON: leave such a list alone
        return arr.reshape(shape), nulls
    try:
        arr = np.array(flat, dtype=bool if kind == "b" else np.int64)
    except OverflowError:
        return None
    return arr.reshape(shape), False


def _ndarray(value: np.ndarray) -> tuple[np.ndarray, bool] | Any:
    """(array, has_nulls) of a numpy value (non-finite floats -> NaN -> null), or as a list when
    it is short or of another dtype (what a JSON list of it would have become)."""
    kind = value.dtype.kind
    if (
        value.ndim not in (1, 2)
        or len(value) < MIN_ARRAY
        or kind not in "fbiu"
        or (value.ndim == 2 and value.shape[1] == 0)
    ):
        return _list_of(value)
    if kind == "f":
        finite = np.isfinite(value)
        nulls = not bool(finite.all())
        return np.where(finite, value, np.nan).astype(np.float64), nulls
    return value.astype(bool if kind == "b" else np.int64), False


def _list_of(value: np.ndarray) -> Any:
    if value.dtype.kind == "f":
        return (
            [None if not math.isfinite(x) else x for x in value.tolist()]
            if value.ndim == 1
            else [_list_of(row) for row in value]
        )
    return value.tolist()


def _pack(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(value, np.ndarray):
        packed = _ndarray(value)
        if not isinstance(packed, tuple):
            return _pack(packed, arrays)
        name = f"a{len(arrays)}"
        arrays[name] = packed[0]
        return {_KEY: name, "null": packed[1]}
    if isinstance(value, dict):
        return {str(k): _pack(v, arrays) for k, v in value.items()}
    if isinstance(value, list):
        packed = _as_array(value)
        if packed is None:
            return [_pack(v, arrays) for v in value]
        name = f"a{len(arrays)}"
        arrays[name] = packed[0]
        return {_KEY: name, "null": packed[1]}
    return value


def encode_result(result: dict[str, Any]) -> bytes:
    """The ``npz-v1`` blob of a JSON-able result dict; numpy arrays (1-D, 2-D; float, bool, int)
    may stand for lists and are stored without a detour through Python lists (NaN/±inf -> null),
    so a 10⁷-point map is encoded from its arrays."""
    arrays: dict[str, np.ndarray] = {}
    meta = json.dumps(_pack(result, arrays), separators=(",", ":")).encode()
    buf = io.BytesIO()
    members: dict[str, Any] = {"meta": np.frombuffer(meta, dtype=np.uint8), **arrays}
    np.savez_compressed(buf, **members)
    return buf.getvalue()


def _is_placeholder(value: Any) -> bool:
    return isinstance(value, dict) and _KEY in value and len(value) == 2


def _nulls(rows: list[Any]) -> list[Any]:
    return [None if (isinstance(x, float) and x != x) else x for x in rows]


def _iter_array(arr: np.ndarray, nulls: bool) -> Iterator[str]:
    yield "["
    for start in range(0, arr.shape[0], CHUNK):
        rows = arr[start : start + CHUNK].tolist()
        if nulls:
            rows = [_nulls(r) for r in rows] if arr.ndim == 2 else _nulls(rows)
        text = json.dumps(rows)[1:-1]
        yield text if start == 0 else ", " + text
    yield "]"


def _iter_value(value: Any, npz: Any) -> Iterator[str]:
    if _is_placeholder(value):
        yield from _iter_array(npz[value[_KEY]], bool(value["null"]))
    elif isinstance(value, dict):
        yield "{"
        for i, (k, v) in enumerate(value.items()):
            yield (", " if i else "") + json.dumps(k) + ": "
            yield from _iter_value(v, npz)
        yield "}"
    elif isinstance(value, list):
        yield "["
        for i, v in enumerate(value):
            if i:
                yield ", "
            yield from _iter_value(v, npz)
        yield "]"
    else:
        yield json.dumps(value)


def _open(encoding: str, data: bytes) -> tuple[Any, Any]:
    """(meta, npz or None) of a stored result (``json``: a pre-compression row)."""
    if encoding == "json":
        return json.loads(data), None
    if encoding != ENCODING:
        raise ValueError(f"unknown result encoding '{encoding}'")
    npz = np.load(io.BytesIO(data), allow_pickle=False)
    return json.loads(npz["meta"].tobytes()), npz


def iter_result_json(
    encoding: str, data: bytes, envelope: dict[str, Any] | None = None
) -> Iterator[bytes]:
    """The result as JSON text in pieces; with ``envelope``, ``{**envelope, "result": …}``."""
    meta, npz = _open(encoding, data)
    pending: list[str] = []
    size = 0

    def pieces() -> Iterator[str]:
        if envelope is not None:
            yield json.dumps(envelope)[:-1] + (', "result": ' if envelope else '"result": ')
        yield from _iter_value(meta, npz)
        if envelope is not None:
            yield "}"

    for piece in pieces():  # coalesce the small pieces into ~64 KiB writes
        pending.append(piece)
        size += len(piece)
        if size >= 65536:
            yield "".join(pending).encode()
            pending, size = [], 0
    if pending:
        yield "".join(pending).encode()


def decode_result(encoding: str, data: bytes) -> dict[str, Any]:
    """The whole result dict (small results: job hooks, tests)."""
    out: dict[str, Any] = json.loads(b"".join(iter_result_json(encoding, data)))
    return out


def result_field(encoding: str, data: bytes, key: str) -> Any:
    """One top-level value of a result, decoding only its own arrays."""
    meta, npz = _open(encoding, data)
    value = meta.get(key) if isinstance(meta, dict) else None
    if value is None or npz is None:
        return value
    return json.loads("".join(_iter_value(value, npz)))
