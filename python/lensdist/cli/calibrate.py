"""``lensdist calibrate IMAGES... --chessboard 9x6 --square 25mm --model brown:k3p2 -o FILE``
(being written: issue #12)."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import CliError


def add_parser(sub: Any) -> None:
    p = sub.add_parser("calibrate", help="calibrate a camera from images of a target (issue #12)")
    p.add_argument("images", nargs="*")


def run(a: argparse.Namespace) -> int:
    raise CliError("lensdist calibrate is being written (issue #12)")
