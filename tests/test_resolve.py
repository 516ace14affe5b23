"""Rule specs resolve the same way for every command (mrtm.model.resolve_rule)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from mrtm.model import ConfigError, MergeRule, Profile, UnknownNameError, resolve_rule
from mrtm.properties.examples import farther_keeps, sound_copy


def test_objects_names_and_specs() -> None:
    assert resolve_rule(farther_keeps) is farther_keeps
    p = resolve_rule(sound_copy)
    assert isinstance(p, Profile) and p.merge is sound_copy and p.expiry.name == "sound"
    assert resolve_rule("authors").name == "authors"
    assert resolve_rule("mrtm.properties.examples:farther_keeps") is farther_keeps


@pytest.mark.parametrize(
    "spec, error, message",
    [
        ("", ConfigError, "empty rule name"),
        ("   ", ConfigError, "empty rule name"),
        (":", ConfigError, "bad rule spec"),
        ("a:b:c", ConfigError, "bad rule spec"),
        ("./mine.py:rule", ConfigError, r"mine:rule for \./mine\.py"),
        ("no_such_module_xyz:r", ConfigError, "cannot import rule module"),
        ("mrtm.properties.examples:nothere", UnknownNameError, "farther_keeps"),
        ("mrtm.properties.examples:Any", ConfigError, "a rule must be"),
        ("nope", UnknownNameError, "available="),
    ],
)
def test_bad_specs_say_what_is_wrong(spec: str, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        resolve_rule(spec)
    with pytest.raises(ConfigError, match="a rule is a name"):
        resolve_rule(42)  # type: ignore[arg-type]


def test_a_module_in_the_current_folder_and_its_errors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "cwdrules_ok.py").write_text(
        "from mrtm.model import MERGE_RULES, MergeRule\n"
        "mine = MergeRule('mine', MERGE_RULES['sound'].merge, 'x')\n"
    )
    (tmp_path / "cwdrules_raises.py").write_text("value = 1\nboom = 1 / 0\n")
    (tmp_path / "cwdrules_syntax.py").write_text("def (:\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    assert isinstance(resolve_rule("cwdrules_ok:mine").merge, MergeRule)
    with pytest.raises(ConfigError, match=r"failed to import \(line 2\): ZeroDivisionError"):
        resolve_rule("cwdrules_raises:boom")
    with pytest.raises(ConfigError, match=r"\(line 1\): SyntaxError"):
        resolve_rule("cwdrules_syntax:x")
