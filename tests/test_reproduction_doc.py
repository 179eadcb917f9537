"""docs/reproduction.md is exactly what its own report command makes from the committed store."""

from __future__ import annotations

import lzma
import re
import shutil
import tomllib
from pathlib import Path

from typer.testing import CliRunner

from uavplan.cli import app

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "reproduction.md"


def test_the_document_regenerates_byte_for_byte_from_the_committed_store(tmp_path: Path) -> None:
    """Unpack results/paper_store.db.xz beside a copy of its provenance file, rerun the report with --doc, compare.

    Figures are not drawn (the text does not depend on them, test_study_reproduction checks that), which
    keeps this to about 15 s on a quiet machine (24 s at load 9 on 2 cores).
    """
    store = tmp_path / "results" / "paper_store.db"
    store.parent.mkdir()
    with lzma.open(ROOT / "results" / "paper_store.db.xz") as packed, store.open("wb") as unpacked:
        shutil.copyfileobj(packed, unpacked)
    shutil.copy(ROOT / "results" / "provenance.toml", store.parent)
    docs = tmp_path / "docs"
    docs.mkdir()
    shutil.copy(ROOT / "docs" / "reproduction_discussion.md", docs)
    args = ["report", str(store), "--out", str(tmp_path / "report"), "--no-figures"]
    args += ["--best-known", str(ROOT / "results" / "best_known.csv"), "--doc", str(docs / "reproduction.md")]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    made = (docs / "reproduction.md").read_text(encoding="utf-8").splitlines()
    committed = DOC.read_text(encoding="utf-8").splitlines()
    assert [line for line in made if line not in committed] == []  # a readable diff first
    assert [line for line in committed if line not in made] == []
    assert (docs / "reproduction.md").read_bytes() == DOC.read_bytes()


def test_every_figure_the_document_shows_is_committed_beside_it() -> None:
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", DOC.read_text(encoding="utf-8"))
    assert links, "the document shows no figures"
    for link in links:
        assert not link.startswith(("../", "/", "report/")), link
        path = DOC.parent / link
        assert path.is_file(), f"{link} is not committed"
        assert path.stat().st_size < 400_000, f"{link} is large"
    assert sum((DOC.parent / link).stat().st_size for link in links) < 2_000_000


def test_the_document_has_no_unfilled_field_and_names_its_provenance() -> None:
    text = DOC.read_text(encoding="utf-8")
    assert "{{" not in text and "}}" not in text
    assert "- Made on " in text and "- The store is results/paper_store.db.xz" in text
    commands = tomllib.loads((ROOT / "results" / "provenance.toml").read_text(encoding="utf-8"))["commands"]
    experiments = [c for c in commands if c.startswith("uavplan experiment examples/paper_")]
    assert len(experiments) == 6  # the five of 2026-12-15 and the auto column of 2026-12-24
    assert text.count("uavplan experiment examples/paper_") == len(experiments)


def test_the_held_out_figures_of_the_discussion_are_those_of_their_benchmark() -> None:
    """The held-out Lévy check is not in the store: its numbers in the text are checked against its output."""
    out = (ROOT / "results" / "levy_heldout.md").read_text(encoding="utf-8")
    found = re.search(r"Lower mean: code (\d+), mantegna (\d+);.*code (\d+), mantegna (\d+)\. ", out)
    assert found is not None
    code, mantegna, sig_code, sig_mantegna = map(int, found.groups())
    a12 = [float(line.rsplit("|", 2)[1]) for line in out.splitlines() if line.startswith("| heldout:")]
    text = " ".join(DOC.read_text(encoding="utf-8").split())
    cases = code + mantegna
    assert f"on {cases} new cases" in text and f"lower mean in {code} of {cases} and `mantegna` in {mantegna}" in text
    assert sig_code == sig_mantegna == 0 and "no rank-sum test is significant at 5 %" in text
    assert f"A ranges from {min(a12):.2f} to {max(a12):.2f}" in text
