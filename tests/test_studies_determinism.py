"""The studies' fits give the same bits on one machine whatever the BLAS thread count and
the Rust kernels' SIMD path (issue #21, point 0); what still follows the machine is
declared (docs/studies.md#cells-that-follow-the-platform)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import lensdist as ld
from lensdist.studies import docs, grompone

ROOT = Path(__file__).resolve().parents[1]
#: Where the lensdist under test was imported from (the source tree with its built core,
#: or site-packages after pip install: a clean clone's python/ has no core), for the
#: child processes.
PACKAGE_ROOT = str(Path(ld.__file__).resolve().parent.parent)
DOC = ROOT / "docs" / "studies.md"

#: Table 2's most ill-conditioned cell (Ra 6° on F 3°, the first declared platform cell):
#: its D∞ moves by 30 % with OpenBLAS's kernels, so any change in the order of a sum
#: shows in its last bits. The script prints the fit's values exactly.
_FIT = """
from lensdist.studies import grompone
from lensdist.fit import fit
import lensdist as ld
u, d = grompone.pairs("F3", 2)
res = fit("rational", d, u, order=6, direction="correction", center=grompone.CENTER)
print(ld.simd(), repr(res.mean_error), repr(res.max_error), repr(list(res.model.params)))
"""


def _run(threads: str, simd: str) -> tuple[str, str]:
    env = {
        **os.environ,
        "OPENBLAS_NUM_THREADS": threads,
        "OMP_NUM_THREADS": threads,
        "LENSDIST_SIMD": simd,
        "PYTHONPATH": os.pathsep.join([PACKAGE_ROOT, os.environ.get("PYTHONPATH", "")]),
    }
    out = subprocess.run(
        [sys.executable, "-c", _FIT], capture_output=True, text=True, env=env, check=True
    ).stdout.split(" ", 1)
    return out[0], out[1]


def test_an_ill_conditioned_fit_is_the_same_bits_on_every_path_of_this_machine():
    # BLAS on one and two threads, the Rust kernels capped to the baseline and to the
    # widest this CPU has: the same mean, max and parameters, to the last bit.
    widest = ld.simd()
    runs = {(t, s): _run(t, s) for t in ("1", "2") for s in ("baseline", widest)}
    assert {simd for simd, _ in runs.values()} == {"baseline", widest}
    values = {v for _, v in runs.values()}
    assert len(values) == 1, runs
    mean = float(next(iter(values)).split()[0])
    assert 1.2e-3 < mean < 1.4e-3  # Table 2's documented 1e-3 (1.316e-3 … 1.340e-3 measured)


def test_studies_run_blas_on_one_thread(monkeypatch):
    from threadpoolctl import threadpool_info

    seen: list[int] = []
    monkeypatch.setattr(
        docs,
        "_compute",
        lambda key: seen.extend(
            p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"
        ),
    )
    docs.compute("ma")
    assert seen and set(seen) == {1}


def test_table_3_rational_cell_is_declared():
    # Table 3's Ra 10° on D 2° D∞: 8e-3 documented (7.67e-3 with OpenBLAS's Haswell
    # kernels), 7e-3 with its Sandybridge ones (7.45e-3) on the same machine.
    assert ("Ra 10°", "D2°", 1) in grompone.platform_cells(3)
    text = DOC.read_text(encoding="utf-8")
    body = next(m["body"] for m in docs.BLOCK.finditer(text) if m["command"].endswith("--table 3"))
    row = next(line for line in body.split("\n") if line.startswith("| Ra 10° |"))
    column = 1 + grompone.COLUMNS.index("D2")
    cell = row[1:-1].split("|")[column].strip()
    assert cell == "5e-4/8e-3 (7e+1/7e+1)"

    def with_cell(new: str) -> str:
        return body.replace(row, row.replace(f" {cell} ", f" {new} ", 1), 1)

    assert docs.equivalent("grompone-3", body, with_cell("5e-4/7e-3 (7e+1/7e+1)"))
    # Its D̄ and any value past the factor are still differences, and Table 2 does not
    # declare this cell.
    assert not docs.equivalent("grompone-3", body, with_cell("4e-4/8e-3 (7e+1/7e+1)"))
    assert not docs.equivalent("grompone-3", body, with_cell("5e-4/2e-2 (7e+1/7e+1)"))
    assert not docs.equivalent("grompone-2", body, with_cell("5e-4/7e-3 (7e+1/7e+1)"))
