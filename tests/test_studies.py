"""The four papers' studies: every figure against the paper's value (or, where the paper
only plots curves, its claims), and docs/studies.md's generated tables against what the
studies compute now.

Each study runs once for the whole module (``results``): the Grompone tables take 15–50 s
each, and the docs check, the CLI checks and the figure checks all read the same run.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest

from lensdist.cli import main
from lensdist.studies import docs, drap, grompone, ma, mallon

DOC = Path(__file__).resolve().parents[1] / "docs" / "studies.md"


class _Results(dict):
    """Each study's results, computed on first use."""

    def __missing__(self, key: str):
        self[key] = docs.compute(key)
        return self[key]


@pytest.fixture(scope="module")
def results() -> _Results:
    return _Results()


# ------------------------------------------------------------------------------ docs


def test_every_study_has_a_generated_block():
    commands = {m["command"] for m in docs.BLOCK.finditer(DOC.read_text(encoding="utf-8"))}
    assert commands == set(docs.COMMANDS)


def test_docs_tables_are_what_the_studies_print(results):
    text = DOC.read_text(encoding="utf-8")
    diffs = docs.differences(text, docs.regenerate(text, results.__getitem__))
    assert not diffs, (
        "docs/studies.md is stale; run `python -m lensdist.studies.docs --write`:\n"
        + "\n\n".join(diffs)
    )


@pytest.fixture
def cached_studies(monkeypatch, results):
    """The study commands, answered from the module's results instead of recomputed."""
    monkeypatch.setattr(grompone, "run", lambda table: results[f"grompone-{table}"])
    monkeypatch.setattr(
        mallon,
        "run",
        lambda noise=False: [r for r in results["mallon"] if (r.noise_sigma > 0) == noise],
    )
    monkeypatch.setattr(ma, "run", lambda: results["ma"])
    monkeypatch.setattr(drap, "run", lambda loops=10_000: results["drap"])


@pytest.mark.parametrize("command", list(docs.COMMANDS))
def test_block_is_the_command_output(command, results, cached_studies, capsys):
    # The marker names a command: the block must be what that command prints, so the
    # generator and the CLI cannot drift apart.
    assert main(command.split()[1:]) == 0
    key = docs.COMMANDS[command]
    assert capsys.readouterr().out == docs.markdown(key, results[key])


def _documented(command: str) -> tuple[str, str]:
    """docs/studies.md and the body of its block for ``command``."""
    text = DOC.read_text(encoding="utf-8")
    return text, next(m["body"] for m in docs.BLOCK.finditer(text) if m["command"] == command)


def _table_cells(body: str) -> list[tuple[int, int]]:
    """(line, column) of every cell of the block's table rows below the header."""
    lines = body.split("\n")
    return [
        (i, j)
        for i, line in enumerate(lines)
        if line.startswith("| ") and not line.startswith("| correction")
        for j in range(1, len(line[1:-1].split("|")))
    ]


def _with_cell(body: str, line: int, column: int, cell: str) -> str:
    lines = body.split("\n")
    parts = lines[line][1:-1].split("|")
    parts[column] = f" {cell} "
    lines[line] = "|" + "|".join(parts) + "|"
    return "\n".join(lines)


def _cell(body: str, line: int, column: int) -> str:
    return body.split("\n")[line][1:-1].split("|")[column].strip()


GROMPONE_2 = "lensdist study grompone --table 2"


def test_platform_cells_are_declared_and_documented():
    # Table 2's Ra 6° on F 3° D∞: 4e-3 documented (AVX-512), 6e-3 on AVX2.
    assert ("Ra 6°", "F3°", 1) in grompone.platform_cells(2)
    assert grompone.platform_cells(4) == []
    _, body = _documented(GROMPONE_2)
    row = next(line for line in body.split("\n") if line.startswith("| Ra 6° |"))
    assert "| 1e-3/4e-3 (1e-1/6e-1) |" in row
    # docs/studies.md says which cells move and why, outside the generated blocks.
    outside = docs.BLOCK.sub("", DOC.read_text(encoding="utf-8"))
    assert "#### Cells that follow the platform" in outside and "Ra 6° on F 3°" in outside


def test_docs_comparison_tolerates_only_the_platform_cells():
    text, body = _documented(GROMPONE_2)
    row = next(i for i, line in enumerate(body.split("\n")) if line.startswith("| Ra 6° |"))
    column = 1 + grompone.COLUMNS.index("F3")
    assert _cell(body, row, column) == "1e-3/4e-3 (1e-1/6e-1)"

    def differs(new_body: str) -> bool:
        return bool(docs.differences(text, text.replace(body, new_body, 1)))

    # The platform cell's D∞ within the factor (the AVX2 value, and its other side) is
    # the same; beyond it, or any other part of that cell, differs.
    for same in ("1e-3/6e-3 (1e-1/6e-1)", "1e-3/3e-3 (1e-1/6e-1)", "1e-3/8e-3 (1e-1/6e-1)"):
        assert not differs(_with_cell(body, row, column, same)), same
    for other in (
        "1e-3/9e-3 (1e-1/6e-1)",
        "1e-3/1e-3 (1e-1/6e-1)",
        "2e-3/6e-3 (1e-1/6e-1)",
        "1e-3/6e-3 (1e-1/7e-1)",
        "1e-3/<1e-10 (1e-1/6e-1)",
        "1e-3/6e-3",
    ):
        assert differs(_with_cell(body, row, column, other)), other
    # Every other cell of the table: one changed digit is a difference, also when the
    # platform cell moves at the same time.
    moved = _with_cell(body, row, column, "1e-3/6e-3 (1e-1/6e-1)")
    cells = _table_cells(body)
    assert len(cells) == len(grompone.CORRECTIONS) * len(grompone.COLUMNS)
    for i, j in cells:
        old = _cell(body, i, j)
        # The first digit of our D̄, of our D∞ and of the paper's D̄, one up.
        for start in (0, old.index("/"), old.index("(")):
            k = next(n for n in range(start, len(old)) if old[n].isdigit())
            new = old[:k] + str((int(old[k]) + 1) % 10) + old[k + 1 :]
            if (i, j) == (row, column) and start == old.index("/"):
                continue  # the platform cell's D∞: 4e-3 → 5e-3 is within the factor
            assert differs(_with_cell(moved, i, j, new)), (i, j, old, new)
    # Anywhere else in the block: a line added or changed.
    assert differs(moved.replace("24 of 96", "25 of 96"))
    assert differs(moved + "x\n")
    # The same cell is exact in another table, where it is not declared.
    assert not docs.equivalent("grompone-3", body, moved)
    assert docs.equivalent("grompone-2", body, moved)


def test_docs_write_keeps_a_platform_cell_as_documented(tmp_path, monkeypatch):
    text, body = _documented(GROMPONE_2)
    row = next(i for i, line in enumerate(body.split("\n")) if line.startswith("| Ra 6° |"))
    column = 1 + grompone.COLUMNS.index("F3")
    moved = _with_cell(body, row, column, "1e-3/6e-3 (1e-1/6e-1)")
    generated = text.replace(body, moved, 1).replace("| ma8 |", "| ma8 (new) |", 1)
    monkeypatch.setattr(docs, "regenerate", lambda text: generated)
    path = tmp_path / "studies.md"
    path.write_text(text, encoding="utf-8")
    assert docs.main(["--path", str(path)]) == 1  # the ma block differs
    assert docs.main(["--path", str(path), "--write"]) == 0
    written = path.read_text(encoding="utf-8")
    # The ma block is rewritten; the Grompone block, equal within the factor, is not.
    assert "| ma8 (new) |" in written and body in written and moved not in written


def test_docs_check_and_write(tmp_path, results, monkeypatch):
    monkeypatch.setattr(docs, "compute", results.__getitem__)
    stale = DOC.read_text(encoding="utf-8").replace("| ma8 |", "| ma8 (old) |", 1)
    path = tmp_path / "studies.md"
    path.write_text(stale, encoding="utf-8")
    assert docs.main(["--path", str(path)]) == 1
    assert docs.main(["--path", str(path), "--write"]) == 0
    assert path.read_text(encoding="utf-8") == DOC.read_text(encoding="utf-8")
    assert docs.main(["--path", str(path)]) == 0


# ------------------------------------------------------------------------- Grompone

#: The paper prints one digit: 2e-3 stands for 1.5e-3 … 2.5e-3. Ours within this factor
#: of the printed value is the same digit or its neighbour.
PRINTED_DIGIT = 1.5


def _cells(results, table):
    return {
        (f"{c.correction}{c.correction_order}", f"{c.distortion}{c.distortion_order}"): c
        for c in results[f"grompone-{table}"]
    }


@pytest.mark.parametrize("table", [2, 3, 4])
def test_grompone_cells_match_the_paper_or_a_documented_reason(results, table):
    cells = results[f"grompone-{table}"]
    assert len(cells) == len(grompone.CORRECTIONS) * len(grompone.COLUMNS)
    unexplained = [
        f"{c.correction}{c.correction_order} on {c.distortion}{c.distortion_order}: "
        f"{c.mean_px:.1e} vs {c.paper_mean_px:.1e}"
        for c in cells
        if c.off_by() > grompone.FACTOR and grompone.reason(c, table) == grompone.UNEXPLAINED
    ]
    assert not unexplained
    assert all(math.isfinite(c.mean_px) and math.isfinite(c.max_px) for c in cells)


#: Sec. 3.1's linear least-squares cells that came out 2–3× above the paper with the
#: undistorted points on the grid (docs/studies.md#which-points-fill-the-image): Table 2's
#: R 4° on R 4° (paper 2e-3 / 2e-2), D 4° on R 4° (1e-3 / 9e-3), R 4° on D 4° (2e-3 / 8e-3).
SETUP_CELLS = [("R4", "R4"), ("D4", "R4"), ("R4", "D4")]


@pytest.mark.parametrize(("row", "column"), SETUP_CELLS)
def test_grompone_linear_cells_have_the_papers_digits(results, row, column):
    c = _cells(results, 2)[(row, column)]
    for ours, paper in ((c.mean_px, c.paper_mean_px), (c.max_px, c.paper_max_px)):
        assert max(ours / paper, paper / ours) < PRINTED_DIGIT, (ours, paper)


def test_grompone_radial_block_and_fov_column_match(results):
    # With the distorted points filling the image, every radial, division and FOV row on
    # every radial, division and FOV column of Table 2 has the paper's D̄ to its digit,
    # the F3 column included (it was off by up to 250× with the undistorted grid).
    radial = ["R2", "R4", "D2", "D4", "F3"]
    cells = _cells(results, 2)
    for row in radial:
        for column in radial:
            c = cells[(row, column)]
            assert max(c.mean_px / c.paper_mean_px, c.paper_mean_px / c.mean_px) < PRINTED_DIGIT


def test_grompone_table_3_finds_the_centre(results):
    # Sec. 3.2: "for the radial model and the division model, the LM could still find the
    # true distortion center, and the minimized error was the same as when the
    # distortion center was known": Table 3's R and D rows equal Table 2's on the radial
    # distortions.
    t2, t3 = _cells(results, 2), _cells(results, 3)
    for row in ("R2", "R4", "D2", "D4"):
        for column in ("R2", "R4", "D2", "D4", "F3"):
            assert t3[(row, column)].mean_px == pytest.approx(t2[(row, column)].mean_px, rel=0.05)


def test_grompone_table_4_only_the_polynomial_improves_with_order(results):
    # Sec. 3.4: with tangential distortion "the radial model, the division model and the
    # FOV model do not reach anymore the 1e-2 pixel precision", and "the polynomial model
    # is the only model getting a higher precision when increasing the model order".
    cells = _cells(results, 4)
    for column in grompone.COLUMNS:
        for row in ("R2", "R4", "D2", "D4", "F3"):
            assert cells[(row, column)].mean_px > 1e-2
        p = [cells[(f"P{o}", column)].mean_px for o in (3, 4, 8, 15)]
        assert p == sorted(p, reverse=True), column
    assert cells[("P15", "P3")].mean_px < 1e-6


def test_grompone_csv(results, cached_studies, tmp_path):
    out = tmp_path / "t4.csv"
    assert main(["study", "grompone", "--table", "4", "--format", "csv", "-o", str(out)]) == 0
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert list(rows[0]) == list(grompone.CSV_COLUMNS)
    assert len(rows) == len(grompone.CORRECTIONS) * len(grompone.COLUMNS)
    keys = ("correction", "correction_order", "distortion", "distortion_order")
    cell = {tuple(r[k] for k in keys): r for r in rows}
    c = _cells(results, 4)[("R4", "R4")]
    assert float(cell[("R", "4", "R", "4")]["mean_px"]) == c.mean_px
    # The paper's Ra 2° column lost its maxima to the page edge.
    assert cell[("R", "2", "Ra", "2")]["paper_max_px"] == ""


# --------------------------------------------------------------------------- Mallon

#: Sub-pixel on the 640-px-wide image the noise is scaled to (the paper's "±0.5 pixels").
HALF_PIXEL = 0.5 / mallon.IMAGE_WIDTH_PX


def _mallon(results, noise):
    rows = [r for r in results["mallon"] if (r.noise_sigma > 0) == noise]
    return {(round(r.k1, 2), r.model): r.mean_perimeter_error for r in rows}


def test_mallon_fig_1(results):
    at = _mallon(results, noise=False)
    levels = sorted({k for k, _ in at})
    assert len(levels) == 21
    for k1 in levels:
        if k1 == 0:
            # No distortion: every form is exact.
            assert all(at[(0.0, m)] < 1e-15 for m in mallon.MODELS)
            continue
        # Fig. 1: eq. 5 is orders of magnitude better than eqs. 2 and 4 at every level.
        assert at[(k1, "eq5")] * 10 < min(at[(k1, "eq2")], at[(k1, "eq4")]), k1
    # "accurate to a sub-pixel level, over a broad range of distortion levels": 0.15 px at
    # k1 = −0.5, where eq. 2 leaves 8.9 px.
    assert max(at[(k, "eq5")] for k in levels) < HALF_PIXEL
    assert at[(-0.5, "eq2")] * mallon.IMAGE_WIDTH_PX > 8


def test_mallon_fig_2(results):
    at = _mallon(results, noise=True)
    levels = sorted({k for k, _ in at})
    assert levels == [round(k, 2) for k in mallon.LEVELS[mallon.LEVELS < 0]]
    # "the only model to exhibit error within the ±0.5 pixel bound": eq. 5 down to
    # k1 = −0.45; at −0.5 the corners lie past the fold (docs/studies.md#mallon--whelan).
    assert all(at[(k, "eq5")] < HALF_PIXEL for k in levels if k >= -0.45)
    for k in (-0.5, -0.45, -0.4, -0.35):
        assert min(at[(k, "eq2")], at[(k, "eq4")]) > HALF_PIXEL
        assert at[(k, "eq5")] < min(at[(k, "eq2")], at[(k, "eq4")])


def test_mallon_csv_and_plot(results, cached_studies, tmp_path):
    out, png = tmp_path / "m.csv", tmp_path / "m.png"
    assert main(["study", "mallon", "--format", "csv", "-o", str(out), "--plot", str(png)]) == 0
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert list(rows[0]) == list(mallon.CSV_COLUMNS)
    assert {r["model"] for r in rows} == {"eq2", "eq4", "eq5"}
    assert len(rows) == len(results["mallon"])
    assert png.read_bytes()[:4] == b"\x89PNG"


# ------------------------------------------------------------------------------- Ma


def test_ma_models_undistort_in_closed_form(results):
    rows = results["ma"]
    for r in rows:
        # #1–#9 take no Newton step; #0 (the polynomial) has no closed form.
        assert (r.iterations == 0) == (r.model != "ma0"), r
        # The undistortion inverts the fitted model exactly, so its error is the fit's.
        assert r.undistort_mean < 3 * r.fit_mean + 1e-12


def test_ma_sec_iii_ranking(results):
    rows = results["ma"]
    for k1 in ma.LEVELS:
        level = sorted(
            (r for r in rows if r.k1 == k1 and r.model != "ma0"), key=lambda r: r.fit_mean
        )
        # Sec. III: #8 and #9 are the best of the non-iterative models, #1 and #4 (the
        # simplest) the worst; #0 contains the truth.
        assert {level[0].model} <= {"ma8", "ma9"}, k1
        assert {r.model for r in level[-2:]} == {"ma1", "ma4"}, k1
        assert next(r for r in rows if r.k1 == k1 and r.model == "ma0").fit_mean < ma.ROUNDOFF


#: Ma et al.'s Table II models that contain others (docs/fitting.md#nesting).
MA_NESTED = {"ma8": ("ma6", "ma7"), "ma9": ("ma7", "ma2"), "ma7": ("ma4", "ma5")}
MA_NESTED |= {"ma6": ("ma1", "ma5"), "ma3": ("ma1", "ma2")}


def test_ma_nested_models_never_fit_worse(results):
    fit = {(r.model, r.k1): r.fit_mean for r in results["ma"]}
    for outer, inners in MA_NESTED.items():
        for inner in inners:
            for k1 in ma.LEVELS:
                assert fit[(outer, k1)] <= fit[(inner, k1)] * (1 + 1e-12), (outer, inner, k1)


def test_ma_csv(results, cached_studies, capsys):
    assert main(["study", "ma", "--format", "csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert list(rows[0]) == list(ma.CSV_COLUMNS) and len(rows) == len(results["ma"])


# ----------------------------------------------------------------------------- Drap

#: Table 2: the paper's drift after 10,000 double inversions (k4: 1.0098e-24) is
#: round-off; ours stays within a few ulps of the inverse coefficients each k passes
#: through (b2 = 1.67e-7: ulp 2.6e-23; b4 = 3.1e-13: ulp 5e-29), however many loops.
ULPS = 4


def test_drap_table_2_is_round_off(results):
    rows = {r.quantity: r for r in results["drap"] if r.section == "Table 2"}
    for i, b in enumerate(drap.TABLE_1_INVERSE[:4]):
        drift = rows[f"delta k{i + 1}, 10000 loops"].ours
        assert drift <= ULPS * np.spacing(abs(b)), (i + 1, drift)


def test_drap_paper_values(results):
    rows = results["drap"]
    for r in rows:
        if r.paper is None or r.section == "Table 2":
            continue
        if r.section in ("Table 1", "Table 4") and r.quantity == "b7":
            continue  # the printed b7 does not follow Appendix C (docs/inversion.md)
        # Tables 1 and 4 print the coefficients to 10-17 digits; Table 3's shares are
        # counts out of 10,000.
        assert r.ours == pytest.approx(r.paper, rel=1e-9, abs=0), (r.section, r.quantity)


def test_drap_frame_claims(results):
    at = {(r.section, r.quantity): r.ours for r in results["drap"]}
    # Fig. 4a "close to 4 pixels", Fig. 4b "less than 0.07 pixel" (0.096 px with the
    # table's b7: read off a plot), Fig. 5 and Sec. 5.2: the corners lie past the
    # series' radius of convergence, and the frame-optimal inverses do not care.
    assert 3.0 < at[("Fig. 4a", "max px along X, series k1..k4")] < 4.5
    assert at[("Fig. 4b", "max px along X, series k1..k9")] < 0.1
    assert at[("Fig. 5", "max px over the frame, series k1..k9")] > 1
    assert at[("frame-optimal", "max px, minimax fit k1..k9")] < 1e-6
    assert at[("Wild P32 (Tables 4, 5)", "max px over the frame, minimax fit k1..k9")] < 1e-6
