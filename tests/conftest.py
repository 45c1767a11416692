from pathlib import Path

import optuna  # noqa: F401  its log handler keeps the sys.stderr of its import: pytest's, not that of a CliRunner call that closes
import pytest
import yaml

from g1fall.sim.robot import World

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def world() -> World:
    return World()


def tiny_recipe(folder: Path, **overrides) -> Path:
    """hyperparams/ppo.yml (the shipped action mapping: crouch, legs ×0.1) on a budget a test can train: 2 in-process
    envs, one 256-sample update per 256 steps, a checkpoint every 256 steps, no evaluation (the run's final model
    is its policy)."""
    from g1fall.learn import config as config_mod

    cfg = yaml.safe_load(config_mod.DEFAULT_FILE.read_text())
    block = cfg["G1Fall-v0"]
    block.update(n_envs=2, n_timesteps=256, vec_env="dummy")
    block["ppo"].update(n_steps=128, batch_size=128, n_epochs=2)
    block["train"].update(checkpoint_every=256, eval_every=0)
    block["env"].update(walker_bank_seconds=1.0)
    block.update(overrides)
    path = folder / "tiny.yml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def train_tiny(folder: Path, seed: int, timesteps: int) -> Path:
    """A real ``g1fall train`` run of :func:`tiny_recipe` for ``timesteps`` steps; its run folder."""
    from g1fall_cli.main import app
    from typer.testing import CliRunner

    logs = folder / "logs"
    recipe = tiny_recipe(folder, n_timesteps=timesteps)
    result = CliRunner().invoke(app, ["train", "--hyperparams", str(recipe), "--log-dir", str(logs), "--seed", str(seed)])
    assert result.exit_code == 0, result.output
    (run,) = (logs / "ppo").iterdir()
    return run


@pytest.fixture(scope="session")
def tiny_runs(tmp_path_factory) -> dict[str, Path]:
    """Two tiny trained runs of the shipped action mapping, as a split policy file is built from: ``push`` (seed 1,
    checkpoints at 256 and 512 steps) and ``fault`` (seed 2, 768 steps): two different networks."""
    return {"push": train_tiny(tmp_path_factory.mktemp("push_run"), seed=1, timesteps=512),
            "fault": train_tiny(tmp_path_factory.mktemp("fault_run"), seed=2, timesteps=768)}
