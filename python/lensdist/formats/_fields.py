"""Numbers of camera files, parsed and written in one place (issue #22).

Every reader turns a field into a float or an integer through one of the functions below,
and each refusal is a :class:`~lensdist.formats.FormatError` that names the file, the
field and the line where it is known. The inputs come in two kinds, and the functions are
named by them:

* ``value_*``: a value of a parsed document (YAML, JSON, a Python literal), as its
  parser gave it — an ``int``, a ``float``, or the text of a scalar that the reader kept
  as text (OpenCV's readers keep every YAML scalar as text, with its ``line``, so that
  "1e3" and "0x10" are judged by one rule whatever YAML's resolver thinks of them).
* ``text_*``: the text of a field (an XML attribute or element, a "KEY: value" line of a
  report), parsed with Python's ``float`` after stripping the blanks around it.
* ``token_*``: one whitespace-delimited token of a line-oriented file (COLMAP's
  ``cameras.txt``), held to the decimal syntax its tool writes (C++ streams): no
  underscores, no hex, no nan or inf, which ``float`` would take.

:func:`shortest` writes a float as the shortest text that reads back to the same double,
so that every writer's output reads back exactly.

The wordings differ between the kinds as they did in each reader before they were
gathered here ("expected a number, got …" for a value or a token, "not a number: …" for a
field's text); tests and users read those messages, so they are kept.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from ._base import FormatError

#: A decimal number as C++ streams and YAML's plain floats write it: sign, digits with an
#: optional point, optional exponent — no underscores, no hex, no nan/inf.
DECIMAL = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
#: A whole number with an optional sign, as a parsed document may hold one in text.
SIGNED_INTEGER = re.compile(r"[-+]?\d+")
#: A whole number without a sign (COLMAP's ids and sizes).
DIGITS = re.compile(r"\d+")


def shortest(x: float) -> str:
    """The shortest text that reads back to the same double (``repr`` of the float)."""
    return repr(float(x))


# --- values of a parsed document ------------------------------------------------------


def value_number(v: Any, path: Path | str, field: str, line: int | None = None) -> float:
    """A finite float from a value of the document: an ``int`` or ``float``, or text in
    :data:`DECIMAL`'s syntax. A value that carries its own ``line`` (OpenCV's readers'
    scalars) names that line."""
    line = getattr(v, "line", None) or line
    if isinstance(v, bool) or v is None:
        raise FormatError(path, f"expected a number, got {v!r}", field=field, line=line)
    if isinstance(v, int | float):
        x = float(v)
    elif isinstance(v, str) and DECIMAL.fullmatch(v.strip()):
        x = float(v.strip())
    else:
        raise FormatError(path, f"expected a number, got {v!r}", field=field, line=line)
    if not math.isfinite(x):
        raise FormatError(path, f"expected a finite number, got {v!r}", field=field, line=line)
    return x


def value_integer(v: Any, path: Path | str, field: str, line: int | None = None) -> int:
    """An integer: written as one, or as a float with an integer value (``640.0``)."""
    line = getattr(v, "line", None) or line
    if isinstance(v, int) and not isinstance(v, bool):
        return v
    if isinstance(v, str) and SIGNED_INTEGER.fullmatch(v.strip()):
        return int(v.strip())
    x = value_number(v, path, field, line)
    if not x.is_integer():
        raise FormatError(path, f"expected an integer, got {v!r}", field=field, line=line)
    return int(x)


def value_numbers(v: Any, path: Path | str, field: str, line: int | None = None) -> list[float]:
    """A flat list of finite floats (each as :func:`value_number`)."""
    line = getattr(v, "line", None) or line
    if not isinstance(v, list):
        raise FormatError(path, f"expected a list of numbers, got {v!r}", field=field, line=line)
    return [value_number(x, path, field, line) for x in v]


# --- the text of a field --------------------------------------------------------------


def text_number(text: str | None, path: Path | str, field: str, line: int | None = None) -> float:
    """``float`` of the field's text, finite; an absent or blank field is "missing value"."""
    if text is None or not text.strip():
        raise FormatError(path, "missing value", field=field, line=line)
    try:
        v = float(text.strip())
    except ValueError:
        raise FormatError(path, f"not a number: {text.strip()!r}", field=field, line=line) from None
    if not math.isfinite(v):
        raise FormatError(path, f"not a finite number: {text.strip()!r}", field=field, line=line)
    return v


def text_positive_integer(
    text: str | None, path: Path | str, field: str, line: int | None = None
) -> int:
    """A positive whole number from the field's text (an image size: "4000" or "4000.0")."""
    v = text_number(text, path, field, line)
    if not v.is_integer() or v <= 0:
        raise FormatError(
            path, f"expected a positive whole number, got {v!r}", field=field, line=line
        )
    return int(v)


def text_numbers(text: str, n: int, path: Path | str, field: str, line: int) -> list[float]:
    """Exactly ``n`` blank-separated numbers on one line (each as :func:`text_number`)."""
    parts = text.split()
    if len(parts) != n:
        raise FormatError(
            path,
            f"expected {n} numbers, got {len(parts)}: {text.strip()!r}",
            field=field,
            line=line,
        )
    return [text_number(p, path, field, line) for p in parts]


# --- tokens of a line-oriented file ---------------------------------------------------


def token_number(token: str, path: Path | str, field: str, line: int) -> float:
    """A finite float from a token in :data:`DECIMAL`'s syntax (what C++ streams write)."""
    if not DECIMAL.fullmatch(token):
        raise FormatError(path, f"expected a number, got {token!r}", field=field, line=line)
    v = float(token)
    if not math.isfinite(v):
        raise FormatError(path, f"{token!r} is not a finite number", field=field, line=line)
    return v


def token_count(token: str, path: Path | str, field: str, line: int) -> int:
    """A whole number without a sign from a token (an id, a size)."""
    if not DIGITS.fullmatch(token):
        raise FormatError(path, f"expected a whole number, got {token!r}", field=field, line=line)
    return int(token)


__all__ = [
    "DECIMAL",
    "DIGITS",
    "SIGNED_INTEGER",
    "shortest",
    "text_number",
    "text_numbers",
    "text_positive_integer",
    "token_count",
    "token_number",
    "value_integer",
    "value_number",
    "value_numbers",
]
