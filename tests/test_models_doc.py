"""docs/models.md has a section for every registered model, from the registry (not a hand
list): a model added to the core without its section fails here, and a section left for
a model that is gone fails too.

A section is a ``##``/``###`` heading that names models: one name (``### eucm``), several
(``### poly3, poly5, ptlens``) or a numbered run (``### ma0 … ma9``); headings that name
no model ("The zoo") group sections and are left alone."""

from __future__ import annotations

import re

from _fixtures import ROOT

import lensdist as ld

DOC = ROOT / "docs" / "models.md"

#: A heading's text; its names are split on commas.
HEADING = re.compile(r"^#{2,3} (.+?)\s*$", re.MULTILINE)
#: A numbered run: the same stem, first and last number ("mallon2 … mallon5").
RUN = re.compile(r"([a-z_]+?)(\d+)\s*(?:…|\.\.\.)\s*\1(\d+)")
#: A model name as the registry spells them.
NAME = re.compile(r"[a-z][a-z0-9_]*")
#: A section says at least this much about its models beyond its heading (the shortest
#: today, radial's, has a few lines): an empty heading would not document anything.
MIN_SECTION_CHARS = 80


def _sections(text: str) -> dict[str, str]:
    """Model name → the text of its section (heading to the next heading)."""
    heads = list(HEADING.finditer(text))
    out: dict[str, str] = {}
    for i, m in enumerate(heads):
        body = text[m.end() : heads[i + 1].start() if i + 1 < len(heads) else len(text)]
        for part in m.group(1).split(","):
            part = part.strip().strip("`")
            run = RUN.fullmatch(part)
            if run:
                stem, first, last = run.group(1), int(run.group(2)), int(run.group(3))
                names = [f"{stem}{n}" for n in range(first, last + 1)]
            elif NAME.fullmatch(part):
                names = [part]
            else:
                names = []  # a heading in words ("The zoo")
            for n in names:
                assert n not in out, f"docs/models.md: {n!r} has two sections"
                out[n] = body
    return out


def test_every_registered_model_has_its_section() -> None:
    sections = _sections(DOC.read_text(encoding="utf-8"))
    registered = ld.models()
    missing = [n for n in registered if n not in sections]
    assert not missing, f"docs/models.md has no section for {missing}"
    thin = [n for n in registered if len(sections[n].strip()) < MIN_SECTION_CHARS]
    assert not thin, f"docs/models.md: the sections of {thin} are empty"


def test_every_model_section_names_a_registered_model() -> None:
    # Headings that look like model names but name none the registry has: a renamed or
    # removed model whose section stayed.
    sections = _sections(DOC.read_text(encoding="utf-8"))
    stale = sorted(set(sections) - set(ld.models()))
    assert not stale, f"docs/models.md has sections for unregistered models {stale}"


def test_the_parser_reads_each_form_of_heading() -> None:
    text = "## brown\nBrown text.\n### ma0 … ma2\nruns\n### poly3, poly5\nlist\n## The zoo\n"
    assert {n: s.strip() for n, s in _sections(text).items()} == {
        "brown": "Brown text.",
        "ma0": "runs",
        "ma1": "runs",
        "ma2": "runs",
        "poly3": "list",
        "poly5": "list",
    }
