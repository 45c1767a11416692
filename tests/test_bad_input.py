"""Bad input to every command: exit code 2, one line naming the bad value, no traceback, nothing written.

Each row is (arguments, a part of the expected message). ``{f}`` is the folder of prepared bad files
(truncated, text, wrong-interface ONNX files; bad YAML; broken evaluation folders). Every command runs in an
empty working folder, so that default output paths (eval/latest, logs/, fall.mp4, policy.onnx) would show up
there: the folder must still be empty afterwards. Every input is rejected before any simulation starts.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml
from g1fall_cli.main import app
from typer.testing import CliRunner

from g1fall.learn import config as config_mod

runner = CliRunner()


def _tiny_onnx(path: Path, input_name: str, metadata: dict[str, str]) -> None:
    """A valid ONNX model (Identity on [1, 10, 92]) with the given input name and metadata."""
    import onnx
    from onnx import TensorProto, helper

    x = helper.make_tensor_value_info(input_name, TensorProto.FLOAT, [1, 10, 92])
    y = helper.make_tensor_value_info("action", TensorProto.FLOAT, [1, 10, 92])
    graph = helper.make_graph([helper.make_node("Identity", [input_name], ["action"])], "g", [x], [y])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    for key, value in metadata.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(model, str(path))


def _hyperparams(path: Path, mutate) -> None:
    cfg = yaml.safe_load(config_mod.DEFAULT_FILE.read_text())
    mutate(cfg["G1Fall-v0"])
    path.write_text(yaml.safe_dump(cfg))


def _eval_folder(path: Path, summary: str | None, metrics: str | None) -> None:
    path.mkdir()
    if summary is not None:
        (path / "summary.json").write_text(summary)
    if metrics is not None:
        (path / "metrics.csv").write_text(metrics)


GOOD_SUMMARY = json.dumps({"stance-push": {"dpc": {"contact_force": 1.0, "motion_energy": 1.0,
                                                   "actuation_impulse": 1.0, "fall_rate": 1.0, "n_rollouts": 1}}})
GOOD_METRICS = ("scenario,config,algorithm,object,metric,upper_mean,force,direction,body,speed,broken\n"
                "stance-push,550N_90deg_torso,dpc,pelvis,contact_force,1,550,90,torso,0,\n")


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    import onnx

    from g1fall.sim.assets import shipped_policy, walker_onnx

    f = tmp_path_factory.mktemp("bad")
    shipped = shipped_policy().read_bytes()
    (f / "truncated.onnx").write_bytes(shipped[: len(shipped) // 2])
    (f / "text.onnx").write_text("this is not a model\n")
    (f / "notonnx.bin").write_bytes(shipped)
    (f / "walker.onnx").write_bytes(walker_onnx().read_bytes())
    _tiny_onnx(f / "wrong_input.onnx", "obs", {"action_scale": "1.0"})
    _tiny_onnx(f / "wrong_output.onnx", "history", {"action_scale": "1.0"})
    model = onnx.load(str(shipped_policy()))
    for entry in model.metadata_props:
        if entry.key == "action_scale":
            entry.value = "abc"
    onnx.save(model, str(f / "bad_scale.onnx"))
    for entry in model.metadata_props:
        if entry.key == "action_scale":
            entry.value = "nan"
    onnx.save(model, str(f / "nan_scale.onnx"))
    # hyperparameters
    _hyperparams(f / "episode0.yml", lambda b: b["env"].update(episode_seconds=0))
    _hyperparams(f / "break7.yml", lambda b: b["curriculum"].update(break_prob=7))
    _hyperparams(f / "nsteps0.yml", lambda b: b["ppo"].update(n_steps=0))
    _hyperparams(f / "lr-1.yml", lambda b: b["ppo"].update(learning_rate=-1.0))
    _hyperparams(f / "threads0.yml", lambda b: b["train"].update(torch_threads=0))
    _hyperparams(f / "energy_nan.yml", lambda b: b["reward_weights"].update(motion_energy=float("nan")))
    _hyperparams(f / "friction_reversed.yml", lambda b: b["curriculum"].update(friction=[1.0, 0.5]))
    _hyperparams(f / "gamma2.yml", lambda b: b["ppo"].update(gamma=2.0))
    (f / "invalid.yml").write_text("G1Fall-v0: [unclosed\n")
    (f / "list.yml").write_text("- 1\n- 2\n")
    # detector thresholds
    (f / "det_invalid.yml").write_text("tilt_max: [\n")
    (f / "det_list.yml").write_text("- tilt_max\n")
    (f / "det_tilt.yml").write_text("tilt_max: -5\n")
    (f / "det_consecutive.yml").write_text("consecutive: 0.5\n")
    (f / "det_nan.yml").write_text("tilt_rate_min: .nan\n")
    (f / "det_order.yml").write_text("tilt_min: 0.7\ntilt_max: 0.6\n")
    # tuning spaces
    (f / "space_invalid.yml").write_text("reward_weights: {torques: [\n")
    (f / "space_list.yml").write_text("- torques\n")
    (f / "space_types.yml").write_text("timesteps_per_trial: many\n")
    (f / "space_weights.yml").write_text("reward_weights: 5\n")
    (f / "space_range.yml").write_text("reward_weights: {torques: [low, high]}\n")
    (f / "space_ppo.yml").write_text("ppo: {learning_rate: [.nan, 1]}\n")
    (f / "space_confirm.yml").write_text("seed: 5\nconfirm_seeds: [6, 5]\n")
    # evaluation folders for report
    _eval_folder(f / "ev_empty_csv", GOOD_SUMMARY, "")
    _eval_folder(f / "ev_header_only", GOOD_SUMMARY, GOOD_METRICS.splitlines()[0] + "\n")
    _eval_folder(f / "ev_truncated", GOOD_SUMMARY[:20], GOOD_METRICS)
    _eval_folder(f / "ev_list", "[]", GOOD_METRICS)
    _eval_folder(f / "ev_nometrics", json.dumps({"stance-push": {"dpc": {"fall_rate": 1}}}), GOOD_METRICS)
    _eval_folder(f / "ev_no_csv", GOOD_SUMMARY, None)
    _eval_folder(f / "ev_good", GOOD_SUMMARY, GOOD_METRICS)
    # run folders
    (f / "run_empty").mkdir()
    (f / "run_badzip").mkdir()
    (f / "run_badzip" / "final_model.zip").write_bytes(b"not a zip")
    return f


EVALUATE = [
    (["--directions", "nan"], "bad direction nan deg; accepted: -360 <= direction <= 360"),
    (["--directions", "1e9"], "bad direction 1e+09 deg"),
    (["--directions", "0,0"], "bad --directions '0': given twice; accepted: each value once"),
    (["--forces", "1e12"], "bad force 1e+12 N; accepted: 0 <= force <= 5000"),
    (["--forces", "-1"], "bad force -1 N"),
    (["--forces", "inf"], "bad force inf N"),
    (["--forces", "nan"], "bad force nan N"),
    (["--forces", "350,350"], "bad --forces '350': given twice"),
    (["--forces", "350", "--forces", "350"], "given twice"),
    (["--forces", "lots"], "bad forces 'lots'"),
    (["--bodies", "head,head"], "bad --bodies 'head': given twice"),
    (["--bodies", "knee"], "unknown body 'knee'"),
    (["--workers", "-3"], "bad --workers -3; accepted: an integer >= 1, or 0 for one per core"),
    (["--seed", "-1"], "bad --seed -1; accepted: an integer >= 0"),
    (["--rollouts", "0"], "bad --rollouts 0; accepted: an integer >= 1"),
    (["--rollouts", "-2"], "bad --rollouts -2"),
    (["--rollouts", "abc"], "Invalid value for '--rollouts'"),
    (["--bogus"], "No such option: --bogus"),
    (["--broken", "left_knee"], "--broken does not apply to stance-push; accepted: --broken with --scenario walk-break"),
    (["--speeds", "0.4"], "--speeds does not apply to stance-push"),
    (["--scenario", "walk-break", "--forces", "300"], "--forces does not apply to walk-break"),
    (["--scenario", "walk-break", "--directions", "90"], "--directions does not apply to walk-break"),
    (["--scenario", "walk-break", "--push-duration", "0.2"], "--push-duration does not apply to walk-break"),
    (["--scenario", "walk-push", "--speeds", "nan"], "bad speed nan m/s"),
    (["--scenario", "walk-push", "--speeds", "5"], "bad speed 5 m/s"),
    (["--scenario", "walk-push", "--speeds", "0"], "bad speed 0 m/s"),
    (["--scenario", "walk-break", "--broken", "left_wrist"], "unknown actuator 'left_wrist'"),
    (["--scenario", "fly"], "unknown scenario 'fly'"),
    (["--push-duration", "nan"], "bad push duration nan s"),
    (["--push-duration", "-1"], "bad push duration -1 s"),
    (["--push-duration", "1e9"], "bad push duration 1e+09 s"),
    (["--window", "nan"], "bad window nan s; accepted: 1 <= window <= 20"),
    (["--window", "0.5"], "bad window 0.5 s"),
    (["--window", "1e9"], "bad window 1e+09 s"),
    (["--push-profile", "ramp"], "unknown push profile 'ramp'"),
    (["--trigger", "x"], "unknown trigger 'x'; accepted: oracle, detector, both, hold"),
    (["-a", "pid"], "unknown algorithm 'pid'"),
    (["-a", "dpc", "-a", "dpc"], "algorithm named twice"),
    (["-a", "mine={f}/missing.onnx"], "policy '{f}/missing.onnx' of algorithm 'mine' not found"),
    (["-a", "mine={f}/notonnx.bin"], "neither an .onnx file nor a folder"),
    (["-a", "ztc=x.onnx"], "bad algorithm name 'ztc'"),
    (["--policy", "{f}/missing.onnx"], "policy '{f}/missing.onnx' not found"),
    (["--policy", "{f}/notonnx.bin"], "bad --policy '{f}/notonnx.bin': neither an .onnx file nor a folder"),
    (["--policy", "{f}/truncated.onnx"], "cannot read '{f}/truncated.onnx' as an ONNX model"),
    (["--policy", "{f}/text.onnx"], "cannot read '{f}/text.onnx' as an ONNX model"),
    (["--policy", "{f}/walker.onnx"], "is not a g1fall policy export (no action_scale metadata)"),
    (["--policy", "{f}/wrong_input.onnx"], "has inputs ['obs']; a g1fall policy takes one input 'history'"),
    (["--policy", "{f}/wrong_output.onnx"], "a g1fall policy returns one action [1, 29]"),
    (["--policy", "{f}/bad_scale.onnx"], "has bad actuation metadata"),
    (["--policy", "{f}/nan_scale.onnx"], "has bad actuation metadata"),
    (["-a", "ours", "--policy", "{f}/truncated.onnx"], "cannot read '{f}/truncated.onnx' as an ONNX model"),
    (["--policy", "{f}/run_empty"], "no model in '{f}/run_empty'"),
    (["--policy", "{f}/run_badzip"], "cannot load '{f}/run_badzip/final_model.zip' as a g1fall policy"),
    (["--out", "/proc/g1fall-cannot-write"], "cannot write to output folder '/proc/g1fall-cannot-write'"),
]
TRAIN = [
    (["--hyperparams", "{f}/episode0.yml"], "bad G1Fall-v0.env.episode_seconds 0; accepted: a number > 0 and <= 60"),
    (["--hyperparams", "{f}/break7.yml"], "bad G1Fall-v0.curriculum.break_prob 7; accepted: a number >= 0 and <= 1"),
    (["--hyperparams", "{f}/nsteps0.yml"], "bad G1Fall-v0.ppo.n_steps 0; accepted: a number >= 2"),
    (["--hyperparams", "{f}/lr-1.yml"], "bad G1Fall-v0.ppo.learning_rate -1.0; accepted: a number > 0"),
    (["--hyperparams", "{f}/threads0.yml"], "bad G1Fall-v0.train.torch_threads 0; accepted: a number >= 1"),
    (["--hyperparams", "{f}/energy_nan.yml"], "bad G1Fall-v0.reward_weights.motion_energy nan; accepted: a finite"),
    (["--hyperparams", "{f}/friction_reversed.yml"], "bad G1Fall-v0.curriculum.friction [1.0, 0.5]"),
    (["--hyperparams", "{f}/gamma2.yml"], "bad G1Fall-v0.ppo.gamma 2.0"),
    (["--hyperparams", "{f}/invalid.yml"], "not valid YAML"),
    (["--hyperparams", "{f}/list.yml"], "no block for env id 'G1Fall-v0'"),
    (["--hyperparams", "{f}/missing.yml"], "hyperparameters file not found"),
    (["--timesteps", "0"], "bad --timesteps 0; accepted: an integer >= 1"),
    (["--timesteps", "-5"], "bad --timesteps -5"),
    (["--timesteps", "abc"], "Invalid value for '--timesteps'"),
    (["--n-envs", "0"], "bad --n-envs 0; accepted: an integer 1..1024"),
    (["--n-envs", "5000"], "bad --n-envs 5000"),
    (["--seed", "-1"], "bad --seed -1; accepted: an integer >= 0"),
    (["--log-dir", "/proc/g1fall-x"], "cannot write to the folder of --log-dir '/proc/g1fall-x'"),
    (["--resume", "{f}/missing"], "cannot resume '{f}/missing': no config.yml there"),
    (["--resume", "{f}/run_empty"], "cannot resume '{f}/run_empty': no config.yml there"),
    (["--learning-rate", "1"], "No such option: --learning-rate"),
]
EXPORT = [
    (["{f}/missing"], "run folder '{f}/missing' not found"),
    (["{f}/notonnx.bin"], "bad run folder '{f}/notonnx.bin': a file"),
    (["{f}/run_empty"], "no model in '{f}/run_empty'"),
    (["{f}/run_badzip"], "cannot load '{f}/run_badzip/final_model.zip'"),
    (["{f}/run_empty", "--onnx", "policy.txt"], "bad --onnx 'policy.txt'; accepted: a file path ending in .onnx"),
    (["{f}/run_empty", "--steps", "-1"], "bad --steps -1"),
    (["{f}/run_empty", "--steps", "300"], "no checkpoint at 300 steps"),
    (["{f}/run_empty", "--average", "300,x"], "bad --average '300,x'; accepted: two or more distinct"),
    (["{f}/run_empty", "--average", "300,300"], "bad --average '300,300'"),
    (["{f}/run_empty", "--average", "300,600", "--steps", "300"], "--steps and --average exclude each other"),
    (["{f}/run_empty", "--average", "300,600"], "no checkpoint at 300 steps"),
    ([], "Missing argument"),
]
REPORT = [
    (["{f}/missing"], "evaluation folder '{f}/missing' not found"),
    (["{f}/ev_no_csv"], "is not a finished evaluation: missing metrics.csv"),
    (["{f}/ev_empty_csv"], "metrics.csv' holds no results"),
    (["{f}/ev_header_only"], "metrics.csv' holds no results"),
    (["{f}/ev_truncated"], "cannot read '{f}/ev_truncated/summary.json'"),
    (["{f}/ev_list"], "bad '{f}/ev_list/summary.json': expected {scenario: {algorithm: {metric: value}}}"),
    (["{f}/ev_nometrics"], "bad '{f}/ev_nometrics/summary.json'"),
    (["{f}/ev_good", "--compare", "ours"], "bad --compare 'ours'; accepted: two algorithms as A:B"),
    (["{f}/ev_good", "--compare", "ours:dpc"], "--compare names ours, not in this evaluation"),
    (["{f}/ev_good", "--out", "/proc/g1fall-r"], "cannot write to the report folder '/proc/g1fall-r'"),
]
RENDER = [
    (["--rollout", "-1"], "bad --rollout -1; accepted: an integer >= 0"),
    (["--width", "0"], "bad --width 0; accepted: 16..1920 pixels"),
    (["--width", "5000"], "bad --width 5000; accepted: 16..1920 pixels"),
    (["--height", "-3"], "bad --height -3; accepted: 16..1080 pixels"),
    (["--height", "99999"], "bad --height 99999"),
    (["--seconds", "0"], "bad --seconds 0; accepted: 0 < seconds <= 30"),
    (["--seconds", "nan"], "bad --seconds nan"),
    (["--seconds", "1e9"], "bad --seconds 1e+09"),
    (["--before", "-1"], "bad --before -1; accepted: 0 <= before <= 1"),
    (["--before", "nan"], "bad --before nan"),
    (["--fps", "0"], "bad --fps 0; accepted: 1..50"),
    (["--fps", "60"], "bad --fps 60"),
    (["--seed", "-1"], "bad --seed -1"),
    (["--config", "999"], "unknown config '999' of stance-push"),
    (["--config", "-1"], "unknown config '-1' of stance-push"),
    (["--scenario", "fly"], "unknown scenario 'fly'"),
    (["-a", "pid"], "unknown algorithm 'pid'"),
    (["-a", "ours", "--policy", "{f}/missing.onnx"], "policy '{f}/missing.onnx' not found"),
    (["-a", "ours", "--policy", "{f}/text.onnx"], "cannot read '{f}/text.onnx' as an ONNX model"),
    (["--out", "/proc/g1fall-d/x.mp4"], "cannot write to the folder of --out '/proc/g1fall-d'"),
    (["--out", "video.avi"], "bad --out 'video.avi'; accepted: a path ending in .mp4 or .gif"),
]
TUNE = [
    (["--trials", "0"], "bad --trials 0"),
    (["--n-jobs", "0"], "bad --n-jobs 0"),
    (["--timesteps-per-trial", "-1"], "bad --timesteps-per-trial -1"),
    (["--objective", "best"], "unknown objective 'best'"),
    (["--storage", "studies/my.db"], "bad --storage 'studies/my.db'"),
    (["--seed", "-1"], "bad --seed -1"),
    (["--space", "{f}/missing.yml"], "search space file not found"),
    (["--space", "{f}/space_invalid.yml"], "space_invalid.yml: not valid YAML"),
    (["--space", "{f}/space_list.yml"], "space_list.yml: expected a mapping"),
    (["--space", "{f}/space_types.yml"], "bad timesteps_per_trial 'many'"),
    (["--space", "{f}/space_weights.yml"], "reward_weights in {f}/space_weights.yml: expected a mapping"),
    (["--space", "{f}/space_range.yml"], "reward_weights.torques: expected [low, high] of one sign"),
    (["--space", "{f}/space_ppo.yml"], "ppo.learning_rate: expected [low, high] of finite numbers"),
    (["--space", "{f}/space_confirm.yml"], "bad confirm_seeds [6, 5] in {f}/space_confirm.yml; accepted: a list of "
     "distinct integers >= 0, without the subset's seed"),
    (["--hyperparams", "{f}/episode0.yml"], "bad G1Fall-v0.env.episode_seconds 0"),
    (["--log-dir", "/proc/g1fall-t"], "cannot write to output folder '/proc/g1fall-t"),
]
DETECTOR = [
    (["--config", "{f}/missing.yml"], "detector config not found"),
    (["--config", "{f}/det_invalid.yml"], "det_invalid.yml: not valid YAML"),
    (["--config", "{f}/det_list.yml"], "det_list.yml: expected a mapping of detector keys"),
    (["--config", "{f}/det_tilt.yml"], "bad detector key 'tilt_max' -5"),
    (["--config", "{f}/det_consecutive.yml"], "bad detector key 'consecutive' 0.5"),
    (["--config", "{f}/det_nan.yml"], "bad detector key 'tilt_rate_min' nan"),
    (["--config", "{f}/det_order.yml"], "tilt_min 0.7 > tilt_max 0.6"),
    (["--rollouts", "0"], "bad --rollouts 0"),
    (["--minutes", "0"], "bad --minutes 0"),
    (["--minutes", "nan"], "bad --minutes nan"),
    (["--minutes", "1e9"], "bad --minutes 1e+09"),
    (["--seed", "-1"], "bad --seed -1"),
    (["--out", "/proc/g1fall-d/x.json"], "cannot write to the folder of --out '/proc/g1fall-d'"),
    (["--out", "detector.txt"], "bad --out 'detector.txt'; accepted: a path ending in .json"),
]
DEPLOY_SIM = [
    (["-a", "pid"], "unknown fall controller 'pid'; accepted: ours, dpc, crouch, ztc"),
    (["--algorithm", "baseline"], "unknown fall controller 'baseline'"),
    (["--rollouts", "0"], "bad --rollouts 0"),
    (["--seed", "-1"], "bad --seed -1"),
    (["--config", "999"], "unknown config '999' of walk-push"),
    (["--scenario", "fly"], "unknown scenario 'fly'"),
    (["-a", "dpc", "--policy", "{f}/walker.onnx"], "--policy does not apply to --algorithm dpc"),
    (["-a", "ours", "--policy", "{f}/missing.onnx"], "policy '{f}/missing.onnx' not found"),
    (["-a", "ours", "--policy", "{f}/wrong_input.onnx"], "has inputs ['obs']"),
    (["--out", "/proc/g1fall-x"], "cannot write to output folder '/proc/g1fall-x'"),
]
LO = ["--network-interface", "lo"]
DEPLOY = [
    (["--network-interface", "nosuch0"], "unknown network interface 'nosuch0'; accepted: "),
    ([*LO, "--domain-id", "233"], "bad --domain-id 233; accepted: an integer 0..232"),
    ([*LO, "--policy", "{f}/missing.onnx"], "policy '{f}/missing.onnx' not found"),
    ([*LO, "--policy", "{f}/wrong_input.onnx"], "has inputs ['obs']"),
    ([*LO, "--policy", "{f}/text.onnx"], "cannot read '{f}/text.onnx' as an ONNX model"),
    ([*LO, "--speed", "2"], "bad --speed 2"),
    ([*LO, "--stale-ms", "0"], "bad --stale-ms 0"),
    ([*LO, "--log", "/proc/g1fall-x"], "cannot write to the folder of --log '/proc/g1fall-x'"),
    ([], "Missing option '--network-interface'"),
]
SIM_BRIDGE = [
    (["--scenario", "fly"], "unknown scenario 'fly'"),
    (["--config", "999"], "unknown config '999' of walk-push"),
    (["--rollout", "-1"], "bad --rollout -1"),
    (["--seed", "-1"], "bad --seed -1"),
    (["--network-interface", "nosuch0"], "unknown network interface 'nosuch0'"),
    (["--domain-id", "-1"], "bad --domain-id -1"),
    (["--wait", "0"], "bad --wait 0"),
]
DEPLOY_LOG = [
    (["{f}/nosuch"], "cannot read tick log '{f}/nosuch'"),
    (["{f}"], "cannot read tick log '{f}'"),
]
CASES = [(cmd, args, expected) for cmd, table in (
    ("evaluate", EVALUATE), ("train", TRAIN), ("export", EXPORT), ("report", REPORT), ("render", RENDER),
    ("tune", TUNE), ("detector", DETECTOR), ("deploy-sim", DEPLOY_SIM), ("deploy", DEPLOY),
    ("sim-bridge", SIM_BRIDGE), ("deploy-log", DEPLOY_LOG)) for args, expected in table]


@pytest.mark.parametrize("command, args, expected", CASES,
                         ids=[f"{c}-{'_'.join(a)[:60]}" for c, a, _ in CASES])
def test_bad_input_is_one_line_exit_2_nothing_written(command, args, expected, files, tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)  # default outputs (eval/latest, logs/, fall.mp4, policy.onnx) would land here
    before = sorted(p.name for p in files.rglob("*"))
    result = runner.invoke(app, [command, *(a.replace("{f}", str(files)) for a in args)])
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 2, result.output
    assert len(lines) == 1, result.output
    assert expected.replace("{f}", str(files)) in lines[0]
    assert lines[0].startswith("error: ")
    assert "Traceback" not in result.output and result.exception is None or isinstance(result.exception, SystemExit)
    assert list(work.iterdir()) == []  # nothing written
    assert sorted(p.name for p in files.rglob("*")) == before  # nor beside the inputs (a report/ folder, ...)


def test_every_command_has_rows():
    commands = [c.name or c.callback.__name__ for c in app.registered_commands]
    assert {c.replace("_cmd", "").replace("_", "-") for c in commands} == {c for c, _, _ in CASES}


def test_the_console_script_gives_one_line_for_usage_errors(tmp_path):
    """The installed entry point (main()) as a process: unknown option and bad type, one line on stderr, exit 2."""
    import subprocess
    import sys

    for args in (["evaluate", "--bogus"], ["evaluate", "--rollouts", "abc"], ["nosuchcommand"]):
        proc = subprocess.run([sys.executable, "-c", "from g1fall_cli.main import main; main()", *args],
                              capture_output=True, text=True, cwd=tmp_path, timeout=120)
        assert proc.returncode == 2, proc.stderr
        assert len([line for line in proc.stderr.splitlines() if line.strip()]) == 1, proc.stderr
        assert proc.stdout == "" and "Traceback" not in proc.stderr
    shutil.rmtree(tmp_path, ignore_errors=True)


# ---------------------------------------------------------------------------- the edges of every input (issue 47)
# Classes of input that once reached a traceback, a hang or a silent acceptance: each row is refused in one line,
# exit 2, before anything is written (the same check as above).
DEEP_LIST = "G1Fall-v0:\n  n_envs: " + "[" * 20_000 + "]" * 20_000 + "\n"
DEEP_MAP = "G1Fall-v0:\n" + "".join("  " * (i + 1) + f"k{i}:\n" for i in range(40)) + "  " * 41 + "v: 1\n"
# the 551-byte "billion laughs": nine aliases of nine aliases of ... (~10^9 strings once expanded)
LAUGHS = "\n".join(['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]',
                    *(f"{c}: &{c} [{','.join(['*' + p] * 9)}]" for p, c in zip("abcdefgh", "bcdefghi"))]) + "\n"
LONG = "x" * 300


def _write_onnx(path: Path, kind: str) -> None:
    """A policy with the g1fall interface (history [1, 10, 92] -> action [1, 29], the shipped file's action
    metadata) whose network returns NaN (0 / 0), int64, or fails when run on any history but the zero one (a
    reshape to a shape computed from the input: the load's check on a zero history passes)."""
    import numpy as np
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    from g1fall.sim.assets import shipped_policy

    x = helper.make_tensor_value_info("history", TensorProto.FLOAT, [1, 10, 92])
    y = helper.make_tensor_value_info("action", TensorProto.INT64 if kind == "int64" else TensorProto.FLOAT, [1, 29])
    inits = [numpy_helper.from_array(np.zeros((920, 29), np.float32), "w"),
             numpy_helper.from_array(np.array([1, 920], np.int64), "flat"),
             numpy_helper.from_array(np.array([1, 29], np.int64), "shape")]
    nodes = [helper.make_node("Reshape", ["history", "flat"], ["h"]), helper.make_node("MatMul", ["h", "w"], ["z"])]
    if kind == "nan":
        nodes.append(helper.make_node("Div", ["z", "z"], ["action"]))
    elif kind == "int64":
        nodes.append(helper.make_node("Cast", ["z"], ["action"], to=TensorProto.INT64))
    else:  # fails at run time: shape [1, 29 + ceil(max |history|)]
        nodes += [helper.make_node("ReduceMax", ["history"], ["m"], keepdims=0), helper.make_node("Abs", ["m"], ["a"]),
                  helper.make_node("Ceil", ["a"], ["c"]), helper.make_node("Cast", ["c"], ["ci"], to=TensorProto.INT64),
                  helper.make_node("Add", ["shape", "ci"], ["s"]), helper.make_node("Reshape", ["z", "s"], ["action"])]
    graph = helper.make_graph(nodes, "g", [x], [y], initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    for entry in onnx.load(str(shipped_policy())).metadata_props:
        if entry.key not in ("hold_gate", "hold_release_rule", "fault_output"):
            meta = model.metadata_props.add()
            meta.key, meta.value = entry.key, entry.value
    onnx.save(model, str(path))


@pytest.fixture(scope="module")
def edges(tmp_path_factory) -> Path:
    f = tmp_path_factory.mktemp("edges")
    # values the schema once let through to a traceback
    (f / "int_key.yml").write_text("G1Fall-v0:\n  1: 2\n")
    _hyperparams(f / "net_abc.yml", lambda b: b["policy_kwargs"].update(net_arch={"pi": ["abc"], "vf": [256]}))
    _hyperparams(f / "net_neg.yml", lambda b: b["policy_kwargs"].update(net_arch={"pi": [-5], "vf": [256]}))
    _hyperparams(f / "latent.yml", lambda b: b["policy_kwargs"].update(latent_dim=-1))
    _hyperparams(f / "encoder_x.yml", lambda b: b["policy_kwargs"].update(encoder_arch=["x"]))
    _hyperparams(f / "encoder_0.yml", lambda b: b["policy_kwargs"].update(encoder_arch=[0]))
    (f / "deep_list.yml").write_text(DEEP_LIST)
    (f / "deep_map.yml").write_text(DEEP_MAP)
    _hyperparams(f / "nsteps_huge.yml", lambda b: b["ppo"].update(n_steps=10**11))
    (f / "nsteps_1e11.yml").write_text("G1Fall-v0:\n  ppo: {n_steps: 1e11}\n")  # YAML 1.1: a string
    _hyperparams(f / "envs_huge.yml", lambda b: b.update(n_envs=100_000))
    _hyperparams(f / "threads_huge.yml", lambda b: b["train"].update(torch_threads=100_000))
    # silently accepted once
    (f / "block_false.yml").write_text("G1Fall-v0: false\n")
    (f / "dup_key.yml").write_text("G1Fall-v0:\n  n_envs: 8\n  n_envs: 16\n")
    _hyperparams(f / "event_late.yml", lambda b: b["curriculum"].update(event_time=[100, 200]))
    _hyperparams(f / "latency_half.yml", lambda b: b["curriculum"].update(latency_steps=[0.5, 1.5]))
    _hyperparams(f / "crouch_huge.yml", lambda b: b["env"].update(crouch=1e30))
    # runaway work
    (f / "laughs.yml").write_text(LAUGHS)
    (f / "big.yml").write_text("G1Fall-v0:\n  n_envs: 8\n" + "#" * (2 << 20) + "\n")
    (f / "space_nsteps.yml").write_text("ppo: {n_steps: [1, 2]}\n")
    (f / "space_nsteps_float.yml").write_text("ppo: {n_steps: [64.5, 128]}\n")
    (f / "space_gamma.yml").write_text("ppo: {gamma: [5, 10]}\n")
    (f / "space_lr.yml").write_text("ppo: {learning_rate: [-1, -0.5]}\n")
    (f / "space_envs.yml").write_text("n_envs: 100000\n")
    (f / "space_seed.yml").write_text("seed: 100000000000000000000\n")
    (f / "space_laughs.yml").write_text(LAUGHS)
    (f / "det_alias.yml").write_text("tilt_max: &t 0.6\ntilt_min: *t\n")
    _write_onnx(f / "int64.onnx", "int64")
    return f


HUGE = "99999999999999999999"
EDGE_CASES = [
    # values the schema let through to a traceback
    ("train", ["--hyperparams", "{f}/int_key.yml"], "int_key.yml: key 1 is not a string at line 2"),
    ("train", ["--hyperparams", "{f}/net_abc.yml"], "bad G1Fall-v0.policy_kwargs.net_arch.pi ['abc']; accepted: a "
     "list of at most 8 layer sizes, each an integer 1..4096"),
    ("train", ["--hyperparams", "{f}/net_neg.yml"], "bad G1Fall-v0.policy_kwargs.net_arch.pi [-5]"),
    ("train", ["--hyperparams", "{f}/latent.yml"], "bad G1Fall-v0.policy_kwargs.latent_dim -1; accepted: a number >= 1"),
    ("train", ["--hyperparams", "{f}/encoder_x.yml"], "bad G1Fall-v0.policy_kwargs.encoder_arch ['x']"),
    ("train", ["--hyperparams", "{f}/deep_list.yml"], "deep_list.yml: nesting deeper than 32 levels"),
    ("train", ["--hyperparams", "{f}/deep_map.yml"], "deep_map.yml: nesting deeper than 32 levels"),
    ("train", ["--hyperparams", "{f}/nsteps_huge.yml"], "bad G1Fall-v0.ppo.n_steps 100000000000; accepted: a number "
     ">= 2 and <= 262,144"),
    ("train", ["--hyperparams", "{f}/nsteps_1e11.yml"], "G1Fall-v0.ppo.n_steps: expected int, got '1e11'"),
    ("train", ["--hyperparams", "{f}/envs_huge.yml"], "bad G1Fall-v0.n_envs 100000; accepted: a number >= 1 and <= 1024"),
    ("train", ["--hyperparams", "{f}/threads_huge.yml"], "bad G1Fall-v0.train.torch_threads 100000"),
    ("train", ["--seed", "1e23"], "Invalid value for '--seed'"),
    ("train", ["--seed", "100000000000000000000000"], "bad --seed 100000000000000000000000; accepted: an integer >= 0 "
     "and <= 4294967295"),
    ("train", ["--timesteps", "100000000000"], "bad --timesteps 100000000000; accepted: an integer >= 1 and <= "
     "10,000,000,000"),
    ("tune", ["--space", "{f}/space_nsteps.yml", "--tune-ppo"], "bad ppo.n_steps [1, 2] in {f}/space_nsteps.yml: 1 "
     "is out of range; accepted: a number >= 2"),
    ("tune", ["--space", "{f}/space_nsteps_float.yml"], "bad ppo.n_steps [64.5, 128]"),
    ("render", ["--out", LONG + ".mp4"], "a file name of 310 bytes with its _strip.png beside it"),
    ("tune", ["--study-name", LONG, "--storage", "journal:{f}/journal.log"], "bad --study-name"),
    # silently accepted
    ("train", ["--hyperparams", "{f}/encoder_0.yml"], "bad G1Fall-v0.policy_kwargs.encoder_arch [0]"),
    ("train", ["--hyperparams", "{f}/block_false.yml"], "G1Fall-v0: expected a mapping of hyperparameters (or "
     "nothing, for the defaults), got False"),
    ("train", ["--hyperparams", "{f}/dup_key.yml"], "dup_key.yml: key 'n_envs' given twice at line 3; accepted: each "
     "key once"),
    ("train", ["--hyperparams", "{f}/event_late.yml"], "bad G1Fall-v0.curriculum.event_time [100, 200]; accepted: a "
     "range of seconds from the episode's start that ends before the episode does"),
    ("train", ["--hyperparams", "{f}/latency_half.yml"], "bad G1Fall-v0.curriculum.latency_steps [0.5, 1.5]; "
     "accepted: a range [low, high] of integers"),
    ("train", ["--hyperparams", "{f}/crouch_huge.yml"], "bad G1Fall-v0.env.crouch 1e+30; accepted: a number >= -0.75 "
     "and <= 2.2"),
    ("evaluate", ["--bodies", ""], "bad --bodies '': an empty name"),
    ("evaluate", ["--bodies", ","], "bad --bodies ',': an empty name"),
    ("evaluate", ["--bodies", "head,,torso"], "bad --bodies 'head,,torso': an empty name"),
    ("evaluate", ["--scenario", "walk-break", "--broken", ""], "bad --broken '': an empty name"),
    ("evaluate", ["--out", ""], "Invalid value for '--out': an empty path"),
    ("deploy-sim", ["--out", " "], "Invalid value for '--out': an empty path"),
    ("report", ["{f}", "--out", ""], "Invalid value for '--out': an empty path"),
    ("train", ["--log-dir", ""], "Invalid value for '--log-dir': an empty path"),
    ("tune", ["--log-dir", ""], "Invalid value for '--log-dir': an empty path"),
    ("evaluate", ["-a", "x="], "bad algorithm 'x=': no policy after '='"),
    ("evaluate", ["--friction", "0.5,0.5"], "bad --friction '0.5': given twice; accepted: each value once"),
    ("evaluate", ["--gain-scale", "0.8", "--gain-scale", "0.8"], "bad --gain-scale '0.8': given twice"),
    ("evaluate", ["--directions", "90", "--directions", "90"], "bad --directions '90': given twice"),
    ("evaluate", ["--policy", "{f}/int64.onnx"], "output types ['tensor(int64)']; a g1fall policy takes and returns "
     "float32"),
    # runaway work
    ("evaluate", ["--rollouts", HUGE], f"bad --rollouts {HUGE}; accepted: an integer >= 1 and <= 10,000"),
    ("deploy-sim", ["--rollouts", HUGE], f"bad --rollouts {HUGE}; accepted: an integer >= 1 and <= 10,000"),
    ("detector", ["--rollouts", HUGE], f"bad --rollouts {HUGE}"),
    ("evaluate", ["--workers", "100000"], "bad --workers 100000"),
    ("evaluate", ["--seed", HUGE], f"bad --seed {HUGE}"),
    ("render", ["--rollout", HUGE], f"bad --rollout {HUGE}"),
    ("tune", ["--trials", HUGE], f"bad --trials {HUGE}; accepted: an integer >= 1 and <= 10,000"),
    ("tune", ["--n-jobs", "100000"], "bad --n-jobs 100000"),
    ("tune", ["--timesteps-per-trial", "100000000000"], "bad --timesteps-per-trial 100000000000"),
    ("train", ["--hyperparams", "{f}/laughs.yml"], "laughs.yml: anchor '&a' at line 1; accepted: YAML without "
     "anchors and aliases"),
    ("train", ["--hyperparams", "{f}/big.yml"], "big.yml: larger than 1 MiB"),
    ("tune", ["--space", "{f}/space_laughs.yml"], "space_laughs.yml: anchor '&a' at line 1"),
    ("detector", ["--config", "{f}/det_alias.yml"], "det_alias.yml: anchor '&t' at line 1"),
    ("tune", ["--space", "{f}/space_gamma.yml", "--tune-ppo"], "bad ppo.gamma [5, 10] in {f}/space_gamma.yml: 5 is out "
     "of range; accepted: a number > 0 and <= 1"),
    ("tune", ["--space", "{f}/space_lr.yml", "--tune-ppo"], "bad ppo.learning_rate [-1, -0.5] in {f}/space_lr.yml: -1 "
     "is out of range; accepted: a number > 0"),
    ("tune", ["--space", "{f}/space_envs.yml"], "bad n_envs 100000 in {f}/space_envs.yml; accepted: an integer 1..1,024"),
    ("tune", ["--space", "{f}/space_seed.yml"], "bad seed 100000000000000000000"),
    # security: a study name is a folder name (issue 47, item 4)
    ("tune", ["--study-name", "../../../../ESCAPED"], "bad --study-name '../../../../ESCAPED'; accepted: 1 to 100 "
     "letters, digits, '_', '.' or '-', the first a letter or digit"),
    ("tune", ["--study-name", ""], "bad --study-name ''"),
    ("tune", ["--study-name", ".."], "bad --study-name '..'"),
    ("tune", ["--study-name", "a/b"], "bad --study-name 'a/b'"),
]


def _one_line_exit_2(command: str, args: list[str], expected: str, f: Path, work: Path) -> None:
    before = sorted(p.name for p in f.rglob("*"))
    result = runner.invoke(app, [command, *(a.replace("{f}", str(f)) for a in args)])
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 2, result.output
    assert len(lines) == 1, result.output
    assert expected.replace("{f}", str(f)) in " ".join(lines[0].split()), lines[0]
    assert lines[0].startswith("error: ")
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert list(work.iterdir()) == []
    assert sorted(p.name for p in f.rglob("*")) == before


@pytest.mark.parametrize("command, args, expected", EDGE_CASES,
                         ids=[f"{c}-{'_'.join(a)[:50]}" for c, a, _ in EDGE_CASES])
def test_the_edges_are_one_line_exit_2_nothing_written(command, args, expected, edges, tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("COLUMNS", "10000")  # a long path stays on its line
    _one_line_exit_2(command, args, expected, edges, work)


def test_a_bad_mujoco_gl_is_one_line(edges, tmp_path, monkeypatch):
    """mujoco raises on a MUJOCO_GL it does not know when it is imported, which every command does."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("MUJOCO_GL", "bogus")
    _one_line_exit_2("render", [], "bad MUJOCO_GL 'bogus'; accepted: egl (the default for render), osmesa", edges,
                     work)


def test_a_bad_upper_mean_in_metrics_csv_is_one_line(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    _eval_folder(tmp_path / "ev_abc", GOOD_SUMMARY, GOOD_METRICS.replace(",1,550,", ",abc,550,"))
    _one_line_exit_2("report", ["{f}/ev_abc"], "bad upper_mean 'abc' in '{f}/ev_abc/metrics.csv' line 2", tmp_path,
                     work)


# ---------------------------------------------------------------------------- evaluations that meet a bad state
SMALL = ["-a", "dpc", "--rollouts", "1", "--forces", "550", "--directions", "90,180", "--bodies", "torso",
         "--workers", "1"]  # 2 configs x 1 rollout: a few seconds


def _last_line_error(result, expected: str) -> str:
    """The command stopped with one error line, its last, and no traceback."""
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output, result.output
    assert [line for line in lines if line.startswith("error:")] == [lines[-1]], result.output
    assert expected in " ".join(lines[-1].split()), lines[-1]
    return lines[-1]


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and not p.name.endswith(".lock")}


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> Path:
    """The small evaluation, run once without trouble: what every repaired folder must end as."""
    out = tmp_path_factory.mktemp("clean") / "ev"
    result = runner.invoke(app, ["evaluate", *SMALL, "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out


def test_a_policy_returning_nan_is_counted_unstable(edges, tmp_path):
    """A NaN action never reaches MuJoCo (which would zero it: a limp robot with finite metrics): the rollout ends
    and counts as unstable, and its means, of no stable rollout, are NaN."""
    _write_onnx(tmp_path / "nan.onnx", "nan")
    out = tmp_path / "ev"
    result = runner.invoke(app, ["evaluate", *SMALL, "-a", f"mine={tmp_path / 'nan.onnx'}", "--out", str(out)])
    assert result.exit_code == 0, result.output
    entry = json.loads((out / "summary.json").read_text())["stance-push"]
    assert entry["mine"]["unstable_rollouts"] == entry["mine"]["n_rollouts"] == 2
    assert entry["mine"]["contact_force"] != entry["mine"]["contact_force"]  # NaN
    assert entry["dpc"]["unstable_rollouts"] == 0
    assert ("warning: stance-push mine: 2 of 2 rollouts unstable (a non-finite action or a diverged simulation), "
            "left out of its means") in result.output


def test_a_policy_that_fails_at_run_time_is_one_line(tmp_path):
    _write_onnx(tmp_path / "fails.onnx", "fails")
    out = tmp_path / "ev"
    result = runner.invoke(app, ["evaluate", *SMALL, "-a", f"mine={tmp_path / 'fails.onnx'}", "--out", str(out)])
    _last_line_error(result, f"policy '{tmp_path / 'fails.onnx'}' failed at run time (")
    assert not list(out.rglob("*tmp*")) and not (out / "summary.json").exists()


def _enospc(path) -> OSError:
    import errno
    import os

    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))


@pytest.mark.parametrize("when", ["start", "mid-run", "metrics.csv"])
def test_a_full_disk_is_one_line_and_a_resume_finishes_the_run(when, clean, tmp_path, monkeypatch):
    """No space at the start (run.json), after the first result, or while metrics.csv is written: one line naming
    the folder and --resume; no partial file is left that a resume or a report would read (a cut run.json, a
    *.tmp.npz, a cut metrics.csv, a summary of another state); the resume ends as a clean run does."""
    import builtins

    import numpy as np

    from g1fall.bench import benchmark

    out = tmp_path / "ev"
    if when == "start":
        real_write = Path.write_text

        def write_text(self, data, *args, **kwargs):
            if self.name.endswith("run.json.tmp"):
                real_write(self, data[:10])  # what fitted
                raise _enospc(self)
            return real_write(self, data, *args, **kwargs)

        monkeypatch.setattr(Path, "write_text", write_text)
    elif when == "mid-run":
        real_save, saved = np.savez_compressed, []

        def savez(file, **arrays):
            if saved:
                Path(file).write_bytes(b"PK\x03\x04 cut")
                raise _enospc(file)
            saved.append(file)
            return real_save(file, **arrays)

        monkeypatch.setattr(benchmark.np, "savez_compressed", savez)
    else:
        def cut_open(file, mode="r", *args, **kwargs):
            if Path(file).name == "metrics.csv" and "w" in mode:
                with builtins.open(file, mode, *args, **kwargs) as fh:
                    fh.write("scenario,config,algorithm,obj")
                raise _enospc(file)
            return builtins.open(file, mode, *args, **kwargs)

        monkeypatch.setattr(benchmark, "open", cut_open, raising=False)
    result = runner.invoke(app, ["evaluate", *SMALL, "--out", str(out)])
    monkeypatch.undo()
    _last_line_error(result, f"No space left on device): the evaluation in {out} stopped; finished configs are "
                             "kept: free space and rerun the same command with --resume")
    left = {p.name for p in out.rglob("*")}
    assert not [n for n in left if "tmp" in n], left
    assert not {"summary.json", "metrics.csv", "configs.csv"} & left, left
    if (out / "run.json").exists():
        json.loads((out / "run.json").read_text())  # never cut
    again = runner.invoke(app, ["evaluate", *SMALL, "--out", str(out), "--resume"])
    assert again.exit_code == 0, again.output
    assert json.loads((out / "summary.json").read_text()) == json.loads((clean / "summary.json").read_text())
    assert (out / "metrics.csv").read_text() == (clean / "metrics.csv").read_text()


def _run_json(mutate):
    def change(folder: Path) -> None:
        run = json.loads((folder / "run.json").read_text())
        mutate(run)
        (folder / "run.json").write_text(json.dumps(run))
    return change


def _first_result(folder: Path) -> Path:
    return sorted((folder / "raw").rglob("dpc.npz"))[0]


def _truncate(folder: Path) -> None:
    path = _first_result(folder)
    path.write_bytes(path.read_bytes()[:100])


def _keyless(folder: Path) -> None:
    import numpy as np

    np.savez(_first_result(folder), x=np.zeros(1))


CORRUPT = {
    "algorithms-list": (_run_json(lambda r: r.update(algorithms=[])), "run.json is damaged (algorithms []: expected "
                        "{label: {trigger, role, policy_sha256}})"),
    "configs-5": (_run_json(lambda r: r.update(configs=5)), "run.json is damaged (configs 5: expected a list of "
                  "config ids)"),
    "ztc-null": (_run_json(lambda r: r["algorithms"].update(ztc=None)), "run.json is damaged (algorithms.ztc null"),
    "rollouts-text": (_run_json(lambda r: r.update(n_rollouts={"stance-push": "1"})), "run.json is damaged "
                      "(n_rollouts"),
    "run-json-empty": (lambda f: (f / "run.json").write_text(""), "cannot read"),
    "npz-truncated": (_truncate, "damaged result"),
    "npz-keyless": (_keyless, "(no contact_force, motion_energy, actuation_impulse, ...); accepted: delete it and "
                    "rerun the same command with --resume"),
}


@pytest.mark.parametrize("case", list(CORRUPT))
def test_a_damaged_folder_on_resume_is_one_line_and_left_as_it_was(case, clean, tmp_path):
    import shutil as sh

    out = tmp_path / "ev"
    sh.copytree(clean, out)
    damage, expected = CORRUPT[case]
    damage(out)
    before = _files(out)
    result = runner.invoke(app, ["evaluate", *SMALL, "--out", str(out), "--resume"])
    _last_line_error(result, expected)
    assert _files(out) == before


def test_a_study_whose_trials_all_fail_stops_in_one_line(tmp_path, monkeypatch):
    """A cause that fails every trial (here: training raises) stops the study after MAX_FAILED_IN_A_ROW trials
    with one line naming the error, instead of failing trials for ever."""
    from g1fall.bench import benchmark
    from g1fall.learn import tune as tune_mod

    monkeypatch.setattr(benchmark, "scripted_reference", lambda *a, **k: {
        "contact_force": 1.0, "motion_energy": 1.0, "actuation_impulse": 1.0})

    def no_training(*args, **kwargs):
        raise RuntimeError("the device is gone\nmore detail")

    monkeypatch.setattr(tune_mod, "train", no_training)
    (tmp_path / "space.yml").write_text(yaml.safe_dump({
        "reward_weights": {"torques": [-0.029, -0.00029]}, "timesteps_per_trial": 128, "n_envs": 1,
        "eval_rollouts": 1, "max_configs": 1}))
    result = runner.invoke(app, ["tune", "--space", str(tmp_path / "space.yml"), "--log-dir", str(tmp_path / "st"),
                                 "--trials", "50"])
    _last_line_error(result, f"study 'reward-weights' stopped: {tune_mod.MAX_FAILED_IN_A_ROW} trials in a row "
                             "failed, the last (trial 2) with RuntimeError: the device is gone; finished trials are "
                             "kept")
    import optuna

    study = optuna.load_study(study_name="reward-weights", storage=f"sqlite:///{tmp_path / 'st' / 'study.db'}")
    assert [t.state.name for t in study.trials] == ["FAIL"] * tune_mod.MAX_FAILED_IN_A_ROW
    assert "RuntimeError: the device is gone" in (tmp_path / "st" / "trials.csv").read_text()


def test_a_resume_that_asks_no_more_steps_is_one_line(tmp_path):
    """--timesteps is the total a resumed run reaches: at or below the steps it holds, nothing would be trained."""
    cfg = yaml.safe_load(config_mod.DEFAULT_FILE.read_text())
    block = cfg["G1Fall-v0"]
    block.update(n_envs=1, n_timesteps=128, vec_env="dummy")
    block["ppo"].update(n_steps=64, batch_size=64, n_epochs=1)
    block["train"].update(checkpoint_every=64, eval_every=0)
    block["env"].update(walker_bank_seconds=0.5)
    (tmp_path / "tiny.yml").write_text(yaml.safe_dump(cfg))
    result = runner.invoke(app, ["train", "--hyperparams", str(tmp_path / "tiny.yml"), "--log-dir",
                                 str(tmp_path / "logs")])
    assert result.exit_code == 0, result.output
    run = tmp_path / "logs" / "ppo" / "G1Fall-v0_1"
    before = _files(run)
    for steps in ("64", "128"):
        again = runner.invoke(app, ["train", "--resume", str(run), "--timesteps", steps])
        _last_line_error(again, f"nothing to train: '{run}' holds 128 env steps already and --timesteps is {steps}; "
                                "accepted: --timesteps above 128 (the total to reach)")
    assert _files(run) == before


@pytest.mark.parametrize("command", [["deploy", "--network-interface", "lo"], ["sim-bridge"]])
def test_the_robot_commands_without_their_extra_are_one_line(command, monkeypatch, tmp_path):
    from g1fall.robot import dds

    monkeypatch.setattr(dds, "MISSING", "unitree_sdk2py")
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, command)
    assert result.exit_code == 2 and result.output.strip() == (
        "error: the robot interface needs the optional extra 'robot' (unitree_sdk2py is not installed); accepted: "
        "pip install -e \".[robot]\" (or make install)")
    assert list(tmp_path.iterdir()) == []
