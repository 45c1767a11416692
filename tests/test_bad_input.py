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
CASES = [(cmd, args, expected) for cmd, table in (
    ("evaluate", EVALUATE), ("train", TRAIN), ("export", EXPORT), ("report", REPORT), ("render", RENDER),
    ("tune", TUNE), ("detector", DETECTOR), ("deploy-sim", DEPLOY_SIM)) for args, expected in table]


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
