"""The fall policy shipped with g1fall: it loads by default and beats DPC on contact force."""

import numpy as np

from g1fall.assets import shipped_policy
from g1fall.benchmark import AlgorithmSpec, make_controller, run_config
from g1fall.controllers import LearnedPolicy, Walker
from g1fall.scenarios import WALKER, Grid, configs


def test_shipped_policy_is_the_default_for_ours():
    path = shipped_policy()
    assert path.is_file() and path.stat().st_size < 2_000_000
    policy = make_controller(AlgorithmSpec("ours"), Walker(WALKER))
    assert isinstance(policy, LearnedPolicy)


def test_shipped_policy_beats_dpc_on_contact_force(world):
    """The 750 N stance pushes (8 directions, torso and head), one rollout each, a seed the README table
    does not use: mean contact force of ours at least 5 % below DPC's (README: −8 % on the whole grid)."""
    cfgs = configs("stance-push", Grid(forces=(750.0,), bodies=("torso", "head")))
    specs = [AlgorithmSpec("dpc"), AlgorithmSpec("ours")]
    cf = {"dpc": [], "ours": []}
    for cfg in cfgs:
        res = run_config(cfg, specs, n_rollouts=1, seed=123, world=world)
        for name in cf:
            cf[name].append(res[name]["contact_force"].mean())
    assert len(cfgs) == 16
    assert np.mean(cf["ours"]) < 0.95 * np.mean(cf["dpc"]), cf
