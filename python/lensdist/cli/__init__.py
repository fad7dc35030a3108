"""The ``lensdist`` command line: one module per command, each with ``add_parser`` and
``run``; every error of every command becomes one line and exit status 2 here, in
:func:`main`."""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import sys
import warnings
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any, NoReturn

from .. import __version__
from .._atomic import OutputError
from . import calibrate, convert, formats, info, invert, points, study, undistort_images
from ._common import CliError, cli_words, flush_stdout, say

#: The command modules in the order ``lensdist --help`` lists them.
MODULES: tuple[ModuleType, ...] = (
    points,
    invert,
    study,
    info,
    convert,
    formats,
    undistort_images,
    calibrate,
)


class _Parser(argparse.ArgumentParser):
    # argparse before 3.13 takes "-9.656e-8" for an option because its negative-number
    # pattern has no exponent; coefficients are written that way, so accept it.
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message: str) -> NoReturn:
        # One line, like every other error of the command line (argparse adds the usage).
        say(f"{self.prog}: error: {message} (see {self.prog} --help)")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="lensdist",
        description="Camera lens distortion: exact, flagged, fast.",
        epilog="Exit status: 0 done; 2 an error (one line on stderr); 3 --strict with points "
        "that have no result, a conversion less faithful than --max-error, or images "
        "that failed (undistort-images, distort-images; each listed); 130 "
        "interrupted; 1 the reader closed the pipe.",
    )
    parser.add_argument("--version", action="version", version=f"lensdist {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for m in MODULES:
        m.add_parser(sub)
    return parser


def _module(command: str) -> ModuleType:
    for m in MODULES:
        names = getattr(m, "COMMANDS", (m.__name__.rsplit(".", 1)[1],))
        if command in names:
            return m
    raise CliError(f"unknown command {command!r}")


def _message(e: BaseException) -> str:
    if isinstance(e, OSError) and not isinstance(e, OutputError) and e.strerror:
        return f"{e.filename}: {e.strerror}" if e.filename else e.strerror
    if isinstance(e, ArithmeticError):
        return f"numerical overflow or division by zero ({e}); are the inputs in the units given?"
    if isinstance(e, CliError | ValueError | OSError | ImportError | MemoryError):
        return str(e) or type(e).__name__
    # Anything else is a bug of ours; still one line, with a way to see where.
    return f"internal error: {type(e).__name__}: {e} (LENSDIST_TRACEBACK=1 shows where)"


def _warning_line(command: str, name: str) -> Callable[..., None]:
    """``warnings.showwarning`` for a command: a library warning (a file read with a
    note, a fit at its domain's edge) is one line naming the command, like an error —
    not Python's two lines with the library's file, line number and source."""

    def show(message: Any, category: Any, filename: Any, lineno: Any, *_: Any, **__: Any) -> None:
        say(f"{command}: warning: {cli_words(name, str(message))}")

    return show


def _run(a: argparse.Namespace) -> int:
    if sys.stdout is None and a.command in ("invert", "info", "formats"):
        # print() would drop the command's report without a word.
        raise OutputError("cannot write the report: standard output is closed")
    rc: int = _module(a.command).run(a)
    flush_stdout()
    return rc


def main(argv: Sequence[str] | None = None) -> int:
    """Runs one command; every failure is one line on stderr and exit status 2 (3 for
    ``--strict`` with failed points, 130 for an interrupt), never a traceback."""
    command = name = "lensdist"
    try:
        a = build_parser().parse_args(argv)
        name = a.command
        command = f"lensdist {name}"
        with warnings.catch_warnings():
            warnings.showwarning = _warning_line(command, name)
            return _run(a)
    except BrokenPipeError:
        # The reader went away (lensdist ... | head): stop quietly. Point stdout at devnull
        # so the interpreter's final flush does not raise again (Python's signal docs).
        with contextlib.suppress(Exception):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return 1
    except KeyboardInterrupt:
        say(f"{command}: interrupted")
        return 130
    except Exception as e:
        if os.environ.get("LENSDIST_TRACEBACK"):
            raise
        # The library's messages name its keywords; here they name this command's flags.
        say(f"{command}: error: {cli_words(name, _message(e))}")
        return 2


__all__ = ["CliError", "build_parser", "main"]

if __name__ == "__main__":
    sys.exit(main())
