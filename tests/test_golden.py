"""The authors' own run (seed 101, experiment 1), carried in reference_impl/data with its
provenance, reproduced iteration for iteration by the `authors` profile.

Integer results are compared exactly.  The float sums (travel distance, energies) are
compared to 1e-9: the authors' run was made with a maths library whose sin/cos/atan2
differ from this machine's in the last bit on some inputs, which moves a 10,000-step sum
by ~1e-12 without changing a single decision (every own task and pose to 1e-6 agree).
"""

import json
from importlib import resources

import numpy as np
import pytest

from mrtm.reference_impl.config import SimConfig
from mrtm.reference_impl.fast import simulate_fast
from mrtm.reference_impl.sim import simulate_model


@pytest.fixture(scope="module")
def golden():
    text = (
        resources.files("mrtm.reference_impl")
        .joinpath("data/authors_run_T5_s101_r0.5_e300.json")
        .read_text()
    )
    return json.loads(text)


def config(golden, iterations=None):
    return SimConfig(
        profile="authors",
        n_robots=5,
        n_treasures=golden["treasures"],
        sensing_range=golden["sense"],
        expiration=int(golden["expiration"]),
        iterations=iterations or golden["iterations"],
        seed=golden["seed"],
    )


def test_golden_carries_provenance(golden):
    assert "117cb6e" in golden["provenance"] and "shared/reference" in golden["provenance"]


def test_fast_engine_follows_the_authors_run(golden):
    r = simulate_fast(config(golden), record_every=1)
    assert r.own_task_strings() == golden["own_tasks"]
    for name in ("goto", "wait", "recharging", "treasure"):
        assert r.metrics[name] == golden["metrics"][name], name
    assert r.metrics["dist"] == pytest.approx(golden["metrics"]["dist"], abs=1e-9)
    assert r.energies == pytest.approx(golden["energy"], abs=1e-9)
    for k, poses in golden["poses_every_250"].items():
        k = int(k)
        read = r.poses[max(k - 1, 0)]  # iteration k-1 read these poses at its start
        np.testing.assert_allclose(np.round(read, 6), poses, atol=1.5e-6, rtol=0)


# the model-driven simulator is plain Python: the default run follows the first 700
# iterations (27 changes of an own task), the slow ones 2000 and the whole run
@pytest.mark.untraced
@pytest.mark.parametrize("iterations", [700, pytest.param(2000, marks=pytest.mark.slow)])
def test_model_driven_simulator_follows_the_first_iterations(golden, iterations):
    r = simulate_model(config(golden, iterations))
    assert r.own_task_strings() == golden["own_tasks"][: iterations + 1]


@pytest.mark.slow
def test_model_driven_simulator_follows_the_whole_run(golden):
    r = simulate_model(config(golden))
    assert r.own_task_strings() == golden["own_tasks"]
    assert r.metrics["treasure"] == golden["metrics"]["treasure"]
    assert r.energies == pytest.approx(golden["energy"], abs=1e-9)
