"""COLMAP's camera lists read as columns: the fast path of ``cameras.txt`` and
``cameras.bin`` for files of many cameras (issue #21: 700,000 cameras, each its own after a
bundle adjustment, took 37 s and 1.7 GB one camera at a time).

A file is read here only when it is *plain*: every line (record) well formed, ids unique
and in range, every value a finite decimal number, every camera of a model this path
makes (the pinhole models and those whose lensdist model is a Brown of one layout). Its
values are parsed in arrays, every camera is checked in arrays with
``_camera_checks.frames_pass`` (the constructor's checks, kept inside their bounds), and the
cameras are made like one the constructor made. A row the array checks do not pass is made
by the constructor, which refuses it with the one wording (or accepts it, at a bound).
Anything else — a malformed line, another model — raises :class:`NotPlain`, and the reader
reads the file one camera at a time, which names the line and the field of the first fault.
So this path decides nothing the other would decide otherwise:
``tests/test_colmap_columns.py`` reads fixtures, edge rows and mutated files both ways and
compares every camera and its source.

Memory: a text file is read in blocks of ``BLOCK_BYTES``, so the lists of tokens exist for
one block at a time (the 700,000 rows' tokens at once took 1.5 GB), and the floats of a
camera are the same objects in its fields, its model and (``cameras.bin``) its source.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator, Mapping, Sequence
from operator import itemgetter
from typing import Any

import numpy as np

from .._camera_checks import MAX_SIZE_PX, _terms, frames_pass
from ..camera import Camera, _made_like, _renamed
from ..model.brown import Brown, _browns_like

#: COLMAP's camera_t is uint32 (``util/types.h``), in cameras.txt and cameras.bin alike;
#: 0 is a legal id (pycolmap reads it) — only uint32's maximum is COLMAP's invalid id.
#: (``colmap.MAX_ID``: both readers use this one.)
MAX_ID = 2**32 - 1
#: Text read per block: ~30,000 rows of cameras.txt, whose tokens take ~25 MB.
BLOCK_BYTES = 1 << 21
#: Rows made per chunk once checked: their lists take ~10 MB.
CHUNK_ROWS = 1 << 15
#: The most distinct rows (and distortion models) a reader keeps to share among cameras:
#: a project with one camera per image repeats a few intrinsics many times, and the first
#: thousands of distinct rows are all a file of such repeats has; past them each camera is
#: made on its own, and the memory of the cache stays bounded. (``colmap.MAX_SHARED``:
#: both readers use this one.)
MAX_SHARED = 4096

#: make(model, size, values, name, source): the constructor's camera of one row.
Make = Callable[[str, tuple[int, int], list[float], str, Mapping[str, Any]], Camera]
#: source(model, values, size, text): the camera's source mapping.
Source = Callable[[str, list[float], tuple[int, int], str], Mapping[str, Any]]


class ColmapSource(Mapping[str, Any]):
    """A COLMAP camera's ``source``: its model's name, its parameters as the file holds
    them (``cameras.txt``: the tokens as one string; ``cameras.bin``: the doubles) and its
    size — a mapping of those three keys in 56 bytes, where a dict takes 184 (700,000
    cameras keep one each). Both readers make it."""

    __slots__ = ("colmap_model", "colmap_params", "size")
    _KEYS = ("colmap_model", "colmap_params", "size")

    def __init__(self, model: str, params: str | tuple[float, ...], size: tuple[int, int]):
        self.colmap_model = model
        self.colmap_params = params
        self.size = size

    def __getitem__(self, key: str) -> Any:
        if key in ColmapSource._KEYS:
            return getattr(self, key)
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return iter(ColmapSource._KEYS)

    def __len__(self) -> int:
        return 3

    def __repr__(self) -> str:
        return repr(dict(self))

    def __reduce__(self) -> Any:
        return ColmapSource, (self.colmap_model, self.colmap_params, self.size)


class NotPlain(Exception):
    """The file is not one this path reads; the one-at-a-time reader reads it."""


#: (k, d, p): the columns of a COLMAP model's extra parameters (after the focal length and
#: principal point) that make Brown's groups, in the core's order — ``ColmapModel.
#: brown_columns``, which ``colmap.distortion_model`` itself gives; ``None`` for a model
#: this path does not make.
Columns = tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]


def _layouts(cols: Columns, extra: Any) -> list[tuple[Any, tuple[tuple[int, ...], ...]]]:
    """(rows, (k, d, p) columns) of each Brown layout among the rows' extra parameters: a
    denominator whose terms are all 0 is none (``colmap.distortion_model``'s FULL_OPENCV
    with k4 = k5 = k6 = 0, OpenCV's 5-coefficient model)."""
    k, d, p = cols
    everything = np.arange(len(extra))
    if not d:
        return [(everything, (k, d, p))]
    with_d = (extra[:, list(d)] != 0).any(axis=1)
    out: list[tuple[Any, tuple[tuple[int, ...], ...]]] = []
    for rows, cols in ((everything[with_d], (k, d, p)), (everything[~with_d], (k, (), p))):
        if len(rows):
            out.append((rows, cols))
    return out


def _tuples(rows: list[list[float]], cols: tuple[int, ...]) -> Iterator[tuple[float, ...]]:
    """Each row's ``cols`` as a tuple of the row's own float objects (shared empty tuple
    for none)."""
    if not cols:
        return itertools.repeat(())
    if len(cols) == 1:
        return ((r[cols[0]],) for r in rows)
    return map(itemgetter(*cols), rows)


def cameras(
    model: str,
    single_focal: bool,
    columns: Columns | None,
    names: Sequence[str],
    sizes: Sequence[tuple[int, int]],
    values: Any,
    texts: Sequence[str],
    source: Source,
    make: Make,
) -> list[Camera]:
    """The cameras of rows of one COLMAP ``model``: ``values`` (N, n) in COLMAP's order and
    origin, each row's name, (width, height) and text (``source(model, values, size,
    text)`` makes its source), ``make`` the constructor's camera of a row (which raises
    for a row no camera can be)."""
    if columns is None:
        raise NotPlain(model)
    v = np.asarray(values, np.float64)
    if not np.isfinite(v).all():
        raise NotPlain("value")
    n_pin = 3 if single_focal else 4
    fx = v[:, 0]
    fy = v[:, 0] if single_focal else v[:, 1]
    cx = v[:, n_pin - 2] - 0.5
    cy = v[:, n_pin - 1] - 0.5
    extra = v[:, n_pin:]
    w = np.array([s[0] for s in sizes], np.int64)
    h = np.array([s[1] for s in sizes], np.int64)
    out: list[Camera | None] = [None] * len(v)

    def constructed(i: int) -> Camera:
        row = v[i].tolist()
        return make(model, sizes[i], row, names[i], source(model, row, sizes[i], texts[i]))

    # One prototype (made by the constructor) and one array check per layout.
    for rows, (kc, dc, pc) in _layouts(columns, extra):
        proto = constructed(int(rows[0]))
        out[int(rows[0])] = proto
        rest = rows[1:]
        if not len(rest):
            continue
        m = proto.model
        terms = None
        if m is not None:
            want = {"k": len(kc), "d": len(dc), "p": len(pc), "s": 0, "tilt": 0}
            if not isinstance(m, Brown) or m.layout() != want:
                raise NotPlain(model)
            top, by_power = _terms(m)
            terms = top, tuple(p for p, _ in by_power)
        params = extra[rest][:, [*kc, *dc, *pc]]
        ok = frames_pass((w[rest], h[rest]), fx[rest], fy[rest], cx[rest], cy[rest], terms, params)
        for i in rest[~ok].tolist():
            out[i] = constructed(i)  # refused there (or passed, at a bound)
        good_all = rest[ok]
        k, d, p = (tuple(n_pin + c for c in cols) for cols in (kc, dc, pc))
        # In chunks: the rows' lists exist for one chunk at a time.
        for at in range(0, len(good_all), CHUNK_ROWS):
            good = good_all[at : at + CHUNK_ROWS].tolist()
            for i, c in zip(
                good,
                _made(
                    proto,
                    v[good].tolist(),
                    (k, d, p),
                    n_pin,
                    single_focal,
                    [sizes[i] for i in good],
                    [names[i] for i in good],
                    [texts[i] for i in good],
                    model,
                    source,
                ),
                strict=True,
            ):
                out[i] = c
    return out  # type: ignore[return-value]


def _made(
    proto: Camera,
    rl: list[list[float]],
    cols: tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]],
    n_pin: int,
    single_focal: bool,
    sizes: list[tuple[int, int]],
    names: list[str],
    texts: list[str],
    model: str,
    source: Source,
) -> list[Camera]:
    """Cameras like ``proto`` of rows ``rl`` (each row's values, COLMAP's order) that the
    array checks passed; the rows' own floats are the same objects in the fields, the
    model and the source."""
    m = proto.model
    if m is None:
        models: Any = itertools.repeat(None)
    else:
        assert isinstance(m, Brown)
        none = itertools.repeat(())
        k, d, p = cols
        models = _browns_like(
            m, zip(_tuples(rl, k), _tuples(rl, d), _tuples(rl, p), none, none, strict=False)
        )
    fy = 0 if single_focal else 1
    return _made_like(
        proto,
        zip(
            sizes,
            [r[0] for r in rl],
            [r[fy] for r in rl],
            [r[n_pin - 2] - 0.5 for r in rl],
            [r[n_pin - 1] - 0.5 for r in rl],
            models,
            names,
            [source(model, r, size, t) for r, size, t in zip(rl, sizes, texts, strict=True)],
            strict=False,  # models may be an endless repeat(None)
        ),
    )


def _digits(tokens: Sequence[str], most: int) -> list[int]:
    """Whole numbers of at most ``most`` decimal digits (``NotPlain`` otherwise)."""
    if not tokens:
        return []
    if not "".join(tokens).isdecimal() or max(map(len, tokens), default=0) > most:
        raise NotPlain("number")
    return list(map(int, tokens))


def _text_source(
    model: str, values: list[float], size: tuple[int, int], text: str
) -> Mapping[str, Any]:
    # As read_cameras_text keeps it: the file's tokens, for writing back digit for digit.
    return ColmapSource(model, text, size)


def _binary_source(
    model: str, values: list[float], size: tuple[int, int], text: str
) -> Mapping[str, Any]:
    # As read_cameras_binary keeps it: the doubles themselves.
    return ColmapSource(model, tuple(values), size)


def _blocks(text: str) -> Iterator[list[str]]:
    """The stripped, non-comment lines of ``text``, ``BLOCK_BYTES`` at a time."""
    at = 0
    while at < len(text):
        end = text.find("\n", at + BLOCK_BYTES)
        end = len(text) if end < 0 else end + 1
        yield [s for s in map(str.strip, text[at:end].splitlines()) if s and s[0] != "#"]
        at = end


def read_text(text: str, table: Mapping[str, Any], make: Make) -> dict[str, Camera]:
    """The cameras of a plain ``cameras.txt``, by id (``NotPlain`` otherwise)."""
    # ASCII only: float() and str.isdecimal() take other digits COLMAP never writes.
    if not text.isascii():
        raise NotPlain("text")
    out: dict[str, Camera | None] = {}
    # The text after the id → its camera: a project with one camera per image repeats one
    # intrinsics line, and then only the id differs.
    shared: dict[str, Camera] = {}
    sizes: dict[tuple[int, int], tuple[int, int]] = {}
    for lines in _blocks(text):
        heads = [s.split(None, 1) for s in lines]
        if any(len(h) != 2 for h in heads):
            raise NotPlain("line")
        ids = _digits([h[0] for h in heads], 10)
        if max(ids, default=0) > MAX_ID:
            raise NotPlain("id")
        keys = list(map(str, ids))
        n = len(out)
        out.update(dict.fromkeys(keys))  # placeholders, in file order
        if len(out) != n + len(keys):
            raise NotPlain("id")  # one defined twice
        every = [h[1] for h in heads]
        first: dict[str, str] = {}  # a new distinct row → the first id it has here
        for key, a in zip(keys, every, strict=True):
            if a not in shared and a not in first:
                first[a] = key
        made = _text_rows(first, table, make, sizes)
        for a, cam in zip(first, made, strict=True):
            if len(shared) < MAX_SHARED:
                shared[a] = cam
        by_text = dict(zip(first, made, strict=True))
        for key, a in zip(keys, every, strict=True):
            cam = by_text.get(a) or shared[a]
            out[key] = cam if cam.name == key else _renamed(cam, name=key)
    return out  # type: ignore[return-value]


def _text_rows(
    first: Mapping[str, str],
    table: Mapping[str, Any],
    make: Make,
    sizes: dict[tuple[int, int], tuple[int, int]],
) -> list[Camera]:
    """The cameras of distinct rows (``first``: the text after the id → that id)."""
    if not first:
        return []  # a block of rows all seen before
    afters = list(first)
    tokens = [a.split() for a in afters]
    models = [t[0] for t in tokens]
    counts: dict[str, int] = {}
    for name in models:
        counts[name] = counts.get(name, 0) + 1
    n_tokens = underscores = 0
    for name, n in counts.items():
        cm = table.get(name)
        if cm is None:
            raise NotPlain("model")
        n_tokens += n * (3 + len(cm.params))
        underscores += n * name.count("_")
    # No "_" but the models' (float() reads "1_0" as 10; COLMAP's numbers have none); each
    # row's count of tokens is checked as its values are shaped below.
    if sum(map(len, tokens)) != n_tokens or "".join(afters).count("_") != underscores:
        raise NotPlain("row")
    ws = _digits([t[1] for t in tokens], 7)  # (the checks refuse past 2²⁰ anyway)
    hs = _digits([t[2] for t in tokens], 7)
    wh = [sizes.setdefault(s, s) for s in zip(ws, hs, strict=True)]
    names = list(first.values())
    out: list[Camera | None] = [None] * len(afters)
    groups: dict[str, list[int]] = {}
    for i, name in enumerate(models):
        groups.setdefault(name, []).append(i)
    for name, rows in groups.items():
        try:
            values = np.array([tokens[i][3:] for i in rows], np.float64)
        except ValueError:
            raise NotPlain("value") from None  # a word, or rows of other lengths
        if values.shape != (len(rows), len(table[name].params)):
            raise NotPlain("row")
        made = cameras(
            name,
            table[name].single_focal,
            table[name].brown_columns,
            [names[i] for i in rows],
            [wh[i] for i in rows],
            values,
            [" ".join(tokens[i][3:]) for i in rows],
            _text_source,
            make,
        )
        for i, c in zip(rows, made, strict=True):
            out[i] = c
    return out  # type: ignore[return-value]


def read_binary(data: bytes, table_by_id: Mapping[int, Any], make: Make) -> dict[str, Camera]:
    """The cameras of a plain ``cameras.bin`` of one model, by id (``NotPlain``
    otherwise)."""
    if len(data) < 12:
        raise NotPlain("size")
    count = int(np.frombuffer(data, "<u8", 1)[0])
    cm = table_by_id.get(int(np.frombuffer(data, "<i4", 1, 12)[0])) if count else None
    if cm is None:
        raise NotPlain("model")
    n = len(cm.params)
    rec = np.dtype([("id", "<u4"), ("model", "<i4"), ("w", "<u8"), ("h", "<u8"), ("p", "<f8", n)])
    if len(data) != 8 + count * rec.itemsize:
        raise NotPlain("size")  # another model somewhere, or a truncated file
    a = np.frombuffer(data, rec, count, 8)
    if not (a["model"] == a["model"][0]).all():
        raise NotPlain("model")
    if a["w"].max() > MAX_SIZE_PX or a["h"].max() > MAX_SIZE_PX:
        raise NotPlain("size")
    ids = a["id"].tolist()
    if len(set(ids)) != len(ids):
        raise NotPlain("id")
    # Records with the same bytes after the id share their camera, as the other reader's;
    # found by a hash of each record (a sort of 700,000 records' bytes took 200 MB).
    body = np.frombuffer(data, np.uint8, count * rec.itemsize, 8).reshape(count, rec.itemsize)
    words = body[:, 4:].view("<u4")  # a view: each record's bytes after its id
    digest = np.zeros(count, np.uint64)
    with np.errstate(over="ignore"):
        for j in range(words.shape[1]):
            digest = (digest ^ words[:, j].astype(np.uint64)) * np.uint64(0x100000001B3)
    _, first_rows, inverse = np.unique(digest, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    rep = first_rows[inverse]
    owner_mask = rep == np.arange(count)
    # A hash shared by other bytes (never seen; 2^-64 a pair) is left to the other reader.
    repeats = np.flatnonzero(~owner_mask)
    if len(repeats) and not (words[repeats] == words[rep[repeats]]).all():
        raise NotPlain("hash")
    order = np.argsort(first_rows, kind="stable")
    distinct = first_rows[order]  # the first record of each distinct one, in file order
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    which = rank[inverse].tolist()
    owner = owner_mask.tolist()
    sizes: dict[tuple[int, int], tuple[int, int]] = {}
    wh = [
        sizes.setdefault(s, s)
        for s in zip(a["w"][distinct].tolist(), a["h"][distinct].tolist(), strict=True)
    ]
    names = [str(ids[i]) for i in distinct.tolist()]
    made = cameras(
        cm.name,
        cm.single_focal,
        cm.brown_columns,
        names,
        wh,
        a["p"][distinct],
        [""] * len(names),
        _binary_source,
        make,
    )
    out: dict[str, Camera] = {}
    for i, j, own in zip(ids, which, owner, strict=True):
        cam = made[j]
        if own:
            out[cam.name] = cam  # its name, not a second string of it
        else:
            key = str(i)
            out[key] = _renamed(cam, name=key)
    return out
