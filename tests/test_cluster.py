"""g1fall evaluate and tune on Ray: a real two-node cluster on this machine (ray.cluster_utils.Cluster, one CPU
each) gives the local run's files byte for byte, a node killed mid-evaluate never hangs nor mixes results, and
every way a cluster cannot be used is one line, exit 2, nothing written. Skipped, with the reason, only where Ray
is not installed (the extra ``cluster``) or cannot start here."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import optuna
import pytest
from g1fall_cli.main import app, optional_value
from typer.testing import CliRunner

from g1fall.bench import benchmark, cluster
from g1fall.bench.benchmark import AlgorithmSpec, evaluate
from g1fall.bench.scenarios import Grid, configs
from g1fall.learn import tune as tune_mod

try:
    import ray
    from ray.cluster_utils import Cluster
except ImportError:
    ray = None
needs_ray = pytest.mark.skipif(ray is None, reason="Ray is not installed (pip install 'g1fall[cluster]')")

runner = CliRunner()
GRID = ["--forces", "750", "--directions", "0,180", "--bodies", "torso", "--rollouts", "1", "-a", "baseline", "-a",
        "dpc", "-a", "ours"]


def cli(*args: str):
    return runner.invoke(app, list(args))


@pytest.fixture(scope="module")
def local_run(tmp_path_factory) -> Path:
    """The small evaluate of :data:`GRID` in processes of this machine."""
    out = tmp_path_factory.mktemp("local") / "eval"
    result = cli("evaluate", *GRID, "--out", str(out), "--workers", "2")
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def two_nodes():
    """A head node and a worker node of one CPU each, this test process not connected (g1fall connects)."""
    try:
        c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
        node = c.add_node(num_cpus=1)
        c.wait_for_nodes()
    except Exception as exc:  # noqa: BLE001 - any reason Ray cannot start here is the skip's reason
        pytest.skip(f"a Ray cluster cannot start here: {exc}")
    c.worker = node
    yield c
    c.shutdown()


def test_ray_alone_is_one_value_of_the_option():
    assert optional_value(["evaluate", "--ray"], "--ray", "local") == ["evaluate", "--ray=local"]
    assert optional_value(["evaluate", "--ray", "-a", "ztc"], "--ray", "local")[1] == "--ray=local"
    assert optional_value(["evaluate", "--ray", "auto"], "--ray", "local") == ["evaluate", "--ray", "auto"]


@needs_ray
def test_ray_alone_starts_a_local_instance_with_the_local_files(local_run, tmp_path):
    result = cli("evaluate", *GRID, "--out", str(tmp_path / "ray"), "--ray")
    assert result.exit_code == 0, result.output
    assert "a local Ray instance: 1 node" in result.output
    assert (tmp_path / "ray" / "summary.json").read_bytes() == (local_run / "summary.json").read_bytes()
    assert not ray.is_initialized()  # left when the command ended


@needs_ray
def test_two_nodes_give_the_local_files_and_check_the_policy_there(two_nodes, local_run, tmp_path):
    result = cli("evaluate", *GRID, "--out", str(tmp_path / "ray"), "--ray", two_nodes.address)
    assert result.exit_code == 0, result.output
    assert f"the Ray cluster at {two_nodes.address}: 2 nodes, 2 CPUs" in result.output
    for name in ("summary.json", "configs.csv", "metrics.csv", "run.json"):
        assert (tmp_path / "ray" / name).read_bytes() == (local_run / name).read_bytes(), name
    # the policy travels as bytes with the sha256 run.json records, checked where it is loaded
    data = b"not the policy"
    with cluster.connect(two_nodes.address):
        wrong = cluster.Shipped("ours.onnx", cluster.sha256_of(b"another file"), ray.put(data))
        with pytest.raises(benchmark.BenchmarkError, match=r"ours.onnx arrived on .* with sha256 .*, the run records"):
            cluster.fetch(wrong, benchmark.BenchmarkError)
        right = cluster.Shipped("ours.onnx", cluster.sha256_of(data), ray.put(data))
        assert cluster.fetch(right, benchmark.BenchmarkError).read_bytes() == data


def _kill_worker_node(c, killed: list):
    def kill(_cfg):
        if not killed:
            c.remove_node(c.worker, allow_graceful=False)
            killed.append(time.monotonic())
    return kill


@needs_ray
@pytest.mark.parametrize("retries", [3, 0])
def test_a_node_killed_mid_evaluate_is_retried_or_stops_for_resume(two_nodes, tmp_path, retries):
    cfgs = configs("stance-push", Grid(forces=(550.0,), directions=(0.0, 90.0, 180.0, 270.0), bodies=("torso",)))
    algs = [AlgorithmSpec("ztc"), AlgorithmSpec("ours")]
    local = evaluate(cfgs, algs, 1, seed=0, out=tmp_path / "local", workers=1)
    killed: list[float] = []
    start = time.monotonic()
    try:
        summary = evaluate(cfgs, algs, 1, seed=0, out=tmp_path / "ray", ray=two_nodes.address, ray_retries=retries,
                           progress=_kill_worker_node(two_nodes, killed))
        stopped = None
    except benchmark.BenchmarkError as exc:
        stopped = str(exc)
    assert killed and time.monotonic() - start < 180  # never a hang
    if retries:  # Ray ran the lost task again on the head node
        assert stopped is None
    if stopped is not None:
        assert "\n" not in stopped and stopped.endswith("rerun the same command with --resume"), stopped
        assert not (tmp_path / "ray" / "summary.json").exists()
        summary = evaluate(cfgs, algs, 1, seed=0, out=tmp_path / "ray", ray=two_nodes.address, resume=True)
    assert summary == local and summary["stance-push"]["ztc"]["n_configs"] == 4  # each config once
    assert (tmp_path / "ray" / "summary.json").read_bytes() == (tmp_path / "local" / "summary.json").read_bytes()
    two_nodes.worker = two_nodes.add_node(num_cpus=1)  # the next test has two nodes again
    two_nodes.wait_for_nodes()


@needs_ray
def test_a_tuning_study_on_two_nodes_is_the_local_study(two_nodes, tmp_path):
    files = _tiny_tune_files(tmp_path)
    base = ["tune", "--space", str(files / "space.yml"), "--hyperparams", str(files / "base.yml"), "--trials", "2"]
    local = cli(*base, "--log-dir", str(tmp_path / "local"))
    assert local.exit_code == 0, local.output
    journal = tmp_path / "study.log"
    on = cli(*base, "--log-dir", str(tmp_path / "ray"), "--storage", f"journal:{journal}", "--ray", two_nodes.address,
             "--n-jobs", "1")
    assert on.exit_code == 0, on.output
    for name in ("trials.csv", "best.yml"):
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes(), name
    study = optuna.load_study(study_name="reward-weights", storage=tune_mod.make_storage(f"journal:{journal}"))
    assert len(study.trials) == 2 and all(t.user_attrs["ray_task"] for t in study.trials)
    # the trials trained on their nodes' temporary folders; their policies came back to the study folder
    assert not (tmp_path / "ray" / "runs").exists()
    kept = [sorted(p.name for p in (tmp_path / where / "policies").glob("*")) for where in ("local", "ray")]
    assert kept[0] == kept[1] and len(kept[1]) == 1  # confirm_top: 1
    assert (tmp_path / "ray" / "policies" / kept[1][0]).read_bytes() == (tmp_path / "local" / "policies" /
                                                                         kept[0][0]).read_bytes()
    # two workers go on with the study: --trials exact, no parameters twice, one Ray task per trial
    more = cli(*base[:-1], "4", "--log-dir", str(tmp_path / "ray"), "--storage", f"journal:{journal}", "--ray",
               two_nodes.address, "--n-jobs", "2")
    assert more.exit_code == 0, more.output
    trials = optuna.load_study(study_name="reward-weights", storage=tune_mod.make_storage(f"journal:{journal}")).trials
    done = [t for t in trials if t.state in tune_mod.FINISHED]
    assert len(done) == 4 == len(trials)
    assert len({tuple(sorted(t.params.items())) for t in done}) == 4
    assert len({t.user_attrs["ray_task"] for t in done}) == 4


def _tiny_tune_files(tmp_path: Path) -> Path:
    import yaml

    from g1fall.learn import config as config_mod

    cfg = yaml.safe_load(config_mod.DEFAULT_FILE.read_text())
    block = cfg["G1Fall-v0"]
    block["ppo"].update(n_steps=64, batch_size=64, n_epochs=1)
    block["env"]["walker_bank_seconds"] = 0.5
    (tmp_path / "base.yml").write_text(yaml.safe_dump(cfg))
    space = {"reward_weights": {"body_contact": [-0.01, -0.0001], "torques": [-0.029, -0.00029]},
             "timesteps_per_trial": 128, "n_envs": 1, "eval_rollouts": 1, "report_every": 64, "seed": 777,
             "max_configs": 2, "confirm_top": 1, "confirm_seeds": [778]}
    (tmp_path / "space.yml").write_text(yaml.safe_dump(space))
    return tmp_path


def test_a_lost_tasks_trial_is_failed_and_requeued(tmp_path):
    study = optuna.create_study(storage=tune_mod.make_storage(f"journal:{tmp_path / 'j.log'}"), study_name="lost")
    dist = {"w_x": optuna.distributions.FloatDistribution(0.1, 1.0)}
    lost, other = study.ask(dist), study.ask(dist)
    lost.set_user_attr("ray_task", "a")
    other.set_user_attr("ray_task", "b")
    assert tune_mod.recover_task_trials(study, "a", reason="a Ray worker died") == [lost.number]
    states = {t.number: t.state for t in study.trials}
    assert states[lost.number] == optuna.trial.TrialState.FAIL and states[other.number] == optuna.trial.TrialState.RUNNING
    assert study.trials[lost.number].user_attrs["reason"] == "a Ray worker died"
    retry = [t for t in study.trials if t.state == optuna.trial.TrialState.WAITING]
    assert len(retry) == 1 and retry[0].user_attrs["retry_of"] == lost.number
    assert retry[0].system_attrs["fixed_params"] == lost.params  # the same parameters, run again
    assert tune_mod.recover_task_trials(study, "b", requeue=False) == [other.number]  # Ctrl-C: not run again
    assert len([t for t in study.trials if t.state == optuna.trial.TrialState.WAITING]) == 1


# ---------------------------------------------------------------------------- a cluster that cannot be used
def _refused(args: list[str], out: Path, message: str) -> None:
    result = cli(*args)
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.split())
    assert message in text and "Traceback" not in result.output, text
    assert len(result.output.strip().splitlines()) <= 3  # one line (folded by the test terminal at most)
    assert not out.exists()  # nothing written


def test_without_the_extra_ray_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    out = tmp_path / "eval"
    _refused(["evaluate", *GRID, "--out", str(out), "--ray"], out,
             "--ray needs Ray, g1fall's optional extra 'cluster' (ray==2.60.0): pip install 'g1fall[cluster]'")


@needs_ray
def test_an_unreachable_address_is_one_line(tmp_path):
    out = tmp_path / "eval"
    _refused(["evaluate", *GRID, "--out", str(out), "--ray", "127.0.0.1:9"], out,
             "cannot reach the Ray cluster at 127.0.0.1:9")
    _refused(["evaluate", *GRID, "--out", str(out), "--ray", "no-such-thing"], out, "bad --ray 'no-such-thing'")
    _refused(["tune", "--trials", "1", "--log-dir", str(out), "--ray", "127.0.0.1:9", "--storage",
              f"journal:{tmp_path / 'j.log'}"], out, "cannot reach the Ray cluster at 127.0.0.1:9")
    _refused(["tune", "--trials", "1", "--log-dir", str(out), "--ray", "127.0.0.1:9"], out,
             "--ray 127.0.0.1:9 needs a storage every node reaches, not the SQLite file of this machine")
    assert not (tmp_path / "j.log").exists()


@needs_ray
def test_a_cluster_of_another_ray_version_is_one_line(two_nodes, tmp_path, monkeypatch):
    monkeypatch.setattr(ray, "__version__", "2.0.0")  # this process as a driver of another Ray
    out = tmp_path / "eval"
    _refused(["evaluate", *GRID, "--out", str(out), "--ray", two_nodes.address], out,
             f"the Ray cluster at {two_nodes.address} runs another Ray or Python than this machine")
    monkeypatch.undo()
    assert not ray.is_initialized() and ray._private.worker.global_worker.node is None  # nothing left open
