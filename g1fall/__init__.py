"""g1fall: a MuJoCo fall-protection benchmark and training stack for the Unitree G1.

``import g1fall`` registers the training env with gymnasium (``gymnasium.make("G1Fall-v0")``), as users of
gymnasium packages expect; the env module itself (MuJoCo, the walker) is imported only when an env is made.
"""

ENV_ID = "G1Fall-v0"


def _register() -> None:
    """Register ``G1Fall-v0`` by entry-point string: lazy, nothing heavy is imported here."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="g1fall.env:G1FallEnv")


_register()
