"""Compressed ``.npz`` files written one member at a time, large arrays stored sparse.

The checkpoints and policies of the learners hold tables of up to hundreds of MB
that are mostly zeros (GBLA on Map A with 25 agents reserves ~700 MB, of which a
run touches a third). A large array is stored by its non-zero entries, **one row
(leading index) at a time**: for row ``i``, the members ``name::rows.<i>.gaps``
(the row's flat indices as gaps, byte planes first: they compress about 2x better
than sorted indices) and ``name::rows.<i>.value``, with ``name::rows.shape``. Each
member is compressed into the file as it is made, so writing a file costs memory
for one row, not for the whole array's non-zeros plus the compressed file (they
were +170-210 MB on top of a 25-agent GBLA run's 480 MB).

Reading keeps the earlier forms: ``name::nonzero.{shape,gaps,value}`` (the whole
array's non-zeros at once) and ``name::nonzero.index`` (a plain sorted index).
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable, Mapping
from typing import IO, NamedTuple

import numpy as np

#: Arrays of more elements than this are stored by their non-zero entries.
SPARSE_ABOVE = 100_000
ROWS = "::rows"
NONZERO = "::nonzero"  # the earlier form, read only

#: ``row(i) -> (flat indices within row i, ascending, values)``
RowFn = Callable[[int], tuple[np.ndarray, np.ndarray]]


class Rows(NamedTuple):
    """An array given row by row by its non-zero entries (computed when written or read)."""

    shape: tuple[int, ...]
    row: RowFn

    @property
    def n_rows(self) -> int:
        """Rows of the array (a 1-D array is one row)."""
        return self.shape[0] if len(self.shape) >= 2 else 1

    @property
    def row_size(self) -> int:
        """Elements of a row."""
        return int(np.prod(self.shape[1:] if len(self.shape) >= 2 else self.shape))


Member = np.ndarray | Rows


def nonzero_rows(a: np.ndarray) -> Rows:
    """``a`` (2-D or more, possibly a strided view) as :class:`Rows` of its non-zeros.

    One row is copied at a time, never the whole array (a strided view would
    otherwise be copied whole).
    """

    def row(i: int) -> tuple[np.ndarray, np.ndarray]:
        flat = a[i].reshape(-1)
        idx = np.flatnonzero(flat)
        return idx, flat[idx]

    return Rows(tuple(a.shape), row)


def shuffled_gaps(idx: np.ndarray) -> np.ndarray:
    """Sorted flat indices as their gaps, byte planes first: ``uint8[itemsize, k]``.

    The gaps are small numbers whose high bytes are all zero, so once the bytes are
    grouped by plane the index compresses about 2x better than as sorted indices.
    """
    gaps = np.diff(idx, prepend=idx.dtype.type(0)) if idx.size else idx
    return np.ascontiguousarray(gaps.view(np.uint8).reshape(-1, idx.dtype.itemsize).T)


def unshuffled_index(planes: np.ndarray) -> np.ndarray:
    """Inverse of :func:`shuffled_gaps`."""
    dtype = np.int32 if planes.shape[0] == 4 else np.int64
    gaps = np.ascontiguousarray(planes.T).view(dtype).reshape(-1)
    return np.cumsum(gaps, dtype=dtype)


def _no_row(i: int) -> tuple[np.ndarray, np.ndarray]:
    raise AssertionError("a shape only")


def _index_type(size: int) -> type:
    return np.int32 if size < 2**31 else np.int64


def write(f: IO[bytes], arrays: Mapping[str, Member]) -> None:
    """Write ``arrays`` to the open binary file ``f`` as a compressed npz (``np.load`` reads it).

    :class:`Rows` and arrays of 2 or more dimensions and more than :data:`SPARSE_ABOVE`
    elements are written sparse, row by row; a large 1-D array as one row.
    """
    with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as z:

        def put(name: str, a: np.ndarray) -> None:
            with z.open(name + ".npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(a), allow_pickle=False)

        for name, a in arrays.items():
            if not isinstance(a, Rows):
                a = np.asarray(a)
                if a.size <= SPARSE_ABOVE:
                    put(name, a)
                    continue
                a = nonzero_rows(a if a.ndim >= 2 else a.reshape(1, -1))._replace(shape=a.shape)
            put(name + ROWS + ".shape", np.array(a.shape, np.int64))
            index_type = _index_type(a.row_size)
            for i in range(a.n_rows):
                idx, values = a.row(i)
                put(f"{name}{ROWS}.{i}.gaps", shuffled_gaps(np.asarray(idx).astype(index_type)))
                put(f"{name}{ROWS}.{i}.value", values)


def names(data) -> list[str]:
    """The arrays of an open npz (``np.load``'s), whichever form each was written in."""
    out = []
    for key in data.files:
        if ROWS in key or NONZERO in key:
            for form in (ROWS, NONZERO):
                if key.endswith(form + ".shape"):
                    out.append(key[: -len(form + ".shape")])
        else:
            out.append(key)
    return out


def read_rows(data, name: str) -> Rows:
    """One array of an open npz as :class:`Rows`, read a row at a time when it is called.

    For an array written whole (small, or the earlier ``::nonzero`` form) the rows
    are cut from it. Raises ``KeyError`` when a member is missing.
    """
    if name + ROWS + ".shape" in data.files:
        shape = tuple(int(x) for x in data[name + ROWS + ".shape"])
        missing = [
            i
            for i in range(Rows(shape, _no_row).n_rows)
            for part in ("gaps", "value")
            if f"{name}{ROWS}.{i}.{part}" not in data.files
        ]
        if missing:
            raise KeyError(f"{name}{ROWS}.{missing[0]}: row missing")

        def row(i: int) -> tuple[np.ndarray, np.ndarray]:
            idx = unshuffled_index(data[f"{name}{ROWS}.{i}.gaps"]).astype(np.int64)
            return idx, data[f"{name}{ROWS}.{i}.value"]

        return Rows(shape, row)
    key = name + NONZERO
    if key + ".shape" in data.files:
        shape = tuple(int(x) for x in data[key + ".shape"])
        flat = (
            unshuffled_index(data[key + ".gaps"])
            if key + ".gaps" in data.files
            else data[key + ".index"]
        ).astype(np.int64)  # before gaps: a sorted index
        values = data[key + ".value"]
    else:
        a = data[name]
        shape = a.shape
        flat = np.flatnonzero(a)
        values = a.reshape(-1)[flat]
    whole = Rows(tuple(shape), _no_row)
    cuts = np.searchsorted(flat, np.arange(whole.n_rows + 1) * whole.row_size)

    def cut(i: int) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = int(cuts[i]), int(cuts[i + 1])
        return flat[lo:hi] - i * whole.row_size, values[lo:hi]

    return whole._replace(row=cut)


def read_array(data, name: str) -> np.ndarray:
    """One array of an open npz, dense (zeros where nothing was stored)."""
    if name in data.files:
        return data[name]
    rows = read_rows(data, name)
    full = None
    for i in range(rows.n_rows):  # one row in memory at a time
        idx, values = rows.row(i)
        if full is None:  # the values' type is known from the first row
            full = np.zeros(int(np.prod(rows.shape)), values.dtype)
        full[idx + i * rows.row_size] = values
    assert full is not None  # stored sparse: at least one row
    return full.reshape(rows.shape)


def read(data) -> dict[str, np.ndarray]:
    """Every array of an open npz, dense (:func:`read_array`)."""
    return {name: read_array(data, name) for name in names(data)}
