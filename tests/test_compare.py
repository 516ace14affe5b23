"""``mrtm compare``: verdicts side by side and Table 2 metrics on the same seeds."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from mrtm.cli import main
from mrtm.model import ConfigError, Profile, get_profile
from mrtm.properties.examples import farther_keeps
from mrtm.reference_impl.config import SimConfig
from mrtm.reference_impl.experiments import EXPERIMENTS
from mrtm.reference_impl.fast import simulate_fast
from mrtm.reference_impl.sim import METRICS, simulate_model
from mrtm.tools.compare import compare_rules


def test_verdicts_side_by_side_and_the_same_seeds() -> None:
    comp = compare_rules(
        "sound", "authors", trials=2, iterations=150, experiments=[1, 3],
        properties=["merge_commutative"],
    )  # fmt: skip
    rows = {r["property"]: r for r in comp.verdict_rows()}
    assert rows["merge_commutative"]["a"] == "holds"
    assert rows["merge_commutative"]["b"] == "violated" == rows["merge_commutative"]["expected_b"]
    # the verdicts are those of mrtm check: same manifest key, same method
    assert comp.b.report is not None and comp.b.report.manifest_key == "authors"
    assert rows["merge_commutative"]["method_a"] == "z3: proved for n = 1, 2, 3"
    # both rules ran on exactly the same seeds: trial k of experiment e is seed 101 + k
    for e in (1, 3):
        for k in range(2):
            config = EXPERIMENTS[e].config("authors", 101 + k, 150)
            assert comp.b.trials[(e, k)] == simulate_fast(config).metrics
    table = comp.metric_rows()
    assert len(table) == 2 * len(METRICS)
    text = comp.format()
    assert "merge_commutative" in text and "<- differs" in text and "Treasures completed" in text


@pytest.mark.untraced
def test_a_user_rule_runs_in_the_engine_and_equals_the_model_simulator() -> None:
    comp = compare_rules(
        "mrtm.properties.examples:farther_keeps", "sound", trials=1, iterations=120,
        experiments=[5], run_check=False, jobs=1,
    )  # fmt: skip
    assert not comp.a.builtin and comp.b.builtin and comp.verdict_rows() == []
    config = replace(
        EXPERIMENTS[5].config("sound", 101, 120), profile="farther_keeps", rule=farther_keeps
    )
    assert comp.a.trials[(5, 0)] == simulate_model(config).metrics == simulate_fast(config).metrics


def test_a_config_with_a_rule_validates_and_runs_that_rule() -> None:
    with pytest.raises(ConfigError, match="rule must be"):
        SimConfig(profile="x", rule="sound")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="sensing range"):
        SimConfig(profile="x", rule=farther_keeps, sensing_range=-1)
    # a rule that borrows a built-in name is still its own rule, not the built-in
    impostor = Profile("sound", get_profile("sound").expiry, farther_keeps.merge, "")
    config = SimConfig(profile="sound", rule=impostor, iterations=200, seed=4)
    assert config.protocol is impostor
    assert simulate_fast(config).metrics == simulate_model(config).metrics
    real = simulate_fast(replace(SimConfig(profile="sound"), iterations=200, seed=4))
    assert simulate_fast(config).own_tasks.shape == real.own_tasks.shape
    assert config.to_dict()["profile"] == "sound" and "rule" not in config.to_dict()


def test_cli_compare_prints_and_writes_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "c.json"
    code = main([
        "compare", "sound", "cbaa", "--properties", "merge_commutative",
        "--trials", "1", "--iterations", "100", "--experiments", "2", "--json", str(out),
        "--traces", str(tmp_path / "tr"),
    ])  # fmt: skip
    text = capsys.readouterr().out
    assert code == 0
    assert "merge_commutative" in text and "<- differs" in text and "experiment 2" in text
    doc = json.loads(out.read_text())
    assert doc["a"] == "sound" and doc["b"] == "cbaa" and doc["seeds"] == [101]
    assert doc["verdicts"][0]["b"] == "violated"
    assert (tmp_path / "tr" / "cbaa-merge_commutative.json").exists()


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["compare", "sound", "nope"], "available=["),
        (["compare", "sound", "lww", "--no-check", "--no-metrics"], "nothing to compare"),
        (["compare", "sound", "lww", "--experiments", "9"], "unknown experiment"),
        (["compare", "sound", "lww", "--trials", "0"], "must be in 1..1,000,000"),
        (["compare", "sound", "lww", "--budget", "nan"], "must be a finite number above 0"),
        (["compare", "sound", ""], "empty rule name"),
        (["compare", "sound", "no_such_module_xyz:r"], "cannot import"),
    ],
)
def test_cli_usage_errors(argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    assert needle in capsys.readouterr().err


@pytest.mark.slow
def test_default_compare_of_sound_and_authors(tmp_path: Path) -> None:
    # its time is benchmarks/bench_compare.py's figure, not a test's (a loaded machine
    # made the 2-minute bound of this test fail)
    proc = subprocess.run(
        [sys.executable, "-m", "mrtm", "compare", "sound", "authors"],
        capture_output=True, text=True, cwd=tmp_path, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "owner_authority" in proc.stdout and "experiment 6" in proc.stdout
