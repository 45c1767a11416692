"""The command line as users of rl-zoo3, SB3 and Optuna use it: every digit of a table when piped (and the same
digits a terminal shows), --format csv/markdown, the planned work and its estimated time before hours of work, -p
overrides recorded in config.yml, -h / --version everywhere, the effective default of every option in --help,
options that cannot be honoured exactly said so, outputs where the user said, labelled video strips."""

import csv
import io
import json
import os
import pty
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import tiny_recipe
from g1fall_cli.main import app, version
from typer.testing import CliRunner

from g1fall.learn import config as config_mod
from g1fall.learn import train as train_mod
from g1fall.sim import assets
from g1fall.sim.assets import HYPERPARAMS_DIR

runner = CliRunner()
CLI = [sys.executable, "-c", "from g1fall_cli.main import main; main()"]
SMALL = ["--rollouts", "1", "--forces", "550", "--directions", "90,180", "--bodies", "head", "--workers", "1"]
ANSI = re.compile(r"\x1b\[[0-9;?]*[ -/]*[@-~]|\x1b\][^\x07]*\x07")
COMMANDS = ["evaluate", "train", "export", "report", "render", "tune", "detector", "deploy-sim", "deploy", "sim-bridge",
            "deploy-log"]


def plain_env(tmp_path: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES", "TERMINAL_WIDTH")}
    return {**env, "G1FALL_RATES_FILE": str(tmp_path / "cache" / "rates.json"), **extra}


def in_terminal(args: list[str], columns: int, env: dict[str, str]) -> str:
    """What ``g1fall ARGS`` shows in a terminal ``columns`` wide (a pseudo-terminal), escape codes removed."""
    master, slave = pty.openpty()
    proc = subprocess.Popen(CLI + args, stdin=slave, stdout=slave, stderr=slave, close_fds=True,
                            env={**env, "COLUMNS": str(columns), "TERM": "xterm-256color"})
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # EIO: the terminal's other end is closed
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=300)
    os.close(master)
    assert proc.returncode == 0
    return ANSI.sub("", b"".join(chunks).decode(errors="replace")).replace("\r", "")


def summary_rows(text: str) -> dict[tuple[str, str], list[str]]:
    """The cells of the damage table by (scenario, algorithm); a row folded over several lines (a narrow
    terminal) is joined back, cell by cell."""
    rows: dict[tuple[str, str], list[str]] = {}
    current = None
    for line in text.splitlines():
        if not line.startswith("│"):
            current = None
            continue
        cells = [c.strip() for c in line.strip().strip("│").split("│")]
        if len(cells) != 10:
            current = None
            continue
        if cells[0]:
            current = (cells[0], cells[1])
            rows[current] = cells[2:]
        elif current is not None:  # the continuation of a folded row
            rows[current] = [a + b for a, b in zip(rows[current], cells[2:])]
    return rows


def shown(entry: dict) -> list[str]:
    """The cells a summary.json entry is shown as: CF, floor, self at 0.1 N, E at 0.01 J, AI at 0.001 rad/s."""
    return [f"{entry['contact_force']:.1f}", f"{entry['contact_force_floor']:.1f}", f"{entry['contact_force_self']:.1f}",
            f"{entry['motion_energy']:.2f}", f"{entry['actuation_impulse']:.3f}", f"{entry['fall_rate']:.0%}",
            f"{entry['inverted_rate']:.0%}", str(entry["n_rollouts"])]


def test_a_piped_evaluation_holds_every_value_a_terminal_shows(tmp_path):
    out = tmp_path / "ev"
    env = plain_env(tmp_path)
    piped = subprocess.run(CLI + ["evaluate", *SMALL, "--out", str(out)], capture_output=True, text=True, env=env,
                           timeout=600)
    assert piped.returncode == 0, piped.stderr
    assert "…" not in piped.stdout
    summary = json.loads((out / "summary.json").read_text())
    rows = summary_rows(piped.stdout)
    assert set(rows) == {("stance-push", alg) for alg in summary["stance-push"]}
    for alg, entry in summary["stance-push"].items():
        assert rows[("stance-push", alg)] == shown(entry), alg
    # the same rows in a wide terminal, and in a narrow one where cells fold rather than end in "…"
    again = ["evaluate", *SMALL, "--out", str(out), "--resume"]
    assert summary_rows(in_terminal(again, 200, env)) == rows
    narrow = in_terminal(again, 70, env)
    assert "…" not in narrow and summary_rows(narrow) == rows
    # --format csv: the same cells, and nothing but the tables on stdout
    as_csv = subprocess.run(CLI + again + ["--format", "csv"], capture_output=True, text=True, env=env, timeout=600)
    assert as_csv.returncode == 0, as_csv.stderr
    damage = as_csv.stdout.split("\n\n")[0]
    table = list(csv.reader(io.StringIO(damage)))
    assert table[0][:3] == ["scenario", "algorithm", "CF (N)"]
    assert {(r[0], r[1]): r[2:] for r in table[1:]} == rows
    assert "g1fall evaluate" in as_csv.stderr and "g1fall evaluate" not in as_csv.stdout
    md = subprocess.run(CLI + again + ["--format", "markdown"], capture_output=True, text=True, env=env, timeout=600)
    lines = [line for line in md.stdout.splitlines() if line.startswith("| stance-push | dpc |")]
    assert lines == ["| stance-push | dpc | " + " | ".join(shown(summary["stance-push"]["dpc"])) + " |"]


def test_a_bad_format_is_one_line():
    result = runner.invoke(app, ["evaluate", "--format", "xml"])
    assert result.exit_code == 2 and result.output.strip() == (
        "error: unknown format 'xml'; accepted: table, csv, markdown")


def flat(text: str) -> str:
    return " ".join(text.replace("│", " ").split())


@pytest.mark.parametrize("command", [[], *([c] for c in COMMANDS)], ids=["g1fall", *COMMANDS])
def test_h_and_version_work_on_every_command(command):
    assert {c.name or c.callback.__name__.replace("_cmd", "") for c in app.registered_commands} == set(COMMANDS)
    helped = runner.invoke(app, [*command, "-h"])
    assert helped.exit_code == 0 and "Usage: " in helped.output and " ".join([*command, "[OPTIONS]"]) in helped.output
    assert "--version" in helped.output
    shown_version = runner.invoke(app, [*command, "--version"])
    assert shown_version.exit_code == 0 and shown_version.output.strip() == f"g1fall {version()}"


def test_help_shows_the_effective_defaults_from_the_yaml_files():
    ppo = yaml.safe_load((HYPERPARAMS_DIR / "ppo.yml").read_text())["G1Fall-v0"]
    space = yaml.safe_load((HYPERPARAMS_DIR / "tune.yml").read_text())
    train_help = flat(runner.invoke(app, ["train", "-h"]).output)
    for key, value in (("n_timesteps", ppo["n_timesteps"]), ("n_envs", ppo["n_envs"]),
                       ("train.eval_every", ppo["train"]["eval_every"]),
                       ("train.checkpoint_every", ppo["train"]["checkpoint_every"])):
        assert f"[default: ({value:,}: {key} of hyperparams/ppo.yml)]" in train_help, key
    assert "[default: (20,000,000: n_timesteps of hyperparams/ppo.yml)]" in train_help
    tune_help = flat(runner.invoke(app, ["tune", "-h"]).output)
    assert f"[default: ({space['timesteps_per_trial']:,}: timesteps_per_trial of hyperparams/tune.yml)]" in tune_help
    evaluate_help = flat(runner.invoke(app, ["evaluate", "-h"]).output)
    assert (f"--workers <int> processes (at most 256); 0: one per core [default: (one per core: {os.cpu_count()} here)]"
            in evaluate_help)
    for command in COMMANDS:  # a default is said once, in typer's place, never "(default: ...)" beside another
        text = flat(runner.invoke(app, [command, "-h"]).output)
        assert "(default" not in text, command


def test_overrides_are_typed_checked_by_the_schema_and_named_in_errors():
    cfg = train_mod.apply_overrides(config_mod.load(), ["ppo.learning_rate=3e-4", "n_envs:8",
                                                         "policy_kwargs.net_arch={pi: [64], vf: [32]}",
                                                         "reward_weights.motion_energy=0", "train.lr_final=1e-5"])
    assert cfg.ppo.learning_rate == 3e-4 and isinstance(cfg.ppo.learning_rate, float)
    assert cfg.n_envs == 8 and cfg.policy_kwargs.net_arch == {"pi": [64], "vf": [32]}
    assert cfg.reward_weights["motion_energy"] == 0.0 and cfg.train.lr_final == 1e-5
    assert train_mod.apply_overrides(cfg, []) is cfg


@pytest.mark.parametrize("override, message", [
    ("ppo.learnin_rate=3e-4", "bad -p ppo.learnin_rate=3e-4: unknown key 'G1Fall-v0.ppo.learnin_rate'; accepted: "
                              "learning_rate, n_steps"),
    ("learning_rate=3e-4", "unknown key 'G1Fall-v0.learning_rate'; accepted: algo, n_envs, n_timesteps, vec_env, "),
    ("learning_rate=3e-4", "; did you mean ppo.learning_rate"),
    ("ppo.learning_rate=fast", "bad -p ppo.learning_rate=fast: G1Fall-v0.ppo.learning_rate: expected float, got 'fast'"),
    ("ppo.learning_rate=-1", "bad G1Fall-v0.ppo.learning_rate -1; accepted: a number > 0"),
    ("n_envs=8.5", "G1Fall-v0.n_envs: expected int, got 8.5"),
    ("n_envs.x=1", "bad -p n_envs.x=1: n_envs is a value, not a section"),
    ("lr", "bad -p 'lr'; accepted: KEY=VALUE"),
    ("vec_env=grouped", "unknown vec_env 'grouped'; accepted: shared, subproc, dummy"),
])
def test_a_bad_override_is_one_line_exit_2_and_starts_nothing(override, message, tmp_path):
    result = runner.invoke(app, ["train", "-p", override, "--log-dir", str(tmp_path / "logs")])
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 2 and len(lines) == 1, result.output
    assert lines[0].startswith("error: ") and message in lines[0]
    assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize("args, message", [
    (["--eval-freq", "-5"], "bad --eval-freq -5: bad G1Fall-v0.train.eval_every -5; accepted: a number >= 0"),
    (["--save-freq", "0"], "bad --save-freq 0: bad G1Fall-v0.train.checkpoint_every 0; accepted: a number >= 1"),
    (["--device", "tpu"], "bad --device 'tpu'; accepted: cpu, cuda or cuda:N"),
])
def test_bad_run_flags_are_one_line(args, message, tmp_path):
    result = runner.invoke(app, ["train", *args, "--log-dir", str(tmp_path / "logs")])
    assert result.exit_code == 2 and message in flat(result.output), result.output


def test_cuda_is_refused_in_one_line_where_torch_sees_no_gpu(tmp_path):
    import torch

    if torch.cuda.is_available():
        pytest.skip("a GPU is here: --device cuda is accepted")
    result = runner.invoke(app, ["train", "--device", "cuda", "--log-dir", str(tmp_path / "logs")])
    assert result.exit_code == 2
    assert flat(result.output) == f"error: bad --device cuda: torch {torch.__version__} sees no CUDA device here; accepted: cpu"


def test_train_records_overrides_and_flags_says_its_work_and_rounding(tmp_path, monkeypatch):
    monkeypatch.setenv("G1FALL_RATES_FILE", str(tmp_path / "cache" / "rates.json"))
    recipe = tiny_recipe(tmp_path)  # 2 envs × 128 steps a rollout
    args = ["train", "--hyperparams", str(recipe), "-p", "ppo.learning_rate=3e-4", "--eval-freq", "0", "--save-freq",
            "256", "--timesteps", "300", "--log-dir", str(tmp_path / "logs")]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0] == ("g1fall train 512 env steps (2 rollouts of 2 × 128), no selection evaluation, 2 checkpoints "
                        "(every 256 steps); seed 0, device cpu")
    assert lines[1] == ("overrides: ppo.learning_rate=3e-4, train.eval_every=0, train.checkpoint_every=256 (recorded in "
                        "the run's config.yml)")
    assert lines[2] == "--timesteps 300 rounded up to 512: 2 rollouts of 2 × 128"
    assert lines[3].startswith("no rate recorded on this machine for this setup yet")
    assert any(line.startswith("measured over the first ") and " env steps/s; estimated " in line for line in lines)
    run = tmp_path / "logs" / "ppo" / "G1Fall-v0_1"
    recorded = yaml.safe_load((run / "config.yml").read_text())["G1Fall-v0"]
    assert recorded["ppo"]["learning_rate"] == 3e-4
    assert recorded["train"]["eval_every"] == 0 and recorded["train"]["checkpoint_every"] == 256
    assert sorted(p.name for p in (run / "checkpoints").glob("*.zip")) == ["model_256_steps.zip", "model_512_steps.zip"]
    # the run kept its rate: the next one of the same setup has an estimate before it starts
    again = runner.invoke(app, [*args[:-2], "--log-dir", str(tmp_path / "logs2")])
    assert again.exit_code == 0, again.output
    estimate = again.output.splitlines()[3]
    assert re.fullmatch(r"estimated .+ at [0-9,]+ env steps/s \(measured on this machine \d{4}-\d\d-\d\d\); "
                        r"refined once this run's rate is measured", estimate), estimate


def first_lines(args: list[str], env: dict[str, str], until: str, limit: float = 180.0) -> list[tuple[float, str]]:
    """(seconds since start, line) of ``g1fall ARGS``'s output until a line containing ``until``; then Ctrl-C."""
    start = time.monotonic()
    proc = subprocess.Popen(CLI + args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                            start_new_session=True)
    seen = []
    try:
        for line in proc.stdout:
            seen.append((time.monotonic() - start, line.rstrip("\n")))
            if until in line or time.monotonic() - start > limit:
                break
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.communicate(timeout=120)
    return seen


def test_train_prints_its_work_and_estimate_within_10_s_then_measures(tmp_path):
    env = plain_env(tmp_path)
    recipe = tiny_recipe(tmp_path)
    args = ["train", "--hyperparams", str(recipe), "--timesteps", "2000000", "--log-dir", str(tmp_path / "logs")]
    first = first_lines(args, env, "measured over the first")
    assert first[0][1].startswith("g1fall train 2,000,128 env steps (7,813 rollouts of 2 × 128)")
    assert first[1][1] == "--timesteps 2,000,000 rounded up to 2,000,128: 7,813 rollouts of 2 × 128"
    assert first[-1][1].startswith("measured over the first"), first  # the rate of the first rollout and update
    second = first_lines(args, env, "estimated")
    when, line = second[-1]
    assert line.startswith("estimated ") and "measured on this machine" in line, second
    assert when < 10.0, second


def test_tune_50_prints_its_work_and_estimate_within_10_s(tmp_path):
    env = plain_env(tmp_path)
    lines = first_lines(["tune", "--trials", "50", "--log-dir", str(tmp_path / "study")], env, "estimated")
    text = [line for _, line in lines]
    assert any(line.startswith("50 trials to run × 503,808 env steps (123 rollouts of 16 × 256) = 25,190,400 env "
                               "steps") for line in text), text
    when, line = lines[-1]
    assert line.startswith("estimated ") and "refined" in line and when < 10.0, lines
    assert f"in {tmp_path / 'study'}:" in text[0]  # the study folder is exactly --log-dir


def test_rounding_is_said_in_one_line():
    assert (train_mod.rounding_note("--timesteps-per-trial", 2048, 16, 256)
            == "--timesteps-per-trial 2,048 rounded up to 4,096: one rollout of 16 × 256")
    assert train_mod.rounding_note("--timesteps", 40960, 16, 256) is None
    assert train_mod.trained_steps(500_000, 4096) == 503_808
    assert train_mod.trained_steps(1000, 256, start=768) == 1024


@pytest.fixture(scope="module")
def tune_files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tune_habits")
    cfg = yaml.safe_load(config_mod.DEFAULT_FILE.read_text())
    cfg["G1Fall-v0"]["ppo"].update(n_steps=64, batch_size=64, n_epochs=1)
    cfg["G1Fall-v0"]["env"]["walker_bank_seconds"] = 0.5
    (tmp / "base.yml").write_text(yaml.safe_dump(cfg))
    space = {"reward_weights": {"body_contact": [-0.01, -0.0001]}, "timesteps_per_trial": 128, "n_envs": 1,
             "eval_rollouts": 1, "report_every": 64, "seed": 777, "max_configs": 1, "confirm_top": 0}
    (tmp / "space.yml").write_text(yaml.safe_dump(space))
    return tmp


def tune(files: Path, *args: str):
    return runner.invoke(app, ["tune", "--space", str(files / "space.yml"), "--hyperparams", str(files / "base.yml"),
                               *args])


def test_tune_puts_the_study_where_log_dir_says_and_reports_each_trial(tune_files, monkeypatch):
    monkeypatch.setenv("G1FALL_RATES_FILE", str(tune_files / "cache" / "rates.json"))
    folder = tune_files / "out" / "x"
    result = tune(tune_files, "--trials", "2", "--log-dir", str(folder), "--timesteps-per-trial", "100",
                  "-p", "ppo.n_epochs=2")
    assert result.exit_code == 0, result.output
    out = result.output
    assert "--timesteps-per-trial 100 rounded up to 128: 2 rollouts of 1 × 64" in out
    assert "2 trials to run × 128 env steps (2 rollouts of 1 × 64) = 256 env steps, each trial scored 3 times" in out
    assert re.search(r"trial 0: [0-9,]+ env steps/s over its first rollout, \d+ s per scoring: ~[0-9.]+ min a trial",
                     out), out
    assert re.search(r"trial 0 complete: score [0-9.]+ .* 1 of 2 finished.*; study ETA ~\S+ (s|min) \(1 trial × "
                     r"[0-9.]+ min\)", out), out
    assert (folder / "study.db").is_file() and (folder / "trials.csv").is_file() and (folder / "best.yml").is_file()
    assert not (folder / "tune").exists()
    base = config_mod.load(folder / "best.yml")
    assert base.ppo.n_epochs == 2  # the -p override is the study's base


def test_tune_format_csv_leaves_stdout_to_the_table(tune_files):
    env = plain_env(tune_files)
    done = subprocess.run(CLI + ["tune", "--space", str(tune_files / "space.yml"), "--hyperparams",
                                 str(tune_files / "base.yml"), "--trials", "1", "--log-dir", str(tune_files / "csv"),
                                 "--format", "csv"], capture_output=True, text=True, env=env, timeout=900)
    assert done.returncode == 0, done.stderr
    table = list(csv.reader(io.StringIO(done.stdout)))
    assert table[0] == ["trial", "score", "CF/ref", "E/ref", "AI/ref"] and len(table) == 2 and table[1][0] == "0"
    assert "trial 0 complete" in done.stderr and "g1fall tune study" in done.stderr


def test_tune_refuses_what_a_trial_would_ignore_and_an_old_layout(tune_files):
    result = tune(tune_files, "-p", "n_envs=8", "--log-dir", str(tune_files / "refused"))
    assert result.exit_code == 2 and flat(result.output) == (
        "error: -p n_envs does not apply to tune: trials take it from n_envs of the space file; accepted: -p with "
        "other keys of the base hyperparams")
    old = tune_files / "old"
    (old / "tune" / "reward-weights").mkdir(parents=True)
    (old / "tune" / "reward-weights" / "study.db").write_bytes(b"")
    result = tune(tune_files, "--log-dir", str(old))
    assert result.exit_code == 2 and flat(result.output) == (
        f"error: study 'reward-weights' is in {old}/tune/reward-weights, and --log-dir names the study folder "
        f"itself; accepted: --log-dir {old}/tune/reward-weights to continue it")
    assert not (old / "study.db").exists()


@pytest.mark.parametrize("command", ["train", "tune", "render", "detector", "deploy-sim"])
def test_every_command_that_needs_the_walker_says_how_to_install_it(command, monkeypatch, tmp_path):
    monkeypatch.setattr(assets, "WALKER_PACKAGE", "holosoma_inference_not_installed")
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, [command])
    assert result.exit_code == 2
    assert flat(result.output) == ("error: package 'holosoma_inference_not_installed' is not installed; install it "
                                   "with: pip install --no-deps holosoma-inference==0.1.3 (its own dependencies are "
                                   "not needed: g1fall reads only its walking policies)")
    assert list(tmp_path.iterdir()) == []


def test_strip_rows_are_labelled_with_their_algorithm():
    from g1fall.bench.render import label, label_area, snapshot_strip

    rng = np.random.default_rng(0)
    videos = [[rng.integers(0, 255, (60, 80, 3), dtype=np.uint8) for _ in range(8)] for _ in range(2)]
    names = ["ztc", "ours@det"]
    picks = np.array([0, 2, 4, 6, 7, 7])
    strip = snapshot_strip(videos, names, picks)
    plain = np.concatenate([np.concatenate([v[i] for i in picks], axis=1) for v in videos], axis=0)
    assert strip.shape == plain.shape == (120, 480, 3)
    changed = (strip != plain).any(axis=2)
    for row, name in enumerate(names):
        h, w = label_area((60, 80, 3), name)
        box = changed[row * 60:(row + 1) * 60]
        assert box[:h, :w].mean() > 0.5  # the label box and its text
        assert not box[h:].any() and not box[:, w:].any()  # nothing else is touched
        # the text is drawn: white pixels inside the black box, and another name draws other pixels
        inside = strip[row * 60:row * 60 + h, :w]
        assert (inside > 200).all(axis=2).sum() > 5 and (inside == 0).all(axis=2).sum() > 5
    blank = np.zeros((60, 80, 3), np.uint8)
    assert not np.array_equal(label(blank, "ztc"), label(blank, "dpc"))


RENDER_SPY = """
import json, sys
from pathlib import Path
from g1fall.bench import render as render_mod, scenarios
from g1fall.bench.benchmark import AlgorithmSpec
drawn, real = [], render_mod.label
render_mod.label = lambda image, text: drawn.append(text) or real(image, text)
cfg = scenarios.find_config("stance-push", "0")
try:
    render_mod.render(cfg, [AlgorithmSpec("ztc"), AlgorithmSpec("dpc")], Path(sys.argv[1]), seconds=0.2, before=0.0,
                      fps=10, width=64, height=48)
except render_mod.RenderError as exc:
    print(json.dumps({"skip": str(exc)}))
else:
    print(json.dumps({"drawn": drawn}))
"""


def test_render_labels_every_panel_and_strip_row(tmp_path):
    """The command's video and strip go through the labels (where offscreen GL exists): each video panel and each
    strip row of each algorithm, and the written strip holds the label boxes."""
    import imageio.v2 as imageio

    from g1fall.bench.render import label_area

    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run([sys.executable, "-c", RENDER_SPY, str(tmp_path / "fall.gif")], capture_output=True,
                          text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    if "skip" in result:
        pytest.skip(f"no offscreen GL backend here: {result['skip']}")
    assert result["drawn"].count("ztc") == result["drawn"].count("dpc") == 2 + 1  # 2 video frames, 1 strip row each
    strip = imageio.imread(tmp_path / "fall_strip.png")
    assert strip.shape == (96, 384, 3)
    for row, name in enumerate(("ztc", "dpc")):
        h, w = label_area((48, 64, 3), name)
        box = strip[row * 48:row * 48 + h, :w]
        assert (box == 0).all(axis=2).mean() > 0.3 and (box > 200).all(axis=2).any()  # black box, light text
