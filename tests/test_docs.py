"""The documentation builds and its runnable examples run.

* ``mkdocs build --strict`` (a broken link or a page missing from the nav fails it); skipped when the
  ``docs`` extra (mkdocs, mkdocs-material, mkdocstrings) is not installed.
* Every shell or Python block of the README and ``docs/`` preceded by the line ``<!-- test: run -->``
  runs, as written, in a fresh folder holding what the examples name: ``speech.wav`` (synthetic
  speech-like audio) and ``demo/store.zarr`` (small synthetic BIWI and BEAT datasets). Shell blocks run
  under ``bash -e`` with this interpreter's ``fdtools`` first on PATH, Python blocks with this
  interpreter.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
MARKER = "<!-- test: run -->"
LANGUAGES = {"bash": "shell", "sh": "shell", "shell": "shell", "python": "python"}
FENCE = re.compile(r"^```(\w*)\s*$")


@dataclass(frozen=True)
class Block:
    path: Path
    line: int  # 1-based line of the opening fence
    language: str  # "shell" or "python"
    code: str

    @property
    def id(self) -> str:
        return f"{self.path.relative_to(REPO)}:{self.line}"


def doc_files() -> list[Path]:
    return [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]


def runnable_blocks(path: Path) -> list[Block]:
    """The blocks of ``path`` marked runnable; a marker not followed by a shell or Python fence is an error."""
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks: list[Block] = []
    for i, line in enumerate(lines):
        if line.strip() != MARKER:
            continue
        fence = i + 1
        while fence < len(lines) and not lines[fence].strip():
            fence += 1
        opening = FENCE.match(lines[fence]) if fence < len(lines) else None
        if opening is None or opening.group(1) not in LANGUAGES:
            raise AssertionError(f"{path}:{i + 1}: {MARKER} must precede a ```bash or ```python block")
        end = next((j for j in range(fence + 1, len(lines)) if lines[j].strip() == "```"), None)
        if end is None:
            raise AssertionError(f"{path}:{fence + 1}: unclosed code block")
        blocks.append(Block(path, fence + 1, LANGUAGES[opening.group(1)], "\n".join(lines[fence + 1:end]) + "\n"))
    return blocks


ALL_BLOCKS = [block for path in doc_files() for block in runnable_blocks(path)]


def test_runnable_blocks_are_marked_in_the_readme_and_the_docs():
    """A misspelt marker would silently test nothing: the README and at least two docs pages have some."""
    files = {block.path for block in ALL_BLOCKS}
    assert REPO / "README.md" in files
    assert len(files - {REPO / "README.md"}) >= 2, sorted(str(f) for f in files)
    assert {block.language for block in ALL_BLOCKS} == {"shell", "python"}


def test_a_marker_without_a_code_block_is_an_error(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(f"{MARKER}\nsome prose\n")
    with pytest.raises(AssertionError, match="must precede"):
        runnable_blocks(page)


@pytest.fixture(scope="module")
def examples_folder(tmp_path_factory) -> Path:
    """What the examples name: ``speech.wav`` and ``demo/store.zarr`` (datasets ``biwi`` and ``beat``)."""
    import soundfile as sf

    from fdtools.ingest import ingest
    from fdtools.synth import get_synth

    root = tmp_path_factory.mktemp("doc-examples")
    rate = 16000
    t = np.arange(2 * rate) / rate
    syllables = (np.sin(2 * np.pi * 2.5 * t) > 0) * 0.5  # 2.5 voiced bursts a second, silence between
    sf.write(root / "speech.wav", (syllables * np.sin(2 * np.pi * 140 * t) * (1 + 0.5 * np.sin(2 * np.pi * 600 * t))).astype(np.float32), rate)
    sources = tmp_path_factory.mktemp("doc-sources")
    store = root / "demo" / "store.zarr"
    write, defaults = get_synth("biwi")
    write(sources / "biwi", **{**defaults, "subjects": 2, "sentences": 2, "seconds": 2.0, "vertices": 300})
    ingest("biwi", sources / "biwi", store, name="biwi", options={"vertices": 300})
    write, defaults = get_synth("beat")
    write(sources / "beat", **{**defaults, "seconds": 2.0})
    ingest("beat", sources / "beat", store, name="beat")
    return root


@pytest.mark.parametrize("block", ALL_BLOCKS, ids=[block.id for block in ALL_BLOCKS])
def test_runnable_block_runs(block: Block, examples_folder: Path, tmp_path: Path):
    work = tmp_path / "work"
    shutil.copytree(examples_folder, work)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])), "COLUMNS": "120"}
    command = ["bash", "-euo", "pipefail", "-c", block.code] if block.language == "shell" else [sys.executable, "-c", block.code]
    result = subprocess.run(command, cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, f"{block.id} exited {result.returncode}:\n{block.code}\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}"


def _importable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:  # its parent package is missing
        return False


def test_mkdocs_build_strict(tmp_path):
    """The site builds with --strict: a broken link, a missing page or a bad API reference fails."""
    missing = [m for m in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python") if not _importable(m)]
    if missing:
        pytest.skip(f"the docs extra is not installed (pip install -e '.[docs]'): no {', '.join(missing)}")
    result = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                            cwd=REPO, capture_output=True, text=True, timeout=300, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-5000:]
    assert (tmp_path / "site" / "api" / "store" / "index.html").is_file()
