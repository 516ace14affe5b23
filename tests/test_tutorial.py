"""The tutorial (docs/tutorial/): every code block runs, every exercise has a checked
solution, every figure is produced by mrtm.tools.figures."""

from __future__ import annotations

import re
import struct
import sys
from pathlib import Path

import pytest

from mrtm.tools.figures import FIGURES, SLOW, make_figures

TUTORIAL = Path(__file__).resolve().parents[1] / "docs" / "tutorial"
CHAPTERS = sorted(TUTORIAL.glob("0*.md"))
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
IMAGE = re.compile(r"!\[[^\]]*\]\(figures/([^)]+)\)")


def blocks(chapter: Path) -> list[str]:
    return BLOCK.findall(chapter.read_text())


def test_five_chapters() -> None:
    assert [c.name[:2] for c in CHAPTERS] == ["01", "02", "03", "04", "05"]


#: Chapter 5 checks a rule of its own with the full count budgets (~2 minutes under
#: coverage): as a reader runs it, it is slow; the default run has it with small ones.
CHECKING = "05-design-your-own-rule"


@pytest.mark.untraced  # the chapters call the API the other tests cover
@pytest.mark.parametrize(
    "chapter",
    [pytest.param(c, id=c.stem, marks=pytest.mark.slow if c.stem == CHECKING else ())
     for c in CHAPTERS],
)  # fmt: skip
def test_chapter_code_runs_in_order(
    chapter: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A block whose first line is ``# file: NAME`` is saved as NAME (a reader saves it);
    the others run, in order, in one fresh namespace, in an empty folder that is on
    ``sys.path`` as a reader's working folder is."""
    _run_chapter(chapter, tmp_path, monkeypatch)


@pytest.mark.untraced
def test_the_checking_chapter_runs_in_order_with_small_budgets(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, small_searches: None
) -> None:
    """Chapter 5 as above, its checks in this process with small count budgets (the
    bounded searches to 2 iterations, Hypothesis 40 schedules; the pair is still
    exhausted, z3's BMC has its full depths and outlasts the searches): every verdict
    the chapter asserts is still reached.  Its ``pytest`` subprocess checks with the
    full budgets."""
    (chapter,) = [c for c in CHAPTERS if c.stem == CHECKING]
    _run_chapter(chapter, tmp_path, monkeypatch)


def _run_chapter(chapter: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.syspath_prepend(str(tmp_path))
    modules = set(sys.modules)
    namespace: dict[str, object] = {"__name__": "__tutorial__"}
    code = blocks(chapter)
    assert code, f"{chapter.name} has no python blocks"
    try:
        _run_blocks(chapter, code, namespace, tmp_path)
    finally:  # the chapter's own modules (myrules.py, ...) do not outlive it
        for name in set(sys.modules) - modules:
            if getattr(sys.modules[name], "__file__", "") and str(tmp_path) in str(
                sys.modules[name].__file__
            ):
                del sys.modules[name]


def _run_blocks(chapter: Path, code: list[str], namespace: dict[str, object], cwd: Path) -> None:
    for k, src in enumerate(code):
        first, _, rest = src.partition("\n")
        if first.startswith("# file: "):
            (cwd / first[len("# file: ") :].strip()).write_text(rest)
            continue
        try:
            exec(compile(src, f"{chapter.name}[block {k}]", "exec"), namespace)
        except Exception as exc:  # name the block that failed
            raise AssertionError(f"{chapter.name}, block {k} failed: {exc!r}\n{src}") from exc


@pytest.mark.parametrize("chapter", CHAPTERS, ids=[c.stem for c in CHAPTERS])
def test_every_exercise_has_a_checked_solution(chapter: Path) -> None:
    text = chapter.read_text()
    exercises = re.findall(r"^### Exercise", text, re.M)
    solutions = re.findall(r"<details><summary>Solution</summary>(.*?)</details>", text, re.S)
    assert exercises and len(exercises) == len(solutions), chapter.name
    for sol in solutions:
        code = BLOCK.findall(sol)
        assert code and any("assert" in c for c in code), f"{chapter.name}: unchecked solution"


def _referenced() -> set[str]:
    names = set()
    for md in TUTORIAL.rglob("*.md"):
        names |= set(IMAGE.findall(md.read_text()))
    return names


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", head[16:24])


def test_every_figure_is_made_by_the_project_and_committed() -> None:
    shown = _referenced()
    assert shown, "the tutorial shows figures"
    assert shown <= set(FIGURES), f"not made by mrtm.tools.figures: {shown - set(FIGURES)}"
    assert set(FIGURES) <= shown, f"made but never shown: {set(FIGURES) - shown}"
    for name in shown:
        w, h = _png_size(TUTORIAL / "figures" / name)
        assert w > 300 and h > 200


@pytest.mark.untraced
def test_the_quick_figures_regenerate(tmp_path: Path) -> None:
    quick = sorted(set(FIGURES) - SLOW)
    for path in make_figures(tmp_path, quick):
        w, h = _png_size(path)
        assert w > 300 and h > 200


@pytest.mark.slow
def test_every_figure_regenerates(tmp_path: Path) -> None:
    written = make_figures(tmp_path)
    assert {p.name for p in written} == _referenced()
    for path in written:
        assert _png_size(path) == _png_size(TUTORIAL / "figures" / path.name)
