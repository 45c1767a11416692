"""The learning stack's floor. ``ENV_ID`` is the training env's gymnasium id, defined and registered here once
(``import g1fall`` imports it, so ``gymnasium.make("G1Fall-v0")`` works after it); the entry point is a string, so
registering imports nothing heavy (MuJoCo and the walker load when an env is made)."""

import gymnasium

ENV_ID = "G1Fall-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="g1fall.learn.env:G1FallEnv")
