"""Ma, Chen & Moore's Table III reproduced by ld.calibrate on Zhang's images: each cell
against the paper's to the bound docs/studies.md gives it, model #0 against Zhang's own
calibration, the command's CSV, and the docs table against the study's output."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import pytest

from lensdist.cli import main
from lensdist.studies import docs, ma_calibration

DOC = Path(__file__).resolve().parents[1] / "docs" / "studies.md"
COMMAND = "lensdist study ma --table 3"

#: J (px²): ours is 0.9–1.8e-4 above the paper's on every row, the paper's data or
#: arithmetic differing from this copy of Zhang's data in its last digits (the paper's own
#: parameters score higher than ours on it): docs/studies.md.
J_ABS = 3e-4
#: k and (α, γ, u0, β, v0) within a tenth of our own 1σ of the paper's: the paper's
#: fminunc (TolX 1e-5, MaxIter 120) stops short along the flattest directions (largest
#: seen: 0.05σ, #4's k, the paper's 4-decimal rounding).
SIGMAS = 0.1
#: Zhang's published digits: two units of the last, one for the rounding and one for
#: where Zhang's optimizer stopped (k2: 0.190354 against 0.190353).
LAST_DIGITS = 2


@pytest.fixture(scope="module")
def rows():
    return ma_calibration.run()


def test_every_model_of_table_ii(rows):
    assert [r.model for r in rows] == [f"ma{i}" for i in range(10)]
    for r in rows:
        assert len(r.k) == len(r.paper_k) == len(r.std_k)


def test_j_and_rank_match_the_paper(rows):
    for r in rows:
        assert abs(r.J - r.paper_J) < J_ABS, (r.model, r.J, r.paper_J)
        assert r.rank == r.paper_rank, r.model
    # The offset is ours above theirs on every row (docs/studies.md says why).
    assert all(r.J > r.paper_J for r in rows)


def test_k_and_intrinsics_within_a_tenth_of_a_sigma(rows):
    for r in rows:
        ours = np.array([*r.k, *r.intrinsics])
        paper = np.array([*r.paper_k, *r.paper_intrinsics])
        sd = np.array([*r.std_k, *r.std_intrinsics])
        assert np.all(sd > 0)
        z = np.abs(ours - paper) / sd
        assert z.max() < SIGMAS, (r.model, z)


def test_model_0_is_zhangs_calibration(rows):
    r = next(r for r in rows if r.model == "ma0")
    ours = dict(zip(ma_calibration.INTRINSICS, r.intrinsics, strict=True))
    ours |= {"k1": r.k[0], "k2": r.k[1]}
    for name, printed in ma_calibration.ZHANG_1998.items():
        decimals = len(repr(printed).split(".")[1])
        assert abs(ours[name] - printed) <= LAST_DIGITS * 10.0**-decimals, (name, ours[name])


def test_docs_table_is_the_study_output(rows):
    blocks = {m["command"]: m["body"] for m in docs.BLOCK.finditer(DOC.read_text("utf-8"))}
    assert COMMAND in docs.COMMANDS
    body = "\n" + docs.markdown(docs.key_of(COMMAND), rows).strip("\n") + "\n\n"
    assert blocks[COMMAND] == body, (
        "docs/studies.md is stale: python -m lensdist.studies.docs --write"
    )


def test_command_prints_the_table_and_csv(rows, monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(ma_calibration, "run", lambda: rows)
    assert main(["study", "ma", "--table", "3"]) == 0
    assert capsys.readouterr().out == ma_calibration.to_markdown(rows) + "\n"
    assert main(["study", "ma", "--table", "3", "--format", "csv"]) == 0
    table = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert list(table[0]) == list(ma_calibration.CSV_COLUMNS) and len(table) == 10
    assert float(table[9]["J"]) == rows[9].J
    assert [float(v) for v in table[8]["paper_k"].split()] == [1.6457, 1.6115, 0.4054]
    out = tmp_path / "t3.md"
    assert main(["study", "ma", "--table", "3", "-o", str(out)]) == 0
    assert out.read_text(encoding="utf-8") == ma_calibration.to_markdown(rows) + "\n"


def test_table_2_is_the_default(monkeypatch, capsys):
    from lensdist.studies import ma

    monkeypatch.setattr(ma, "run", lambda: [])
    monkeypatch.setattr(ma, "to_markdown", lambda rows: "table 2")
    assert main(["study", "ma"]) == 0
    assert main(["study", "ma", "--table", "2"]) == 0
    assert capsys.readouterr().out == "table 2\ntable 2\n"
