"""The edges of mrtm.tools: lazy names, failure messages, argument checks of the Python
API (the CLI checks the same earlier), verdict-only comparisons, the pytest plugin's
options and a user rule that crashes inside the plugin."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest

from mrtm.cli import main
from mrtm.model import ConfigError, UnknownNameError
from mrtm.properties.check import DEFAULT_BUDGET
from mrtm.tools import ci, compare
from mrtm.tools.ci import Outcome, check_rule, pytest_suite
from mrtm.tools.compare import compare_rules

# ------------------------------------------------------------- mrtm.tools names


def test_the_package_names_are_the_modules_functions() -> None:
    import mrtm.tools as tools

    assert tools.check_rule is ci.check_rule
    assert tools.pytest_suite is ci.pytest_suite
    assert tools.compare_rules is compare.compare_rules
    with pytest.raises(AttributeError, match=r"^module 'mrtm.tools' has no attribute 'nope'$"):
        tools.nope  # noqa: B018


def test_importing_the_package_loads_nothing_until_a_name_is_used() -> None:
    """The plugin imports mrtm.tools in every pytest run: that must stay cheap."""
    code = textwrap.dedent(
        """
        import sys
        import mrtm.tools
        heavy = ("mrtm.tools.ci", "mrtm.tools.compare", "mrtm.properties", "z3")
        print(sorted(m for m in heavy if m in sys.modules))
        from mrtm.tools import compare_rules
        print(compare_rules.__module__, "mrtm.tools.compare" in sys.modules)
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == ["[]", "mrtm.tools.compare True"]


# ------------------------------------------------------------- Outcome messages


def test_a_bare_outcome_message_is_the_verdict_and_the_method() -> None:
    o = Outcome("myrule", "no_death", "unknown", "holds", "Hypothesis ci: budget spent", "", 1.0)
    assert not o.ok
    assert o.message() == (
        "mrtm: myrule: no_death: unknown, expected holds\n  method:  Hypothesis ci: budget spent"
    )


def test_long_details_are_clipped_in_the_message() -> None:
    o = Outcome("r", "p", "violated", "violated", "m", "x" * 700, 1.0, trace="t.json")
    assert o.ok
    lines = o.message().splitlines()
    assert lines[2] == "  details: " + "x" * 597 + "..."
    assert lines[3] == "  trace:   t.json"


def test_a_vanished_violation_says_so_and_names_no_trace() -> None:
    """Expecting a violation of a rule that holds: the fix hint, no step, no trace."""
    result = check_rule(
        "sound", properties=["merge_commutative"], traces=None,
        expected={"merge_commutative": "violated"},
    )  # fmt: skip
    assert not result.ok
    (o,) = result.failures
    assert (o.verdict, o.expected, o.trace, o.step) == ("holds", "violated", None, "")
    lines = o.message().splitlines()
    assert lines[:2] == [
        "mrtm: sound: merge_commutative: holds, expected violated",
        "  the expected violation is gone: if the rule was fixed, expect holds",
    ]
    assert not any(ln.startswith(("  trace:", "  at step")) for ln in lines)
    head = result.summary().splitlines()[0]
    assert head.startswith("mrtm check sound: 0/1 verdicts as expected in ")
    # only the checked properties have an outcome
    with pytest.raises(UnknownNameError) as err:
        result.outcome("no_death")
    assert str(err.value) == "unknown checked property 'no_death'; available=['merge_commutative']"


def test_a_suite_of_an_unknown_property_is_refused_when_defined() -> None:
    with pytest.raises(UnknownNameError, match=r"^unknown property 'no_deth'; available=\["):
        pytest_suite("sound", properties=["merge_commutative", "no_deth"])


# ------------------------------------------------------------- compare_rules


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"trials": 0}, "trials and iterations must be at least 1, got 0, 10000"),
        ({"iterations": 0}, "trials and iterations must be at least 1, got 20, 0"),
        ({"jobs": 0}, "jobs must be at least 1, got 0"),
        ({"budget": 0.0}, "budget must be positive, got 0.0"),
        ({"experiments": [1, 7]}, "unknown experiment 7; available=[1, 2, 3, 4, 5, 6]"),
    ],
)
def test_compare_rules_refuses_bad_arguments_before_any_work(
    kwargs: dict[str, Any], message: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    def reached(*args: object, **kw: object) -> None:
        pytest.fail("the comparison started")

    monkeypatch.setattr(compare, "resolve_target", reached)
    with pytest.raises(ConfigError) as err:
        compare_rules("sound", "lww", **kwargs)
    assert str(err.value) == message


def test_a_verdicts_only_comparison_has_no_metrics() -> None:
    comp = compare_rules(
        "sound", "cbaa", properties=["merge_commutative"], run_metrics=False
    )
    assert comp.a.trials == {} == comp.b.trials and comp.metric_seconds == 0.0
    assert [(r["a"], r["b"]) for r in comp.verdict_rows()] == [("holds", "violated")]
    text = comp.format()
    assert "merge_commutative  holds      violated   <- differs" in text
    assert "Table 2 metrics" not in text
    doc = comp.to_dict()
    assert doc["metrics"] == [] and doc["trials_data"] == {"sound": [], "cbaa": []}
    assert set(doc["reports"]) == {"sound", "cbaa"}


@pytest.mark.untraced
def test_cli_compare_without_outputs_prints_only_the_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    argv = ["compare", "sound", "cbaa", "--no-metrics", "--properties", "merge_commutative"]
    assert main(argv) == 0
    cap = capsys.readouterr()
    lines = cap.out.splitlines()
    assert lines[0] == "mrtm compare sound cbaa"
    assert "  merge_commutative  holds      violated   <- differs" in lines
    assert not any(ln.startswith("wrote") for ln in lines) and cap.err == ""
    assert list(tmp_path.iterdir()) == []  # no trace or JSON unless asked


@pytest.mark.untraced
def test_cli_compare_verdicts_only_writes_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--no-metrics --json used to end in an internal error (KeyError in metric_rows)."""
    out = tmp_path / "c.json"
    argv = ["compare", "sound", "cbaa", "--no-metrics", "--properties", "merge_commutative",
            "--json", str(out)]  # fmt: skip
    assert main(argv) == 0
    assert capsys.readouterr().out.splitlines()[-1] == f"wrote {out}"
    doc = json.loads(out.read_text())
    assert doc["metrics"] == [] and doc["verdicts"][0]["b"] == "violated"


def test_cli_compare_metrics_only_writes_no_traces(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--traces without a check: the folder is prepared, there is nothing to put in it."""
    traces = tmp_path / "tr"
    argv = ["compare", "sound", "lww", "--no-check", "--trials", "1", "--iterations", "30",
            "--experiments", "1", "--jobs", "1", "--traces", str(traces)]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "Property verdicts" not in out and "experiment 1 (" in out
    assert "Table 2 metrics: 1 trials (seeds 101, the same for both), 30 iterations" in out
    assert "wrote" not in out
    assert traces.is_dir() and list(traces.iterdir()) == []


# ------------------------------------------------------------- the pytest plugin


class _Config:
    """What the plugin reads of a pytest config: its options."""

    def __init__(self, **options: Any) -> None:
        self.options = {
            "mrtm_rule": [],
            "mrtm_properties": None,
            "mrtm_budget": None,
            "mrtm_settings": "ci",
            "mrtm_expiration": None,
            "mrtm_traces": "traces-out",
            **options,
        }

    def getoption(self, name: str) -> Any:
        return self.options[name]


@pytest.mark.parametrize(
    "given, expiration", [(None, "default"), ("off", None), ("0", 0), ("12", 12)]
)
def test_plugin_expiration_option(given: str | None, expiration: Any) -> None:
    from mrtm.tools.pytest_plugin import _kwargs

    assert _kwargs(_Config(mrtm_expiration=given))["expiration"] == expiration


def test_plugin_options_become_check_rule_arguments() -> None:
    from mrtm.tools.pytest_plugin import _kwargs

    assert _kwargs(_Config()) == {
        "properties": None,
        "budget": DEFAULT_BUDGET,
        "settings": "ci",
        "expiration": "default",
        "traces": "traces-out",
    }
    got = _kwargs(_Config(mrtm_properties=" no_death, ,merge_commutative ", mrtm_budget=2.5))
    assert got["properties"] == ["no_death", "merge_commutative"] and got["budget"] == 2.5


@pytest.mark.parametrize(
    "options, message",
    [
        ({"mrtm_expiration": "-1"}, "--mrtm-expiration takes a non-negative integer or 'off', got '-1'"),
        ({"mrtm_expiration": "soon"}, "--mrtm-expiration takes a non-negative integer or 'off', got 'soon'"),
        ({"mrtm_budget": 0.0}, "--mrtm-budget must be positive, got 0.0"),
        ({"mrtm_budget": -3.0}, "--mrtm-budget must be positive, got -3.0"),
    ],
)  # fmt: skip
def test_plugin_bad_options_are_config_errors(options: dict[str, Any], message: str) -> None:
    from mrtm.tools.pytest_plugin import _kwargs

    with pytest.raises(ConfigError) as err:
        _kwargs(_Config(**options))
    assert str(err.value) == message


def test_plugin_header_only_when_checking() -> None:
    from mrtm.tools.pytest_plugin import pytest_report_header

    assert pytest_report_header(_Config()) == []  # type: ignore[arg-type]
    config = _Config(mrtm_rule=["sound", "my:rule"], mrtm_traces="out")
    assert pytest_report_header(config) == [  # type: ignore[arg-type]
        "mrtm: checking sound, my:rule (all properties); traces in out"
    ]
    config = _Config(mrtm_rule=["sound"], mrtm_properties="no_death")
    assert pytest_report_header(config) == [  # type: ignore[arg-type]
        "mrtm: checking sound (no_death); traces in traces-out"
    ]


CRASHY = """
from mrtm.model import MergeRule


def _merge(ops, a, b, i, j, now):
    raise RuntimeError("my merge has a bug")


crashy = MergeRule("crashy", _merge, "a rule whose merge raises")
"""


from test_rule_ci import _pytest  # noqa: E402  (one way to run pytest in a user's repo)


def test_plugin_shows_the_traceback_of_a_rule_that_crashes(tmp_path: Path) -> None:
    """A wrong verdict is a few lines; a rule that raises is a bug in the rule, and the
    failure is pytest's usual report with the rule's own line in it."""
    (tmp_path / "myrules.py").write_text(CRASHY)
    proc = _pytest(
        tmp_path, "--mrtm-rule", "myrules:crashy", "--mrtm-properties", "merge_commutative",
        "--mrtm-budget", "5", "--mrtm-expiration", "3", "--rootdir", str(tmp_path),
    )  # fmt: skip
    out = proc.stdout
    assert proc.returncode == 1, out + proc.stderr
    assert "1 failed" in out and "FAILED mrtm/myrules:crashy::merge_commutative" in out
    assert "mrtm: checking myrules:crashy (merge_commutative); traces in traces-out" in out
    assert 'raise RuntimeError("my merge has a bug")' in out
    assert "E       RuntimeError: my merge has a bug" in out
    assert "myrules.py:6: RuntimeError" in out
    assert not (tmp_path / "traces-out").exists()
