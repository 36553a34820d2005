"""The README's "Command line and Python" section runs as written.

Python blocks are executed (their asserts are the checks). In shell blocks, each ``$ command`` runs
through the shell in one temporary directory per block, with this environment's ``flatcad`` first on
PATH, and its standard output must match the lines shown under it, where ``...`` stands for any text.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
SECTION = "## Command line and Python"
BIN = Path(sys.executable).parent


def _section() -> str:
    text = README.read_text(encoding="utf-8")
    start = text.index(SECTION + "\n")
    end = text.find("\n## ", start + len(SECTION))
    return text[start:end if end >= 0 else len(text)]


def _blocks(language: str) -> list[str]:
    return [m.group(1) for m in re.finditer(rf"^```{language}\n(.*?)^```$", _section(), re.S | re.M)]


def _commands(block: str) -> list[tuple[str, str]]:
    """(command, expected output) pairs of a shell block."""
    pairs: list[tuple[str, list[str]]] = []
    for line in block.splitlines():
        if line.startswith("$ "):
            pairs.append((line[2:], []))
        else:
            assert pairs, f"output before any command: {line!r}"
            pairs[-1][1].append(line)
    return [(cmd, "\n".join(out)) for cmd, out in pairs]


def _matches(expected: str, actual: str) -> bool:
    pattern = ".*?".join(re.escape(part) for part in expected.split("..."))
    return re.fullmatch(pattern, actual, re.S) is not None


def test_the_section_has_examples() -> None:
    assert len(_blocks("python")) >= 2
    commands = [c for block in _blocks("sh") for c, _ in _commands(block)]
    for sub in ("qe", "feasible-set", "check", "points", "plot"):
        assert any(c.startswith(f"flatcad {sub} ") for c in commands), sub


def test_python_examples() -> None:
    """The blocks run in order in one namespace, as in one session (a later block may use an earlier name)."""
    namespace: dict[str, object] = {"__name__": "readme_example"}
    for index, code in enumerate(_blocks("python")):
        exec(compile(code, f"README.md python block {index}", "exec"), namespace)


def test_readme_figures_exist_and_are_regenerated_by_their_script() -> None:
    text = README.read_text(encoding="utf-8")
    names = re.findall(r"!\[[^\]]*\]\((docs/figures/[^)]+)\)", text)
    assert len(names) >= 3
    root = README.parent
    # the page's screenshot is taken by tests/service/test_page_browser.py (FLATCAD_PAGE_SCREENSHOT)
    shots = [n for n in names if n.endswith(".png")]
    assert shots == ["docs/figures/page.png"]
    assert (root / shots[0]).read_bytes().startswith(b"\x89PNG") and (root / shots[0]).stat().st_size > 50_000
    figures = [n for n in names if n not in shots]
    for name in figures:
        data = (root / name).read_bytes()
        assert data.startswith(b"<?xml") and b"<svg" in data and len(data) > 10_000, name
    sys.path.insert(0, str(root / "docs" / "figures"))
    try:
        import make_figures
    finally:
        sys.path.pop(0)
    made = make_figures.figures()
    assert {f"docs/figures/{n}" for n in made} == set(figures)
    for data in made.values():
        assert data.startswith(b"<?xml") and len(data) > 10_000


@pytest.mark.slow  # a few seconds per command: each starts a Python process (tests/test_cli.py runs main in-process)
@pytest.mark.parametrize("index", range(len(_blocks("sh"))))
def test_command_line_example(index: int, tmp_path: Path) -> None:
    assert (BIN / "flatcad").exists(), "the flatcad console script is not installed (pip install -e .)"
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
           "FLATCAD_CACHE_PATH": str(tmp_path / "cache.sqlite3")}
    for command, expected in _commands(_blocks("sh")[index]):
        run = subprocess.run(command, shell=True, cwd=tmp_path, env=env, capture_output=True, text=True,
                             timeout=600)
        assert run.returncode == 0, (command, run.stderr)
        actual = run.stdout.rstrip("\n")
        assert _matches(expected, actual), f"$ {command}\nexpected:\n{expected}\nactual:\n{actual[:3000]}"
