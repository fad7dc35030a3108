"""Old path of :mod:`lensdist.cli.pointio` (the CLI's point files), kept for one release
(issue #22): the point-file reader and writer belong to the command line, so they live in
``cli/``."""

# kept for one release (issue #22)
from lensdist.cli.pointio import *  # noqa: F403
from lensdist.cli.pointio import (  # noqa: F401
    COORD_NAMES,
    FORMATS,
    NPY_MAGIC,
    PointFileError,
    _csv_row,
    _npy_points,
    _parse_csv,
    _read_path,
    _split_rows,
    _write_csv,
    output_format,
    read_points,
    write_points,
)
