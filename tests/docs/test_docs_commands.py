"""Every shell command in README.md and docs/*.md runs as printed.

The convention the documents follow:

* A fenced block tagged ``bash`` (or ``sh``) is shell; the other blocks
  (``python``, ``toml``, ``text``, untagged output) are not run here.
* The shell blocks of one document run in their order, each with
  ``bash -e -o pipefail``, in one temporary directory, so a file an earlier
  block creates (``cat > settings.toml <<'EOF'``) is there for the later ones.
  The directory holds links to the repository's top-level files and folders
  (``plugins/...`` paths work) and ``.venv`` links to the running environment,
  so ``sosbox``, ``.venv/bin/sosbox`` and ``. .venv/bin/activate`` work as
  after the README's installation.  Commands write only into the directory
  (``-o out/...``), never through the links, and never to the demo's
  ``out/plaza1.*`` outside the README's demo command.
* Every page that runs a bare ``sosbox`` says first how to get it on ``PATH``
  (``. .venv/bin/activate``).
* A block must exit with status 0, or with the status an HTML comment
  ``<!-- docs-test: exit N -->`` on the line before it documents.
* ``<!-- docs-test: skip REASON -->`` on the line before a block skips it
  (installation, the whole test suite, benchmarks, the paper reproduction, a
  plugin the reader writes himself): every skipped block is reported as a
  skipped test case with its place and reason, none is left out silently.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHELL = ("bash", "sh")
_MARKER = re.compile(r"<!--\s*docs-test:\s*(skip|exit)\s*(.*?)\s*-->")
_NOT_LINKED = {".git", ".venv", "out", ".venv-oldest"}


@dataclass(frozen=True)
class Block:
    """One shell block: where it is, its text, and what the document says of it."""

    document: Path
    line: int
    text: str
    skip: str | None
    status: int

    @property
    def where(self) -> str:
        return f"{self.document.relative_to(ROOT)}:{self.line}"


def shell_blocks(document: Path) -> list[Block]:
    """The ``bash``/``sh`` blocks of ``document``, with their markers."""
    lines = document.read_text(encoding="utf-8").splitlines()
    blocks, k = [], 0
    while k < len(lines):
        fence = lines[k].strip()
        if not fence.startswith("```"):
            k += 1
            continue
        end = next(j for j in range(k + 1, len(lines)) if lines[j].strip().startswith("```"))
        if fence[3:].strip() in SHELL:
            marker = _MARKER.fullmatch(lines[k - 1].strip()) if k else None
            skip = (marker[2] or "no reason") if marker and marker[1] == "skip" else None
            status = int(marker[2]) if marker and marker[1] == "exit" else 0
            text = "\n".join(lines[k + 1 : end]) + "\n"
            blocks.append(Block(document, k + 1, text, skip, status))
        k = end + 1
    return blocks


BLOCKS = [block for document in DOCUMENTS for block in shell_blocks(document)]


@pytest.fixture(scope="module")
def workdirs(tmp_path_factory: pytest.TempPathFactory) -> dict[Path, Path]:
    """Document -> its working directory, a checkout after installation (see above)."""
    out = {}
    for document in DOCUMENTS:
        work = tmp_path_factory.mktemp(document.stem)
        for entry in ROOT.iterdir():
            if entry.name not in _NOT_LINKED:
                (work / entry.name).symlink_to(entry)
        (work / ".venv").symlink_to(Path(sys.executable).parent.parent)
        out[document] = work
    return out


def test_the_documents_have_shell_blocks_and_most_run() -> None:
    run = [b for b in BLOCKS if b.skip is None]
    assert len(run) >= 8
    for document in ("README.md", "docs/tutorial.md", "docs/range-mapping.md"):
        assert any(b.where.startswith(f"{document}:") for b in run), document


def test_the_parser_reads_markers(tmp_path: Path) -> None:
    doc = tmp_path / "doc.md"
    doc.write_text(
        "<!-- docs-test: skip needs pip -->\n```bash\npip x\n```\n"
        "```python\nprint()\n```\n<!-- docs-test: exit 1 -->\n```sh\nfalse\n```\n",
        encoding="utf-8",
    )
    assert [(b.line, b.text, b.skip, b.status) for b in shell_blocks(doc)] == [
        (2, "pip x\n", "needs pip", 0),
        (9, "false\n", None, 1),
    ]


Run = Callable[[Block], "subprocess.CompletedProcess[str]"]


@pytest.fixture(scope="module")
def run(workdirs: dict[Path, Path]) -> Run:
    """Runs a block in its document's directory, once: later tests read its outputs."""
    done: dict[str, subprocess.CompletedProcess[str]] = {}
    env = {
        **os.environ,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
        "MPLBACKEND": "Agg",
    }

    def run_once(block: Block) -> subprocess.CompletedProcess[str]:
        if block.where not in done:
            done[block.where] = subprocess.run(
                ["bash", "-e", "-o", "pipefail", "-c", block.text],
                cwd=workdirs[block.document],
                env=env,
                capture_output=True,
                text=True,
                timeout=600,
            )
        return done[block.where]

    return run_once


@pytest.mark.parametrize("block", BLOCKS, ids=[b.where for b in BLOCKS])
def test_the_block_runs_as_printed(block: Block, run: Run) -> None:
    if block.skip is not None:
        pytest.skip(f"{block.where}: {block.skip}")
    proc = run(block)
    assert proc.returncode == block.status, (
        f"{block.where} exited {proc.returncode}, expected {block.status}\n"
        f"--- block\n{block.text}--- stdout\n{proc.stdout[-3000:]}--- stderr\n{proc.stderr[-3000:]}"
    )


#: The README's demo (as the Makefile's ``demo``): every setting chosen from the data.
DEMO = "sosbox map $D/ranges.csv --truth $D/beacons.csv --trajectory $D/trajectory.csv"


def test_only_the_readme_demo_writes_the_demo_outputs() -> None:
    writers = [b for b in BLOCKS if "out/plaza1." in b.text]
    assert writers
    for block in writers:
        assert block.document.name == "README.md", block.where
        assert "make demo" in block.text or DEMO in " ".join(block.text.split()), block.where


def test_the_first_range_mapping_command_finds_every_beacon(
    run: Run, workdirs: dict[Path, Path]
) -> None:
    document = ROOT / "docs" / "range-mapping.md"
    first = next(b for b in BLOCKS if b.document == document and b.skip is None)
    proc = run(first)
    assert proc.returncode == 0, proc.stderr
    output = re.search(r"-o (\S+\.json)\b", first.text)
    assert output, first.text
    beacons = json.loads((workdirs[document] / output[1]).read_text())["beacons"]
    found = [(b["id"], b["status"], b["contains_truth"]) for b in beacons]
    assert found == [(b["id"], "ok", True) for b in beacons] and len(found) == 4, found


_ACTIVATE = ". .venv/bin/activate"
_INLINE_COMMAND = re.compile(r"`sosbox [a-z-]")
_SHELL_COMMAND = re.compile(r"(?:^|[|;&(])\s*sosbox\b")


def first_bare_command(document: Path, start: int = 1) -> int | None:
    """The line of the first bare ``sosbox`` command from line ``start`` on, if any.

    A shell line that starts a command with ``sosbox`` (not ``.venv/bin/sosbox``)
    or inline code such as ``sosbox map`` anywhere.
    """
    shell = {
        b.line + 1 + k for b in shell_blocks(document) for k in range(len(b.text.splitlines()))
    }
    lines = document.read_text(encoding="utf-8").splitlines()
    for n, line in enumerate(lines[start - 1 :], start):
        code = line.split("#", 1)[0] if n in shell else ""
        if _SHELL_COMMAND.search(code) or _INLINE_COMMAND.search(line):
            return n
    return None


SETUP_PAGES = {
    "README.md": "## Quick start",
    "docs/index.md": "",
    "docs/tutorial.md": "",
    "docs/range-mapping.md": "",
    "docs/howto-constraint-plugin.md": "",
}


@pytest.mark.parametrize("name", sorted(SETUP_PAGES))
def test_activation_comes_before_the_first_bare_sosbox(name: str) -> None:
    document = ROOT / name
    lines = document.read_text(encoding="utf-8").splitlines()
    start = next(n for n, line in enumerate(lines, 1) if line.startswith(SETUP_PAGES[name]))
    bare = first_bare_command(document, start)
    assert bare is not None, f"{name}: no bare sosbox command"
    told = next((n for n, line in enumerate(lines, 1) if n >= start and _ACTIVATE in line), None)
    assert told is not None and told < bare, (
        f"{name}:{bare} runs a bare sosbox before the page says to activate .venv ({told})"
    )


def test_the_bare_command_finder(tmp_path: Path) -> None:
    doc = tmp_path / "doc.md"
    doc.write_text(
        "sosbox is a library; the `sosbox` group.\n"  # 1: prose, not commands
        "```bash\n.venv/bin/sosbox map x  # sosbox y\n```\n"  # 3: the full path
        "```python\nimport sosbox\n```\n"  # 6
        "```bash\nls | sosbox map\n```\n"  # 9: a bare command
        "then `sosbox plugins`\n",  # 11
        encoding="utf-8",
    )
    assert first_bare_command(doc) == 9
    assert first_bare_command(doc, 10) == 11
