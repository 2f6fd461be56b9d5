"""The code of the README and the tutorial runs as written, in order, in an empty folder.

Each document is read as a sequence of fenced blocks. ``python`` blocks run in one namespace (a
later block uses what an earlier one made); ``sh`` blocks run in bash with ``swell`` meaning this
checkout's CLI; a ``toml`` block is written to a file when the comment above it says
``<!-- file: PATH -->`` and is otherwise a fragment that must parse. A block whose comment says
``<!-- skip: REASON -->`` is left out, and the reason must be there. The tests check the
markers too: a skip without a reason, or a block of a language these rules do not cover, fails.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
TUTORIAL = ROOT / "docs" / "tutorial.md"

FENCE = re.compile(  # a fence, with the comment right above it if there is one
    r"(?:<!--(?P<marker>(?:(?!-->).)*)-->[ \t]*\n)?```(?P<lang>\w*)\n(?P<code>.*?)```", re.S
)
MARKER = re.compile(r"^\s*(?P<kind>skip|file)\s*:\s*(?P<value>.*?)\s*$", re.S)
LANGUAGES = {"python", "sh", "toml"}
SH_TIMEOUT = 240  # s for one sh block: a hung command fails instead of stalling the suite


@dataclass(frozen=True)
class Block:
    """One fenced code block of a document, with the marker comment right above it."""

    lang: str
    code: str
    line: int
    skip: str | None = None  # the reason, for a block left out
    file: str | None = None  # where a toml block is written


def blocks(path: Path) -> list[Block]:
    """The fenced blocks of ``path`` in order; ValueError for a marker these rules do not read."""
    text = path.read_text(encoding="utf-8")
    out = []
    for match in FENCE.finditer(text):
        line = text.count("\n", 0, match.start("lang")) + 1
        skip = file = None
        if match.group("marker") is not None:
            marker = MARKER.match(match.group("marker"))
            if marker is None:  # a comment that is not a marker: only the one right above counts
                pass
            elif not marker.group("value"):
                raise ValueError(f"{path.name}:{line}: '{marker.group('kind')}:' needs a value")
            elif marker.group("kind") == "skip":
                skip = marker.group("value")
            else:
                file = marker.group("value")
        out.append(Block(match.group("lang"), match.group("code"), line, skip, file))
    return out


def run_sh(block: Block, source: Path, cwd: Path) -> None:
    """Run an sh block in bash (-e, -u, pipefail) with ``swell`` as this checkout's CLI."""
    prelude = f'swell() {{ "{sys.executable}" -m swell.cli "$@"; }}\n'
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "MPLBACKEND": "Agg", "COLUMNS": "120"}
    done = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", prelude + block.code],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=SH_TIMEOUT,
    )
    assert done.returncode == 0, (
        f"{source.name}:{block.line}: the sh block exited with {done.returncode}\n"
        f"{block.code}\n--- stdout\n{done.stdout[-3000:]}\n--- stderr\n{done.stderr[-3000:]}"
    )


def run_document(path: Path, cwd: Path) -> dict[str, int]:
    """Run every block of ``path`` in order in ``cwd``; how many of each kind ran or were
    skipped."""
    namespace: dict = {"__name__": "__document__"}
    counts = {"python": 0, "sh": 0, "toml": 0, "skipped": 0}
    for block in blocks(path):
        assert block.lang in LANGUAGES, f"{path.name}:{block.line}: a ```{block.lang} block"
        if block.skip is not None:
            counts["skipped"] += 1
            continue
        if block.lang == "python":
            code = compile("\n" * (block.line) + block.code, str(path), "exec")
            exec(code, namespace)
        elif block.lang == "sh":
            run_sh(block, path, cwd)
        elif block.file is not None:
            target = cwd / block.file
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(block.code, encoding="utf-8")
        else:
            tomllib.loads(block.code)  # a fragment: it must at least be TOML
        counts[block.lang] += 1
    return counts


def test_the_markers_are_read_as_written(tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text(
        "<!-- skip: too slow -->\n```sh\nfalse\n```\n"
        "<!-- file: a/b.toml -->\n```toml\nx = 1\n```\n"
        "<!-- an ordinary comment -->\n```python\ny = 2\n```\n"
    )
    found = blocks(doc)
    assert [(b.lang, b.skip, b.file) for b in found] == [
        ("sh", "too slow", None),
        ("toml", None, "a/b.toml"),
        ("python", None, None),
    ]
    assert run_document(doc, tmp_path) == {"python": 1, "sh": 0, "toml": 1, "skipped": 1}
    assert (tmp_path / "a" / "b.toml").read_text() == "x = 1\n"


def test_a_skip_needs_its_reason_and_a_failing_block_fails(tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text("<!-- skip: -->\n```sh\ntrue\n```\n")
    with pytest.raises(ValueError, match="needs a value"):
        blocks(doc)
    doc.write_text("```sh\nswell run no_such_scenario\n```\n")
    with pytest.raises(AssertionError, match="exited with 2"):
        run_document(doc, tmp_path)
    doc.write_text("```text\nnot run\n```\n")
    with pytest.raises(AssertionError, match="a ```text block"):
        run_document(doc, tmp_path)


@pytest.mark.slow
def test_the_readme_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing they write lands in the repository
    counts = run_document(README, tmp_path)
    assert counts["python"] >= 4


@pytest.mark.slow
def test_the_tutorial_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    counts = run_document(TUTORIAL, tmp_path)
    assert counts["python"] >= 5 and counts["sh"] >= 4
    assert (tmp_path / "runs" / "mylog" / "run" / "metrics.json").is_file()


def test_no_merge_conflict_markers_are_left_in_the_documents():
    """A merge that left ``<<<<<<<`` / ``=======`` / ``>>>>>>>`` lines in a document shows both
    sides to the reader; code files fail to import, documents do not, so they are checked here."""
    root = Path(__file__).resolve().parent.parent
    documents = [root / "README.md", root / "RESULTS.md", *sorted((root / "docs").rglob("*.md"))]
    markers = ("<<<<<<< ", ">>>>>>> ", "=======\n")
    found = [
        f"{path.relative_to(root)}:{number}"
        for path in documents
        for number, line in enumerate(path.read_text().splitlines(keepends=True), start=1)
        if line.startswith(markers)
    ]
    assert not found, f"merge conflict markers at {found}"
