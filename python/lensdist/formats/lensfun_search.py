"""Lensfun 0.3.4's lens search, for names as cameras write them into EXIF.

A photo's EXIF LensModel is rarely the database's name: Canon writes "EF24-105mm f/4L IS
USM" for Lensfun's "Canon EF 24-105mm f/4L IS USM". darktable hands that text to Lensfun's
``lfDatabase::FindLenses`` with the camera, and takes the best-scored lens. This module
does the same search, as Lensfun 0.3.4 does it (``libs/lensfun/database.cpp``
``FindLenses``, ``lens.cpp`` ``_lf_lens_compare_score`` and ``GuessParameters``,
``auxfun.cpp`` ``lfFuzzyStrCmp``), so that the lens found is the one lensfunpy and
darktable find:

* the name is split into words — runs of digits and dots, of punctuation, of other
  characters; lone punctuation and a lone "f" dropped, except "+" and "*" — case-folded and
  sorted; every word of the EXIF name must occur among a database name's words, and the
  name scores 200 · common / (words of both) (best of its translations);
* a lens must fit the camera: its calibration crop factor at most the camera's / 0.96,
  scored 2…10 by how close; a mount of the camera's or one its ``<mount>`` entry lists as
  compatible (+10, +9); min/max focal length and min aperture, guessed from both names
  ("24-105mm f/4") and the calibrations, within 1 % where both are known (+10 each) or the
  lens is out; the maker, where given, equal (+10); and 40 % of the name score;
* the best total wins; equal scores keep Lensfun's order (its sorted insertion).

Without a Lensfun camera entry (a body the database does not list) the search has no mount
and uses the crop factor the photo's EXIF gives (Lensfun, given no camera, would use none).
"""

from __future__ import annotations

import math
import re
import string
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from ._base import FormatError
from ._files import file_bytes, max_file_bytes
from .lensfun import _crop_score, _db_files, _f32, _norm, _stamp

_PUNCT = set(string.punctuation)
_SPACE = set(" \t\n\r\x0b\x0c")
#: `lens_name_regex` of lens.cpp (POSIX ERE, case ignored): (regex, groups of min focal,
#: max focal, min aperture).
NAME_REGEXES = (
    (
        r"(\s+|^)([0-9]+[0-9.]*)(-[0-9]+[0-9.]*)?(mm)?\s+(f/|f|1/|1:)?([0-9.]+)(-[0-9.]+)?",
        (2, 3, 6),
    ),
    (r"\s+1:([0-9.]+)(-[0-9.]+)?\s+([0-9.]+)(-[0-9.]+)?(mm)?", (3, 4, 1)),
    (r"([0-9.]+)(-[0-9.]+)?\s*/\s*([0-9.]+)(-[0-9.]+)?", (3, 4, 1)),
)
_COMPILED = [(re.compile(rx, re.IGNORECASE), groups) for rx, groups in NAME_REGEXES]
#: Names in which GuessParameters does not look for focal lengths (strstr, case kept).
NOT_A_LENS = ("adapter", "reducer", "booster", "extender", "converter")


def _insert_sorted(items: list[Any], item: Any, cmp: Callable[[Any, Any], int]) -> None:
    """`_lf_ptr_array_insert_sorted`: a binary search that inserts after the first equal
    element it meets, so ties land where Lensfun puts them."""
    lo, hi, m = 0, len(items) - 1, 0
    while lo <= hi:
        m = (lo + hi) // 2
        c = cmp(items[m], item)
        if c == 0:
            items.insert(m + 1, item)
            return
        if c < 0:
            lo = m + 1
        else:
            hi = m - 1
    if hi == m:
        m += 1
    items.insert(m, item)


def _strcmp(a: str, b: str) -> int:
    ab, bb = a.encode("utf-8"), b.encode("utf-8")
    return (ab > bb) - (ab < bb)


def words(text: str) -> list[str]:
    """`lfFuzzyStrCmp::Split` (0.3.4): the sorted, case-folded words of ``text``."""
    out: list[str] = []
    i, n = 0, len(text)
    while i < n:
        while i < n and text[i] in _SPACE:
            i += 1
        if i >= n:
            break
        start = i
        c = text[i]
        i += 1
        if c in string.digits:
            while i < n and (text[i] in string.digits or text[i] == "."):
                i += 1
        elif c in _PUNCT:
            while i < n and text[i] in _PUNCT:
                i += 1
        else:
            while (
                i < n
                and text[i] not in _SPACE
                and text[i] not in string.digits
                and text[i] not in _PUNCT
            ):
                i += 1
        w = text[start:i]
        if len(w) == 1 and (w in _PUNCT or w.lower() == "f") and w not in "*+":
            continue
        _insert_sorted(out, w.casefold(), _strcmp)
    return out


def fuzzy_score(pattern: Sequence[str], name: str) -> int:
    """`lfFuzzyStrCmp::Compare` with every word required: 0 unless each word of
    ``pattern`` (from :func:`words`) is among ``name``'s, else 200 · common / (both)."""
    match = words(name)
    if not match or not pattern:
        return 0
    mi = 0
    score = 0
    for p in pattern:
        while mi < len(match):
            r = _strcmp(p, match[mi])
            if r == 0:
                score += 1
                break
            if r < 0:
                return 0
            mi += 1
        if mi >= len(match):
            return 0
        mi += 1
    return score * 200 // (len(pattern) + len(match))


def _parse_name(model: str) -> tuple[float | None, float | None, float | None]:
    """`_lf_parse_lens_name`: (min focal, max focal, min aperture) from a lens name."""
    for rx, groups in _COMPILED:
        m = rx.search(model)
        if m:
            got = [m.group(g) for g in groups]
            # "-105": the dash separates, it is no minus sign; atof reads the number.
            vals = [None if t is None else _float(t.removeprefix("-")) for t in got]
            return vals[0], vals[1], vals[2]
    return None, None, None


@dataclass(frozen=True)
class SearchLens:
    """One ``<lens>`` as Lensfun's search sees it."""

    makers: tuple[str, ...]
    models: tuple[str, ...]
    """The name Lensfun reports first, then its translations."""
    mounts: tuple[str, ...]
    crop: float
    min_focal: float
    max_focal: float
    min_aperture: float
    max_aperture: float
    type: str | None
    index: int

    @property
    def maker(self) -> str:
        return self.makers[0] if self.makers else ""

    @property
    def model(self) -> str:
        return self.models[0]


def _guess(
    model: str,
    focal: tuple[float, float],
    aperture: tuple[float, float],
    cal_focals: Sequence[float],
    vig_apertures: Sequence[float],
) -> tuple[float, float, float, float]:
    """`lfLens::GuessParameters`: the focal range and apertures a lens is known by."""
    min_f, max_f = focal
    min_a, max_a = aperture
    lo_f, hi_f, lo_a, hi_a = math.inf, -math.inf, math.inf, -math.inf
    if (not min_a or not min_f) and not any(w in model for w in NOT_A_LENS):
        a, b, c = _parse_name(model)
        lo_f = a if a is not None else lo_f
        hi_f = b if b is not None else hi_f
        lo_a = c if c is not None else lo_a
    if not min_a or not min_f:
        for f in cal_focals:
            lo_f, hi_f = min(lo_f, f), max(hi_f, f)
        for a_ in vig_apertures:
            lo_a, hi_a = min(lo_a, a_), max(hi_a, a_)
    if math.isfinite(lo_f) and not min_f:
        min_f = lo_f
    if math.isfinite(hi_f) and not max_f:
        max_f = hi_f
    if math.isfinite(lo_a) and not min_a:
        min_a = lo_a
    if math.isfinite(hi_a) and not max_a:
        max_a = hi_a
    if not max_f:
        max_f = min_f
    return _f32(min_f), _f32(max_f), _f32(min_a), _f32(max_a)


def _float(text: str | None) -> float:
    """C's atof: the leading number, 0 for none."""
    m = re.match(r"\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?", text or "")
    return float(m.group(0)) if m else 0.0


@dataclass(frozen=True)
class SearchDb:
    lenses: tuple[SearchLens, ...]
    compat: dict[str, tuple[str, ...]]


def _range(el: ET.Element | None) -> tuple[float, float]:
    """``<focal|aperture min= max=>`` or ``value=`` (0: not given)."""
    if el is None:
        return (0.0, 0.0)
    v = el.get("value")
    if v:
        return (_float(v), _float(v))
    return (_float(el.get("min")), _float(el.get("max")))


def _lf_strcmp(a: str, b: str) -> int:
    """`_lf_strcmp`: case and runs of white space ignored, empty first."""
    x, y = _norm(a), _norm(b)
    return (x > y) - (x < y)


def _lens_order(a: SearchLens, b: SearchLens) -> int:
    """`_lf_lens_compare`: maker, model, then the crop factor to 1/100."""
    return (
        _lf_strcmp(a.maker, b.maker)
        or _lf_strcmp(a.model, b.model)
        or int(_f32(_f32(a.crop) - _f32(b.crop)) * 100)
    )


def _add_lens(lenses: list[SearchLens], lens: SearchLens) -> None:
    """`lfDatabase::AddLens`: sorted by :func:`_lens_order`; a lens equal to one already
    there (same maker, model and crop factor to 1/100) replaces it."""
    _insert_sorted(lenses, lens, _lens_order)
    i = next(k for k, x in enumerate(lenses) if x is lens)
    lo = i
    while lo > 0 and _lens_order(lenses[lo - 1], lens) == 0:
        lo -= 1
    hi = i + 1
    while hi < len(lenses) and _lens_order(lenses[hi], lens) == 0:
        hi += 1
    lenses[lo:hi] = [lens]


def _names(el: ET.Element, tag: str) -> tuple[str, ...]:
    """A multi-language name: the last untranslated element, then the translations."""
    els = el.findall(tag)
    base = [(e.text or "").strip() for e in els if e.get("lang") is None]
    base = [b for b in base if b]
    other = [(e.text or "").strip() for e in els if e.get("lang") is not None]
    return tuple(base[-1:] + [o for o in other if o])


#: How many databases (file sets) stay loaded for the search.
LOAD_CACHE_SIZE = 4
_LOADED: dict[tuple[Any, ...], SearchDb] = {}


def load(db: str | Path) -> SearchDb:
    """The lenses and mounts of a Lensfun database file or folder, in Lensfun's order
    (:func:`_lens_order`; files read sorted by name, a later duplicate replacing an earlier
    one). Lenses Lensfun drops (no mount, crop factor ≤ 0) are left out, as
    `lfLens::Check` leaves them out. Parsed once per state of its files, as
    ``lensfun``'s own lookups parse it (the key costs one scandir)."""
    key = _stamp(Path(db))
    hit = _LOADED.get(key) if key else None
    if hit is None:
        hit = _load_files(db)
        if key:
            if len(_LOADED) >= LOAD_CACHE_SIZE:
                _LOADED.pop(next(iter(_LOADED)))
            _LOADED[key] = hit
    return hit


def _load_files(db: str | Path) -> SearchDb:
    from defusedxml.ElementTree import fromstring

    lenses: list[SearchLens] = []
    compat: dict[str, tuple[str, ...]] = {}
    index = 0  # the order read

    for f in _db_files(db):
        # As every camera file: a regular file within the size limit (FormatError).
        text = file_bytes(f, max_file_bytes()).decode("utf-8", errors="replace")
        if "<lensdatabase" not in text[:65536]:
            continue
        try:
            root = fromstring(text)
        except ET.ParseError as e:
            raise FormatError(f, f"not well-formed XML ({e})", field="xml") from None
        for m in root.findall("mount"):
            names = _names(m, "name")
            if names:
                compat[names[0].casefold()] = tuple(
                    (c.text or "").strip() for c in m.findall("compat") if (c.text or "").strip()
                )
        for el in root.findall("lens"):
            models = _names(el, "model")
            mounts = tuple((m.text or "").strip() for m in el.findall("mount"))
            crop_el = el.find("cropfactor")
            crop = _float(crop_el.text) if crop_el is not None else 1.0
            if not models or not mounts or crop <= 0:
                continue
            focal, aperture = _range(el.find("focal")), _range(el.find("aperture"))
            cal_focals: list[float] = []
            vig: list[float] = []
            for cal in el.findall("calibration"):
                for c in cal:
                    if c.tag in ("distortion", "tca", "vignetting", "crop", "field_of_view"):
                        cal_focals.append(_f32(_float(c.get("focal"))))
                    elif c.tag == "real-focal-length":
                        cal_focals.append(_f32(_float(c.get("focal"))))
                    if c.tag == "vignetting":
                        vig.append(_f32(_float(c.get("aperture"))))
            type_el = el.find("type")
            _add_lens(
                lenses,
                SearchLens(
                    makers=_names(el, "maker"),
                    models=models,
                    mounts=mounts,
                    crop=_f32(crop),
                    **dict(
                        zip(
                            ("min_focal", "max_focal", "min_aperture", "max_aperture"),
                            _guess(models[0], focal, aperture, cal_focals, vig),
                            strict=True,
                        )
                    ),
                    type=(type_el.text or "").strip() if type_el is not None else None,
                    index=index,
                ),
            )
            index += 1
    return SearchDb(tuple(lenses), compat)


def _compare_num(a: float, b: float) -> int:
    if not a or not b:
        return 0
    r = _f32(a) / _f32(b)
    return -1 if r <= 0.99 or r >= 1.01 else 1


def find_lenses(
    db: SearchDb,
    model: str,
    *,
    maker: str | None = None,
    crop_factor: float = 0.0,
    mount: str | None = None,
) -> list[tuple[int, SearchLens]]:
    """(score, lens) of every lens Lensfun 0.3.4's ``FindLenses`` offers for ``model``
    (empty: no name, every lens that fits) on a camera of ``crop_factor`` and ``mount``,
    best first."""
    pattern = words(model)
    min_f, max_f, min_a, _ = _guess(model, (0.0, 0.0), (0.0, 0.0), (), ())
    own = (mount,) if mount else ()
    compat: list[str] = []
    for m in own:
        for c in db.compat.get(m.casefold(), ()):
            if _norm(c) not in map(_norm, own) and _norm(c) not in map(_norm, compat):
                compat.append(c)
    crop = _f32(crop_factor)
    out: list[tuple[int, SearchLens]] = []
    for lens in db.lenses:
        if crop > 0.01 and crop < lens.crop * 0.96:
            continue
        score = _crop_score(crop, lens.crop)
        ok = True
        for a, b in (
            (min_f, lens.min_focal),
            (max_f, lens.max_focal),
            (min_a, lens.min_aperture),
        ):
            verdict = _compare_num(a, b)
            if verdict < 0:
                ok = False
                break
            score += 10 if verdict > 0 else 0
        if not ok:
            continue
        if own or compat:
            mounts = list(map(_norm, lens.mounts))
            if any(_norm(m) in mounts for m in own):
                score += 10
            elif any(_norm(m) in mounts for m in compat):
                score += 9
            else:
                continue
        if maker and lens.makers:
            if _norm(maker) not in map(_norm, lens.makers):
                continue
            score += 10
        if model:  # no name (Lensfun's NULL): every lens that fits the camera
            name = max(fuzzy_score(pattern, n) for n in lens.models)
            if not name:
                continue
            score += max(1, name * 4 // 10)
        _insert_sorted(out, (score, lens), lambda x, y: y[0] - x[0])
    return out


__all__ = ["SearchDb", "SearchLens", "find_lenses", "fuzzy_score", "load", "words"]
