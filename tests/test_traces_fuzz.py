"""Malformed trace files: Hypothesis makes them, the loader rejects every one cleanly.

Five families of bad files, each drawn ``max_examples`` times under the ``ci``
settings profile (250, derandomized), so one run writes and loads at least
5 x 250 = 1,250 bad files: wrong JSON kinds at any field, missing or unknown
keys, truncated or non-UTF-8 text, inconsistent contents (digests that do not
match a replay, robot ids and place codes out of range, unknown action types,
wrong versions, ...), and random JSON documents.  Every one must raise a
:class:`TraceError` whose message starts with the file and names a JSON path;
any other exception fails the test.  A few go through the CLI (one line, exit 2,
no traceback).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrtm.cli import main
from mrtm.properties.catalog import CATALOG, WITNESSES
from mrtm.properties.hyp import get_settings
from mrtm.traces.corpus import corpus_dir
from mrtm.traces.format import TraceError, load_trace

CI = get_settings("ci")
BASES = ["printed-no_permanent_deadlock.json", "authors-owner_authority.json",
         "printed-merge_idempotent.json", "authors-merge_commutative.json"]  # fmt: skip
#: Keys whose removal leaves a valid trace (defaults exist), so they are not mutated away.
OPTIONAL = {"note", "threshold", "initial_digest", "low_energy", "high_energy",
            "initial_energy", "alpha", "beta", "gamma", "delta"}  # fmt: skip
#: Paths that accept more than one JSON kind.
MULTI = {("seed",): {"number", "str", "null"}, ("params", "expiration"): {"number", "null"},
         ("violation", "threshold"): {"number", "null"}}  # fmt: skip


#: Cases of a family that coverage sees (the rest run untraced: the tracer makes
#: each 3x slower, and the first ones already reach every branch the family can).
TRACED = 60


@pytest.fixture(params=[pytest.param(CI, id="ci")])
def family(request: pytest.FixtureRequest) -> settings:
    """The settings each family is drawn under: ``ci``'s 250 derandomized examples in
    every run, the default one included (issue 5: >= 1,000 bad files per run)."""
    return request.param  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def bases() -> list[dict[str, Any]]:
    return [json.loads((corpus_dir() / name).read_text()) for name in BASES]


def kind(x: Any) -> str:
    if x is None:
        return "null"
    if isinstance(x, bool):
        return "bool"
    if isinstance(x, int | float):
        return "number"
    return {str: "str", list: "list", dict: "dict"}[type(x)]


def paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for k, v in enumerate(doc):
            out += paths(v, (*prefix, k))
    return out


def get(doc: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        doc = doc[p]
    return doc


def put(doc: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    get(doc, path[:-1])[path[-1]] = value
    return doc


VALUES = {
    "null": st.none(),
    "bool": st.booleans(),
    "number": st.integers(-3, 300)
    | st.floats(-1e6, 1e6, allow_nan=False).filter(lambda f: f != int(f)),
    "str": st.text(max_size=6),
    "list": st.lists(st.integers(0, 3), max_size=2),
    "dict": st.dictionaries(st.sampled_from(["x", "robot", "task"]), st.integers(0, 3), max_size=2),
}


def assert_clean_rejection(path: Path) -> TraceError:
    """The loader raises a TraceError naming the file and a JSON path, in one short line."""
    with pytest.raises(TraceError) as info:
        load_trace(path)
    err = info.value
    text = str(err)
    assert text.startswith(f"{path}: $"), text
    assert err.field.startswith("$"), text
    # one line; an unknown name lists what is available (26 properties: ~550 characters)
    assert "\n" not in text and len(text) - len(str(path)) < 1000, text
    return err


class Counter:
    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.n = 0

    def file(self, data: bytes | str) -> Path:
        self.n += 1
        p = self.folder / f"bad{self.n}.json"
        p.write_bytes(data if isinstance(data, bytes) else data.encode())
        return p


def _copy(doc: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = json.loads(json.dumps(doc))
    return out


# --------------------------------------------------------------------- families


def test_wrong_kind_at_any_field(
    bases: list[dict[str, Any]], tmp_path: Path, family: settings, traced_cases: Any
) -> None:
    files = Counter(tmp_path)
    tick = traced_cases(TRACED)

    @settings(family)
    @given(data=st.data())
    def bad_kind(data: st.DataObject) -> None:
        tick()
        doc = _copy(data.draw(st.sampled_from(bases)))
        path = data.draw(st.sampled_from(paths(doc)))
        old = get(doc, path)
        named = tuple(p for p in path if isinstance(p, str))
        allowed = MULTI.get(named, {kind(old)}) if named == path else {kind(old)}
        new_kind = data.draw(st.sampled_from(sorted(set(VALUES) - allowed)))
        doc = put(doc, path, data.draw(VALUES[new_kind]))
        assert_clean_rejection(files.file(json.dumps(doc)))

    bad_kind()
    assert files.n >= family.max_examples


def test_missing_or_unknown_keys(
    bases: list[dict[str, Any]], tmp_path: Path, family: settings, traced_cases: Any
) -> None:
    files = Counter(tmp_path)
    tick = traced_cases(TRACED)

    @settings(family)
    @given(data=st.data())
    def bad_keys(data: st.DataObject) -> None:
        tick()
        doc = _copy(data.draw(st.sampled_from(bases)))
        objects = [p for p in paths(doc) if isinstance(get(doc, p), dict)]
        path = data.draw(st.sampled_from(objects))
        node = get(doc, path)
        required = [k for k in node if k not in OPTIONAL]
        if required and data.draw(st.booleans()):
            del node[data.draw(st.sampled_from(required))]
        else:
            key = data.draw(st.text(min_size=1, max_size=8).filter(lambda k: k not in node))
            node[key] = data.draw(st.integers(0, 5) | st.text(max_size=3))
        assert_clean_rejection(files.file(json.dumps(doc)))

    bad_keys()
    assert files.n >= family.max_examples


def test_truncated_or_not_text(
    bases: list[dict[str, Any]], tmp_path: Path, family: settings
) -> None:
    files = Counter(tmp_path)

    @settings(family)
    @given(data=st.data())
    def bad_text(data: st.DataObject) -> None:
        text = json.dumps(data.draw(st.sampled_from(bases)), indent=1)
        how = data.draw(st.sampled_from(["truncate", "byte", "garbage"]))
        if how == "truncate":
            raw: bytes = text[: data.draw(st.integers(0, len(text.rstrip()) - 1))].encode()
        elif how == "byte":
            at = data.draw(st.integers(0, len(text)))
            bad = data.draw(st.sampled_from([b"\xff", b"\xc3\x28", b"\xe2\x82", b"\x80"]))
            raw = text[:at].encode() + bad + text[at:].encode()
        else:
            raw = (text + data.draw(st.sampled_from([" x", "{}", "]", ",1"]))).encode()
        err = assert_clean_rejection(files.file(raw))
        assert err.field == "$"

    bad_text()
    assert files.n >= family.max_examples


def _inconsistent(data: st.DataObject, doc: dict[str, Any]) -> str:
    """Edit ``doc`` (or return new text) so that it is well-formed JSON but inconsistent."""
    n = doc["params"]["n_robots"]
    acts = doc["actions"]
    robots = doc["initial"]["robots"]
    choices = ["version", "format", "n_robots", "step", "property", "target", "receipt_id",
               "place", "task", "nan", "digest_count", "initial_digest"]  # fmt: skip
    if acts:
        choices += ["digest", "robot_id", "action_type", "link"]
    if doc["violation"].get("algebra"):
        choices += ["operands", "law"]
    what = data.draw(st.sampled_from(choices))
    if what == "version":
        doc["format_version"] = data.draw(
            st.integers().filter(lambda v: v != 1) | st.text(max_size=3)
        )
    elif what == "format":
        doc["format"] = data.draw(st.text(max_size=10).filter(lambda s: s != "mrtm-trace"))
    elif what == "n_robots":
        doc["params"]["n_robots"] = data.draw(st.integers(1, 9).filter(lambda v: v != n))
    elif what == "step":
        doc["violation"]["step"] = data.draw(
            st.integers(len(acts), len(acts) + 50) | st.integers(-50, -2)
        )
    elif what == "property":
        doc["violation"]["property"] = data.draw(
            st.text(max_size=12).filter(lambda s: s not in CATALOG) | st.sampled_from(WITNESSES)
        )
    elif what == "target":
        doc["target"] = data.draw(st.sampled_from(["sond", "Printed", "", "AUTHORS"]))
    elif what == "receipt_id":
        k = data.draw(st.integers(0, n - 1))
        m = data.draw(st.integers(0, n - 1))
        robots[k]["schedule"][m]["robot_id"] = data.draw(
            st.integers(0, n + 3).filter(lambda v: v != m)
        )
    elif what == "place":
        k, m = data.draw(st.integers(0, n - 1)), data.draw(st.integers(0, n - 1))
        nt, nc = doc["params"]["n_treasures"], doc["params"]["n_chargers"]
        field = data.draw(st.sampled_from(["location", "prev_location"]))
        robots[k]["schedule"][m][field] = data.draw(
            st.integers(nt, 99)
            | st.integers(100 + nc, 199)
            | st.integers(201, 10_000)
            | st.integers(-100, -2)
        )
    elif what == "task":
        k, m = data.draw(st.integers(0, n - 1)), data.draw(st.integers(0, n - 1))
        robots[k]["schedule"][m]["task"] = data.draw(st.sampled_from(["NAP", "idle", "PICK", ""]))
    elif what == "nan":
        text = json.dumps(doc, indent=1)
        token = data.draw(st.sampled_from(["NaN", "Infinity", "-Infinity", "1e400"]))
        return text.replace('"energy": 50.0', f'"energy": {token}', 1).replace(
            '"energy": 40.035', f'"energy": {token}', 1
        )
    elif what == "digest_count":
        if acts and data.draw(st.booleans()):
            doc["digests"].pop(data.draw(st.integers(0, len(acts) - 1)))
        else:
            doc["digests"].append("0123456789abcdef")
    elif what == "initial_digest":
        doc["initial_digest"] = _flip(data, doc["initial_digest"])
    elif what == "digest":
        k = data.draw(st.integers(0, len(acts) - 1))
        doc["digests"][k] = _flip(data, doc["digests"][k])
    elif what == "robot_id":
        with_robot = [k for k, a in enumerate(acts) if "robot" in a]
        k = data.draw(st.sampled_from(with_robot))
        acts[k][data.draw(st.sampled_from([f for f in ("robot", "peer") if f in acts[k]]))] = (
            data.draw(st.integers(n, n + 20))
        )
    elif what == "action_type":
        k = data.draw(st.integers(0, len(acts) - 1))
        acts[k]["type"] = data.draw(st.sampled_from(["Teleport", "tick", "Exchange2", "", "Nop"]))
    elif what == "link":
        bad = data.draw(st.sampled_from([[0, 0], [0, n], [n + 1, 1], [1, 1]]))
        sets = [k for k, a in enumerate(acts) if a["type"] == "SetLinks"]
        if sets:
            acts[data.draw(st.sampled_from(sets))]["links"].append(bad)
        else:
            doc["initial"]["links"].append(bad)
    elif what == "operands":
        alg = doc["violation"]["algebra"]
        if data.draw(st.booleans()):
            alg["operands"] = alg["operands"][:-1] or alg["operands"] * 2
        else:
            alg["n"] += data.draw(st.integers(1, 3))
    elif what == "law":
        alg = doc["violation"]["algebra"]
        alg["law"] = data.draw(
            st.sampled_from(["merge_commutative", "merge_associative", "merge_idempotent"]).filter(
                lambda law: law != doc["violation"]["property"]
            )
        )
    return json.dumps(doc)


def _flip(data: st.DataObject, digest: str) -> str:
    k = data.draw(st.integers(0, len(digest) - 1))
    new = data.draw(st.sampled_from("0123456789abcdef").filter(lambda c: c != digest[k]))
    return digest[:k] + new + digest[k + 1 :]


def test_inconsistent_contents(
    bases: list[dict[str, Any]], tmp_path: Path, family: settings, traced_cases: Any
) -> None:
    files = Counter(tmp_path)
    tick = traced_cases(TRACED)
    fields: set[str] = set()

    @settings(family)
    @given(data=st.data())
    def bad_contents(data: st.DataObject) -> None:
        tick()
        doc = _copy(data.draw(st.sampled_from(bases)))
        err = assert_clean_rejection(files.file(_inconsistent(data, doc)))
        fields.add(err.field.split("[")[0].split(".")[1] if "." in err.field else err.field)

    bad_contents()
    assert files.n >= family.max_examples
    # the errors name many different places, not one catch-all
    assert {
        "format_version",
        "format",
        "target",
        "initial",
        "actions",
        "digests",
        "violation",
    } <= fields, fields


def test_random_json_documents(tmp_path: Path, family: settings) -> None:
    files = Counter(tmp_path)
    leaves = (
        st.none()
        | st.booleans()
        | st.integers()
        | st.floats(allow_nan=False, allow_infinity=False)
        | st.text(max_size=5)
    )
    junk = st.recursive(
        leaves,
        lambda c: st.lists(c, max_size=4) | st.dictionaries(
            st.sampled_from(["format", "format_version", "actions", "initial", "params", "x"])
            | st.text(max_size=6), c, max_size=5),
        max_leaves=20,
    )  # fmt: skip

    @settings(family)
    @given(doc=junk)
    def random_doc(doc: Any) -> None:
        assert_clean_rejection(files.file(json.dumps(doc)))

    random_doc()
    assert files.n >= family.max_examples


# ------------------------------------------------------------- special inputs


@pytest.mark.parametrize(
    "content, needle",
    [
        (b"", "empty file"),
        (b"   \n", "empty file"),
        (b"[" * 100_000, "nested too deeply"),
        (b'{"format": NaN}', "not JSON"),
        (b"\xff\xfe", "not UTF-8"),
    ],
    ids=["empty", "blank", "deep", "nan", "utf16-bom"],
)
def test_special_inputs(content: bytes, needle: str, tmp_path: Path) -> None:
    p = tmp_path / "x.json"
    p.write_bytes(content)
    err = assert_clean_rejection(p)
    assert needle in str(err)


def _no_algebra(d: dict[str, Any]) -> None:
    del d["violation"]["algebra"]


def _other_law(d: dict[str, Any]) -> None:
    d["violation"]["algebra"]["law"] = "merge_commutative"


def _short_lhs(d: dict[str, Any]) -> None:
    d["violation"]["algebra"]["lhs"].pop()


def _no_such_place(d: dict[str, Any]) -> None:
    d["initial"]["robots"][0]["schedule"][0]["location"] = 99


@pytest.mark.parametrize(
    "base, edit, field, needle",
    [
        ("printed-merge_idempotent.json", _no_algebra, "$.violation.algebra",
         "missing: merge_idempotent needs its operands"),
        ("printed-merge_idempotent.json", _other_law, "$.violation.algebra.law",
         "'merge_commutative' but the property is 'merge_idempotent'"),
        ("printed-merge_idempotent.json", _short_lhs, "$.violation.algebra.lhs",
         "expected a schedule of 2 receipts"),
        ("printed-no_permanent_deadlock.json", _no_such_place,
         "$.initial.robots[0].schedule[0].location", "place 99 does not exist"),
    ],
)  # fmt: skip
def test_inconsistencies_the_families_may_not_draw(
    base: str, edit: Any, field: str, needle: str, tmp_path: Path
) -> None:
    """Bad files a run of the families may not draw (250 each of many more), made by hand."""
    doc = json.loads((corpus_dir() / base).read_text())
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    err = assert_clean_rejection(path)
    assert err.field == field and needle in str(err), str(err)


def test_folder_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(TraceError, match="is a folder"):
        load_trace(tmp_path)
    with pytest.raises(TraceError, match="no such file"):
        load_trace(tmp_path / "nope.json")


# --------------------------------------------------------------- via the CLI


def _bad_files(bases: list[dict[str, Any]], folder: Path) -> list[Path]:
    doc = _copy(bases[0])
    doc["actions"][3]["robot"] = 7
    one = folder / "robot.json"
    one.write_text(json.dumps(doc))
    doc = _copy(bases[0])
    doc["digests"][5] = "f" * 16
    two = folder / "digest.json"
    two.write_text(json.dumps(doc))
    three = folder / "cut.json"
    three.write_text(json.dumps(bases[1])[:300])
    return [one, two, three]


@pytest.mark.parametrize("command", ["replay", "shrink", "trace show", "trace export --itf"])
def test_cli_rejects_bad_files_in_one_line(
    command: str, bases: list[dict[str, Any]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for path, code in zip(_bad_files(bases, tmp_path), (2, 1, 2), strict=True):
        got = main([*command.split(), str(path)])
        out, err = capsys.readouterr()
        assert got == code, (command, path, err)
        assert len(err.strip().splitlines()) == 1, err
        assert str(path) in err and "Traceback" not in err


@pytest.mark.untraced
def test_cli_subprocess_no_traceback(bases: list[dict[str, Any]], tmp_path: Path) -> None:
    robot, digest, cut = _bad_files(bases, tmp_path)
    for path, code, needle in ((robot, 2, "$.actions[3].robot: robot id 7 out of range"),
                               (digest, 1, "$.digests[5]: replay diverges at step 5"),
                               (cut, 2, "$: not JSON")):  # fmt: skip
        proc = subprocess.run(
            [sys.executable, "-m", "mrtm.cli", "replay", str(path)],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert proc.returncode == code, proc.stderr
        assert proc.stdout == ""
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert needle in lines[0], lines[0]
