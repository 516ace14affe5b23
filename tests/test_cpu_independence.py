"""Identity does not rest on which maths kernels numpy picks on this CPU.

numpy dispatches ``arctan2`` (and more) to vectorised kernels by CPU feature; on
AVX-512 CPUs its own ``arctan2`` differs from the C library's by an ulp on ~8% of
inputs.  The physics reaches sin/cos/atan2 only through numba and the C library
(reference_impl/physics.py), so the engine and the model-driven simulator agree, and
give the same bits, with numpy's CPU features restricted (``NPY_DISABLE_CPU_FEATURES``)
and unrestricted.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import _COVERAGE_ENV

ROOT = Path(__file__).resolve().parents[1]


def _dispatch_targets() -> list[str]:
    """The SIMD targets numpy dispatches to beyond its baseline on this CPU."""
    try:
        from numpy._core import _multiarray_umath as umath
    except ImportError:  # numpy < 2
        from numpy.core import _multiarray_umath as umath  # type: ignore[no-redef]
    return list(getattr(umath, "__cpu_dispatch__", []))


def _restricted_env() -> dict[str, str]:
    env = dict(os.environ)
    targets = _dispatch_targets()
    if targets:
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(targets)
    return env


def _unmeasured(env: dict[str, str]) -> dict[str, str]:
    return {k: v for k, v in env.items() if k not in _COVERAGE_ENV}


RUN = """
import json, math, numpy as np
from mrtm.reference_impl.config import SimConfig
from mrtm.reference_impl.fast import simulate_fast
from mrtm.reference_impl.sim import simulate_model
out = {}
for profile in ("authors", "sound"):
    c = SimConfig(profile=profile, iterations=300, seed=11)
    a, b = simulate_fast(c), simulate_model(c)
    assert a.metrics == b.metrics and a.energies == b.energies and a.final_state == b.final_state
    out[profile] = [a.metrics["dist"].hex(), [e.hex() for e in a.energies]]
y = np.random.default_rng(1).uniform(-3, 3, 5000)
out["numpy_is_libm"] = all(np.arctan2(v, 1.0 - v) == math.atan2(v, 1.0 - v) for v in y)
import numba
out["svml"] = bool(numba.config.USING_SVML)
print(json.dumps(out))
"""


def _run(env: dict[str, str]) -> dict[str, object]:
    proc = subprocess.run(
        [sys.executable, "-c", RUN], env=env, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)  # type: ignore[no-any-return]


@pytest.mark.untraced
def test_same_bits_with_numpys_cpu_features_restricted_and_unrestricted() -> None:
    # unmeasured: the outer run measures these modules already
    free = _run(_unmeasured(dict(os.environ)))
    restricted = _run(_unmeasured(_restricted_env()))
    assert restricted["numpy_is_libm"]  # restricted, numpy is the C library again
    assert not free["svml"] and not restricted["svml"]
    for profile in ("authors", "sound"):
        assert free[profile] == restricted[profile]


@pytest.mark.untraced
@pytest.mark.parametrize(
    "marks",
    # the engine tests of the default run; the slow run adds their full-length forms
    ["not slow", pytest.param("slow or not slow", marks=pytest.mark.slow)],
)
def test_world_and_engine_suites_pass_with_numpys_cpu_features_restricted(marks: str) -> None:
    proc = subprocess.run(
        [
            # one process, unmeasured: the outer run measures these modules already
            sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "0",
            "--no-cov", "-m", marks, "tests/test_world.py",
            "tests/test_engine.py::test_engine_equals_model_on_paper_world",
            "tests/test_engine.py::test_engine_equals_model_for_the_alternatives",
            "tests/test_engine.py::test_engine_equals_model_with_imposed_link_schedule",
        ],
        cwd=ROOT, env=_unmeasured(_restricted_env()), capture_output=True, text=True,
        timeout=900,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:]
    assert " passed" in proc.stdout and "failed" not in proc.stdout
