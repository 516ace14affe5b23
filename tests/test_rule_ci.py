"""Merge-rule CI: ``check_rule``, the pytest plugin (``--mrtm-rule``) and ``pytest_suite``.

The plugin and the suite factory run in a subprocess in a temporary folder that
plays a user's repository (its own rule module, its own tests).
"""

from __future__ import annotations

import json
import os
import re
import site
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import pytest

from mrtm.cli import main
from mrtm.model import get_profile
from mrtm.properties import replay_violation
from mrtm.properties.check import Counterexample
from mrtm.properties.examples import farther_keeps
from mrtm.tools.ci import check_rule, parse_expectations, trace_path
from mrtm.traces.format import load_trace

RULES = """
from mrtm.model import MERGE_RULES, MergeRule
from mrtm.properties.examples import farther_keeps

broken = farther_keeps  # the closer robot yields: caught by no_double_pick
good = MergeRule("good", MERGE_RULES["sound"].merge, "the sound merge, renamed")
"""

SUITES = """
from mrtm.tools import pytest_suite

TestBroken = pytest_suite("myrules:broken", properties=["no_double_pick"])
"""


def _pytest(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    plugin = [] if any(e.name == "mrtm" for e in entry_points(group="pytest11")) else [
        "-p", "mrtm.tools.pytest_plugin"
    ]  # fmt: skip
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *plugin, *args],
        cwd=cwd, capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip


@pytest.fixture
def user_repo(tmp_path: Path) -> Path:
    """A user's repository: its own rule module at the top."""
    (tmp_path / "myrules.py").write_text(textwrap.dedent(RULES))
    return tmp_path


# ------------------------------------------------------------------ python API


@pytest.mark.untraced
def test_check_rule_outcome_message_and_trace(tmp_path: Path, small_budgets: None) -> None:
    rule = "mrtm.properties.examples:farther_keeps"
    result = check_rule(rule, properties=["no_double_pick"], traces=tmp_path)
    assert not result.ok and result.manifest_key == f"rule:{rule}"
    (o,) = result.failures
    assert (o.property, o.verdict, o.expected) == ("no_double_pick", "violated", "holds")
    assert o.trace == str(trace_path(tmp_path, rule, "no_double_pick"))
    msg = o.message()
    assert "no_double_pick: violated, expected holds" in msg
    assert "Exchange(" in msg and "believes:" in msg and f"trace:   {o.trace}" in msg
    trace = load_trace(o.trace)
    ce = Counterexample(trace.property, trace.target, trace.params, trace.initial,
                        list(trace.actions), trace.step, list(trace.digests), trace.method)  # fmt: skip
    assert replay_violation(ce, farther_keeps) == trace.step
    assert check_rule(rule, properties=["no_double_pick"], traces=tmp_path) is result


@pytest.mark.untraced
def test_same_verdicts_and_traces_as_mrtm_check(tmp_path: Path, capsys, small_budgets) -> None:
    rule = "mrtm.properties.examples:farther_keeps"
    props = ["no_double_pick", "merge_commutative"]
    report = tmp_path / "check.json"
    code = main(["check", "--rule", rule, "--properties", *props, "--budget", "300",
                 "--json", str(report), "--traces", str(tmp_path / "cli")])  # fmt: skip
    capsys.readouterr()
    assert code == 1
    result = check_rule(rule, properties=props, traces=tmp_path / "api")
    cli = {v["property"]: v for v in json.loads(report.read_text())["verdicts"]}
    assert {p: v["verdict"] for p, v in cli.items()} == result.report.as_table()
    assert {p: v["expected"] for p, v in cli.items()} == {
        o.property: o.expected for o in result.outcomes
    }
    o = result.outcome("no_double_pick")
    assert Path(cli["no_double_pick"]["trace"]).name == Path(o.trace).name
    # the same kind of file: both load, name the rule and the property, and replay
    for path in (cli["no_double_pick"]["trace"], o.trace):
        trace = load_trace(path)
        assert (trace.target, trace.property) == (rule, "no_double_pick")
        ce = Counterexample(trace.property, trace.target, trace.params, trace.initial,
                            list(trace.actions), trace.step, list(trace.digests), trace.method)  # fmt: skip
        assert replay_violation(ce, farther_keeps) == trace.step


def test_expectations_parse_and_override(small_budgets: None) -> None:
    assert parse_expectations(["no_death=violated"]) == {"no_death": "violated"}
    from mrtm.model import ConfigError, UnknownNameError

    with pytest.raises(ConfigError):
        parse_expectations(["no_death"])
    with pytest.raises(ConfigError):
        parse_expectations(["no_death=broken"])
    with pytest.raises(UnknownNameError):
        parse_expectations(["no_deth=holds"])
    pinned = check_rule(farther_keeps, properties=["no_double_pick"], traces=None,
                        expected={"no_double_pick": "violated"})  # fmt: skip
    assert pinned.ok and pinned.outcomes[0].trace is None


def test_builtin_profiles_expect_the_manifest() -> None:
    result = check_rule("authors", properties=["merge_commutative"], traces=None)
    assert result.ok and result.outcomes[0].verdict == "violated"
    assert get_profile("authors").name == result.target


# ------------------------------------------------------------- pytest entry points


@pytest.mark.untraced
def test_broken_rule_fails_in_the_plugin_and_the_suite(user_repo: Path) -> None:
    run = user_repo
    (run / "test_rule_suite.py").write_text(SUITES)
    proc = _pytest(
        run, "--mrtm-rule", "myrules:broken", "--mrtm-properties", "no_double_pick,merge_commutative",
        "--mrtm-budget", "300", "--junitxml", "junit.xml", "--rootdir", str(run),
    )  # fmt: skip
    out = proc.stdout
    assert proc.returncode == 1, out + proc.stderr
    assert "2 failed, 1 passed" in out
    # readable: the message, no traceback
    assert "mrtm: myrules:broken: no_double_pick: violated, expected holds" in out
    assert "Traceback" not in out and "def runtest" not in out
    assert "robot 0 believes:" in out
    # the trace artifact, where mrtm check would write it
    trace = run / "traces-out" / "myrules_broken-no_double_pick.json"
    assert trace.exists() and load_trace(trace).property == "no_double_pick"
    assert f"trace:   traces-out/{trace.name}" in out
    # JUnit for CI systems: one testcase per property, the trace as a property
    suite = ET.parse(run / "junit.xml").getroot().find("testsuite")
    assert suite is not None and suite.get("failures") == "2"
    cases = {c.get("name"): c for c in suite.iter("testcase")}
    case = cases["no_double_pick"]
    assert case.get("classname") == "mrtm.myrules:broken"
    assert case.find("failure") is not None
    props = {p.get("name"): p.get("value") for p in case.iter("property")}
    assert props["verdict"] == "violated" and props["trace"].endswith(trace.name)
    assert cases["merge_commutative"].find("failure") is None


def test_sound_passes_and_a_known_bug_can_be_pinned(user_repo: Path) -> None:
    # the plugin's mechanics, on two properties z3 decides (4 s; with no_double_pick,
    # whose searches test_broken_rule_fails_in_the_plugin_and_the_suite runs in the
    # plugin, this test took 117 s of the suite)
    (user_repo / "test_good.py").write_text(
        "from mrtm.tools import pytest_suite\n"
        'TestGood = pytest_suite("myrules:good", properties=["merge_commutative"])\n'
    )
    proc = _pytest(
        user_repo, "--mrtm-rule", "sound", "--mrtm-rule", "myrules:broken",
        "--mrtm-properties", "merge_commutative,closest_keeps", "--mrtm-budget", "300",
        "--mrtm-expect", "myrules:broken::closest_keeps=violated",
        "--junitxml", "junit.xml", "-v",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "5 passed" in proc.stdout and "warning" not in proc.stdout
    assert "mrtm/sound::closest_keeps PASSED" in proc.stdout
    assert "mrtm/myrules:broken::closest_keeps PASSED" in proc.stdout  # pinned
    suite = ET.parse(user_repo / "junit.xml").getroot().find("testsuite")
    assert suite is not None and suite.get("failures") == "0" and suite.get("tests") == "5"
    assert (user_repo / "traces-out" / "myrules_broken-closest_keeps.json").exists()


def test_plugin_usage_errors_are_one_line(user_repo: Path) -> None:
    proc = _pytest(user_repo, "--mrtm-rule", "myrules:nope")
    assert proc.returncode == 4  # pytest's usage error
    assert proc.stderr.strip() == (
        "ERROR: mrtm: unknown rule in myrules 'nope'; available=['broken', 'farther_keeps', 'good']"
    )


def test_plugin_is_registered_and_inert_here(request: pytest.FixtureRequest) -> None:
    """This very session runs with the plugin (entry point ``mrtm``) and no --mrtm-rule."""
    from mrtm.tools.pytest_plugin import MrtmItem

    assert request.config.getoption("mrtm_rule") == []
    assert not any(isinstance(item, MrtmItem) for item in request.session.items)
    assert any(e.name == "mrtm" for e in entry_points(group="pytest11"))


@pytest.mark.slow
def test_sound_passes_the_whole_catalog_in_the_plugin(user_repo: Path) -> None:
    proc = _pytest(user_repo, "--mrtm-rule", "sound", "-q")
    assert proc.returncode == 0, proc.stdout
    assert "14 passed" in proc.stdout


# ------------------------------------------------------------ the CI workflow

ROOT = Path(__file__).resolve().parents[1]


def _scalar(text: str) -> Any:
    text = text.strip()
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "\"'":
        return text[1:-1]
    return text


def parse_workflow(text: str) -> Any:
    """The YAML subset a workflow file uses: block mappings and lists, ``|`` block
    scalars, quoted and plain scalars (flow collections stay strings), ``#`` comments."""
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    pos = 0

    def indent(ln: str) -> int:
        return len(ln) - len(ln.lstrip(" "))

    def block(level: int) -> Any:
        nonlocal pos
        if lines[pos].lstrip().startswith("- "):
            items = []
            while (
                pos < len(lines)
                and indent(lines[pos]) == level
                and lines[pos].lstrip().startswith("- ")
            ):
                # a list item: re-read its first line as a mapping entry two columns in
                lines[pos] = " " * (level + 2) + lines[pos].lstrip()[2:]
                items.append(block(level + 2))
            return items
        out: dict[str, Any] = {}
        while (
            pos < len(lines)
            and indent(lines[pos]) == level
            and not lines[pos].lstrip().startswith("- ")
        ):
            key, _, rest = lines[pos].strip().partition(":")
            rest = rest.strip()
            pos += 1
            if rest == "|":
                body = []
                inner = indent(lines[pos]) if pos < len(lines) else 0
                while pos < len(lines) and indent(lines[pos]) >= inner > level:
                    body.append(lines[pos][inner:])
                    pos += 1
                out[key] = "\n".join(body) + "\n"
            elif rest:
                out[key] = _scalar(rest)
            elif pos < len(lines) and indent(lines[pos]) > level:
                out[key] = block(indent(lines[pos]))
            elif (
                pos < len(lines)
                and indent(lines[pos]) == level
                and lines[pos].lstrip().startswith("- ")
            ):
                out[key] = block(level)
            else:
                out[key] = None
        return out

    return block(0)


def _workflow() -> str:
    doc = (ROOT / "docs" / "ci.md").read_text()
    blocks = re.findall(r"```yaml\n(.*?)```", doc, re.S)
    assert len(blocks) == 1, "docs/ci.md has one workflow"
    return blocks[0]


def test_the_workflow_parser_reads_the_subset() -> None:
    wf = parse_workflow(_workflow())
    job = wf["jobs"]["mrtm"]
    assert job["runs-on"] == "ubuntu-latest" and set(job["env"]) == {
        "MRTM_SPEC", "MRTM_RULE", "MRTM_BUDGET"
    }  # fmt: skip
    steps = job["steps"]
    assert [s.get("uses", "run") .split("@")[0] for s in steps] == [
        "actions/checkout", "actions/setup-python", "run", "run",
        "actions/upload-artifact", "actions/upload-artifact",
    ]  # fmt: skip
    assert steps[1]["with"] == {"python-version": "3.11"}
    assert steps[3]["run"].count("\n") == 3 and steps[4]["if"] == "failure()"
    try:
        import yaml
    except ImportError:  # PyYAML is not a dependency; compare when it is there
        return
    assert yaml.safe_load(_workflow())["jobs"] == wf["jobs"]


def _run_steps(steps: list[dict[str, Any]], env: dict[str, str], cwd: Path) -> bool:
    """Run the ``run:`` steps as GitHub does (bash -eo pipefail), honouring ``if:``;
    the ``uses:`` steps are GitHub's own and are skipped.  True when the job passed."""
    failed = False
    for step in steps:
        cond = step.get("if", "success()")
        if (cond == "failure()" and not failed) or (cond == "success()" and failed):
            continue
        if "run" not in step:
            continue
        proc = subprocess.run(
            ["bash", "--noprofile", "--norc", "-eo", "pipefail", "-c", step["run"]],
            cwd=cwd, env=env, capture_output=True, text=True, timeout=600,
        )  # fmt: skip
        step["output"] = proc.stdout + proc.stderr
        failed = failed or proc.returncode != 0
    return not failed


@pytest.mark.slow  # a venv and a pip install (25 s); its parser: the test above
def test_the_ci_workflow_runs_locally(tmp_path: Path) -> None:
    """The workflow of docs/ci.md, its run: steps executed here.

    Local stand-ins: the install goes into a fresh virtual environment that also sees
    the site packages of the interpreter running this test, after its own (so pip need
    not download mrtm's dependencies: ``PIP_NO_DEPS``), from ``MRTM_SPEC`` = this
    checkout; the budget is small and ``PYTEST_ADDOPTS`` narrows the catalog to two
    properties z3 decides in seconds (the closest-robot clause catches the broken rule),
    to keep the test short: the searches are tested in process.
    """
    job = parse_workflow(_workflow())["jobs"]["mrtm"]
    install = next(s for s in job["steps"] if "pip install" in s.get("run", ""))
    # pytest is not a dependency of mrtm: on a fresh runner the step must install it
    assert "pytest" in install["run"].replace("$MRTM_SPEC", "")
    work = tmp_path / "repo"
    work.mkdir()
    (work / "myrules.py").write_text(textwrap.dedent(RULES) + "rule = good\n")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    # Not ``--system-site-packages``: when this test runs in a virtual environment, those
    # are the base interpreter's, without mrtm's dependencies (z3, numba, ...).  A .pth
    # file names this interpreter's own site directories instead (plain paths: their
    # .pth files, e.g. an editable mrtm, are not processed, so the fresh install wins).
    purelib = subprocess.run(
        [str(venv / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True, capture_output=True, text=True,
    ).stdout.strip()  # fmt: skip
    outer = site.getsitepackages() + ([site.getusersitepackages()] if site.ENABLE_USER_SITE else [])
    (Path(purelib) / "_outer_site_packages.pth").write_text(
        "".join(f"{p}\n" for p in dict.fromkeys(outer) if Path(p).is_dir())
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "MRTM_"))}
    env.update({k: str(v) for k, v in job["env"].items()})
    env.update(
        PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}",
        VIRTUAL_ENV=str(venv),
        MRTM_SPEC=str(ROOT),
        MRTM_BUDGET="300",
        PIP_NO_DEPS="1",
        PYTEST_ADDOPTS="--mrtm-properties closest_keeps,merge_commutative",
    )
    steps = [dict(s) for s in job["steps"]]
    assert _run_steps(steps, env, work), "\n".join(s.get("output", "") for s in steps)
    check = next(s for s in steps if "--mrtm-rule" in s.get("run", ""))
    assert "2 passed" in check["output"] and str(venv) in subprocess.run(
        ["python", "-c", "import mrtm; print(mrtm.__file__)"],
        cwd=work, env=env, capture_output=True, text=True,
    ).stdout  # the workflow's python runs the fresh install  # fmt: skip
    junit = ET.parse(work / "mrtm-junit.xml").getroot().find("testsuite")
    assert junit is not None and junit.get("failures") == "0"
    upload = next(s for s in job["steps"] if s.get("if") == "failure()")
    assert not (work / upload["with"]["path"]).exists()  # nothing to upload

    # the same job with the broken rule: the check fails, the traces are there to upload
    env["MRTM_RULE"] = "myrules:broken"
    steps = [dict(s) for s in job["steps"] if "run" not in s or "--mrtm-rule" in s["run"]]
    assert not _run_steps(steps, env, work)
    check = next(s for s in steps if "run" in s)
    assert "closest_keeps: violated, expected holds" in check["output"]
    traces = sorted((work / upload["with"]["path"]).glob("*.json"))
    assert [t.name for t in traces] == ["myrules_broken-closest_keeps.json"]
    assert load_trace(traces[0]).target == "myrules:broken"
    junit = ET.parse(work / "mrtm-junit.xml").getroot().find("testsuite")
    assert junit is not None and junit.get("failures") == "1"
