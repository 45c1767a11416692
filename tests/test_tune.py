"""g1fall tune with tiny budgets: a study completes and writes best.yml, continues on rerun, two workers
share one storage, a real PostgreSQL server works (skipped with the reason where none can start)."""

import csv
import json
import logging
import os
import re
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

import optuna
import pytest
import yaml
from g1fall_cli.main import app
from typer.testing import CliRunner

from g1fall.learn import config as config_mod
from g1fall.learn import tune as tune_mod

runner = CliRunner()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tune")
    cfg = yaml.safe_load(config_mod.DEFAULT_FILE.read_text())
    block = cfg["G1Fall-v0"]
    block["ppo"].update(n_steps=64, batch_size=64, n_epochs=1)
    block["env"]["walker_bank_seconds"] = 0.5
    (tmp / "base.yml").write_text(yaml.safe_dump(cfg))
    space = {"reward_weights": {"body_contact": [-0.01, -0.0001], "torques": [-0.029, -0.00029]},
             "timesteps_per_trial": 128, "n_envs": 1, "eval_rollouts": 1, "report_every": 64, "seed": 777,
             "max_configs": 2, "confirm_top": 5, "confirm_seeds": [778]}
    (tmp / "space.yml").write_text(yaml.safe_dump(space))
    return tmp


def tune(files, *args):
    """The study named in ``args`` in files/logs/tune/NAME (--log-dir is the study folder)."""
    name = args[args.index("--study-name") + 1] if "--study-name" in args else "reward-weights"
    return runner.invoke(app, ["tune", "--space", str(files / "space.yml"), "--hyperparams", str(files / "base.yml"),
                               "--log-dir", str(files / "logs" / "tune" / name), *args])


def load_study(files, name):
    return optuna.load_study(study_name=name, storage=f"sqlite:///{files / 'logs' / 'tune' / name / 'study.db'}")


def test_two_trials_write_best_yml_and_rerun_continues(files):
    result = tune(files, "--trials", "2", "--study-name", "s1")
    assert result.exit_code == 0, result.output
    study_dir = files / "logs" / "tune" / "s1"
    study = load_study(files, "s1")
    assert len(study.trials) == 2
    assert (study_dir / "trials.csv").read_text().count("\n") == 3
    for t in study.trials:
        # the weights a trial samples are the weights its env uses
        assert t.user_attrs["env_reward_weights"] == t.user_attrs["reward_weights"]
        assert t.user_attrs["reward_weights"]["body_contact"] == -t.params["w_body_contact"]
    # a line per ended trial: the progress of a study that runs for hours
    assert re.search(r"trial 1 (complete|pruned): score [0-9.]+.* in [0-9.]+ min; 2 of 2 finished", result.output)
    assert_confirmed(files, study, study_dir, result.output)
    again = tune(files, "--trials", "2", "--study-name", "s1")  # finished and confirmed: nothing runs
    assert again.exit_code == 0 and "confirm:" not in again.output and len(load_study(files, "s1").trials) == 2
    states = [t.state.name.lower() for t in study.trials]
    assert (f"study 's1': 2 of 2 trials finished ({states.count('complete')} complete, {states.count('pruned')} "
            "pruned); finished: rerunning the command starts no trial") in " ".join(again.output.split())
    complete = [t.number for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    kept = sorted(p.name for p in (study_dir / "policies").glob("*"))
    assert kept == sorted(f"trial_{n}.onnx" for n in complete)  # the candidates, small enough to commit
    # another machine: the committed study and its kept policies, no run folders; the confirmation still runs
    shutil.rmtree(study_dir / "runs")
    load_study(files, "s1").set_user_attr("confirm", {})
    again = tune(files, "--trials", "2", "--study-name", "s1")
    assert again.exit_code == 0, again.output
    assert again.output.count("confirm: trial") == len(complete) and "not on this machine" not in again.output
    assert load_study(files, "s1").user_attrs["confirm"] == study.user_attrs["confirm"]  # the same scores
    result = tune(files, "--trials", "3", "--study-name", "s1")
    assert result.exit_code == 0, result.output
    study = load_study(files, "s1")
    assert len(study.trials) == 3  # the same study, one trial more
    assert_distinct(study)  # a rerun does not replay the seeded sampler (trial 2 was trial 0's draw)
    assert (study_dir / "history.png").is_file() and (study_dir / "importances.png").is_file()
    result = tune(files, "--trials", "4", "--study-name", "s1", "--timesteps-per-trial", "256")
    assert result.exit_code == 2 and "was run with other timesteps_per_trial" in " ".join(result.output.split())
    assert len(load_study(files, "s1").trials) == 3  # refused before any trial: nothing mixed


def assert_confirmed(files, study, study_dir, output):
    """A finished study rescores its complete trials at the confirm seed; best.yml is the best mean."""
    space = tune_mod.load_space(files / "space.yml")
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    done = study.user_attrs["confirm"]
    assert complete and set(done) == {str(t.number) for t in complete}
    assert all(set(v) == {"778"} for v in done.values())
    assert output.count("confirm: trial") == len(complete)
    means = {t.number: (t.value + done[str(t.number)]["778"]) / 2 for t in complete}
    pick = min(means, key=means.get)
    header = (study_dir / "best.yml").read_text().splitlines()[0]  # a hyperparams file g1fall train takes as it is
    assert f"trial {pick}, mean score {means[pick]:.4f} over subset seeds 777, 778" in header
    assert config_mod.load(study_dir / "best.yml").reward_weights == study.trials[pick].user_attrs["reward_weights"]
    rows = {r["number"]: r for r in csv.DictReader((study_dir / "trials.csv").open())}
    assert float(rows[str(pick)]["confirmed_score"]) == pytest.approx(means[pick])
    # the rescoring is the objective's own scoring: at the study's seed it gives the trial's value again
    t = study.trials[pick]
    n = tune_mod.normalise(tune_mod.subset_metrics(str(tune_mod.trial_policy(t, settings(files, "s1"))), "ours", space),
                           study.user_attrs["scripted_reference"])
    assert tune_mod.scalar_score(n) == t.value


def settings(files, name):
    return tune_mod.TuneSettings(study_name=name, log_dir=files / "logs", base_cfg=config_mod.load(files / "base.yml"),
                                 space=tune_mod.load_space(files / "space.yml"))


def assert_distinct(study):
    params = [tuple(sorted(t.params.items())) for t in study.trials if t.state in tune_mod.FINISHED]
    assert len(set(params)) == len(params), params


def test_two_workers_share_one_study(files):
    result = tune(files, "--trials", "3", "--n-jobs", "2", "--study-name", "s2", "--objective", "multi")
    assert result.exit_code == 0, result.output
    study = load_study(files, "s2")
    done = [t for t in study.trials if t.state in tune_mod.FINISHED]
    assert len(done) == 3  # exactly --trials, not one per worker more
    assert len({t.user_attrs["pid"] for t in done}) == 2  # both processes ran trials
    assert_distinct(study)  # each worker has its own sampler stream
    assert len(study.directions) == 3
    assert (files / "logs" / "tune" / "s2" / "pareto.png").is_file()
    result = tune(files, "--trials", "3", "--study-name", "s2")  # a multi-objective study reopened as scalar
    assert result.exit_code == 2 and "is a --objective multi study" in " ".join(result.output.split())


def test_median_at_checks_the_current_value_once():
    """MedianAt prunes at its one step on the trial's value there (not its best so far), against the complete
    trials' median; never before or after that step, nor before five trials are complete."""
    study = optuna.create_study()
    dist = {"x": optuna.distributions.FloatDistribution(0, 1)}
    for k in range(5):
        study.add_trial(optuna.trial.create_trial(params={"x": 0.5}, distributions=dist, value=1.0,
                                                  intermediate_values={100: 1.0, 200: 1.0 + k / 10, 300: 1.2}))
    pruner = tune_mod.MedianAt(200)

    def decide(curve, on=study):
        trial = optuna.trial.create_trial(params={"x": 0.5}, distributions=dist, value=None, intermediate_values=curve,
                                          state=optuna.trial.TrialState.RUNNING)
        return pruner.prune(on, trial)

    assert decide({100: 0.1, 200: 1.25})  # worse than the median 1.2 at 200 although its best (0.1) is not
    assert not decide({100: 5.0, 200: 1.15})
    assert not decide({100: 5.0})  # before its step
    assert not decide({100: 1.0, 200: 1.0, 300: 9.0})  # after it
    assert decide({100: 1.0, 200: float("nan")})
    few = optuna.create_study()
    few.add_trials(study.trials[:4])
    assert not decide({100: 1.0, 200: 9.0}, few)  # fewer than five complete trials
    assert isinstance(tune_mod.make_pruner(settings_with(prune_at=0)), optuna.pruners.NopPruner)
    assert tune_mod.make_pruner(settings_with(prune_at=300_000)).at == 300_000


def settings_with(**space):
    return tune_mod.TuneSettings(study_name="x", log_dir=Path("."), base_cfg=config_mod.TrainConfig(),
                                 space=tune_mod.Space(reward_weights={}, **space))


def test_killed_trial_is_failed_and_requeued(files):
    study = optuna.create_study(storage=f"sqlite:///{files / 'dead.db'}", study_name="dead")
    trial = study.ask({"w_x": optuna.distributions.FloatDistribution(0.1, 1.0)})
    gone = subprocess.Popen(["true"])
    gone.wait()  # a pid that no longer runs
    trial.set_user_attr("pid", gone.pid)
    trial.set_user_attr("host", tune_mod.HOST)
    alive = study.ask({"w_x": optuna.distributions.FloatDistribution(0.1, 1.0)})
    alive.set_user_attr("pid", os.getpid())  # this process: left alone
    alive.set_user_attr("host", tune_mod.HOST)
    assert tune_mod.recover_dead_trials(study) == [trial.number]
    states = {t.number: t.state for t in study.trials}
    assert states[trial.number] == optuna.trial.TrialState.FAIL and states[alive.number] == optuna.trial.TrialState.RUNNING
    retry = [t for t in study.trials if t.state == optuna.trial.TrialState.WAITING]
    assert len(retry) == 1 and retry[0].user_attrs["retry_of"] == trial.number
    assert tune_mod.recover_dead_trials(study) == []


@pytest.mark.parametrize(
    "args, message",
    [
        (["--trials", "0"], "bad --trials 0; accepted: an integer >= 1"),
        (["--objective", "best"], "unknown objective 'best'; accepted: scalar, multi"),
        (["--storage", "postgresql://me:hunter2@127.0.0.1:9/db"], "cannot open storage 'postgresql://me:***@127.0.0.1:9/db'"),
        (["--storage", "studies/my.db"], "bad --storage 'studies/my.db'; accepted: postgresql://"),
    ],
)
def test_bad_input_is_one_line_exit_2(files, args, message):
    result = tune(files, *args)
    assert result.exit_code == 2
    assert message in " ".join(result.output.split())
    assert "hunter2" not in result.output and "Traceback" not in result.output


def test_mask_url():
    assert tune_mod.mask_url("postgresql://u:p@ss@h:5/d") == "postgresql://u:***@h:5/d"
    assert tune_mod.mask_url("sqlite:///x.db") == "sqlite:///x.db"
    assert tune_mod.mask_url("postgresql://:hunter2@h/d") == "postgresql://:***@h/d"  # a password, no user


@pytest.fixture(scope="module")
def postgres():
    """A throwaway PostgreSQL server on 127.0.0.1 (Debian's postgresql package)."""
    initdb, pg_ctl = shutil.which("initdb"), shutil.which("pg_ctl")
    if not (initdb and pg_ctl):
        pytest.skip("PostgreSQL server binaries (initdb, pg_ctl) not found: apt-get install postgresql")
    prefix: list[str] = []
    if os.geteuid() == 0:  # the server refuses to run as root
        if subprocess.run(["id", "postgres"], capture_output=True).returncode != 0 or not shutil.which("runuser"):
            pytest.skip("running as root and no 'postgres' user to start the server as")
        prefix = ["runuser", "-u", "postgres", "--"]
    root = Path(tempfile.mkdtemp(prefix="g1fall-pg-"))
    os.chmod(root, 0o777)
    data = root / "data"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    try:
        subprocess.run([*prefix, initdb, "-D", str(data), "-A", "trust", "-U", "postgres"], check=True,
                       capture_output=True, timeout=120)
        subprocess.run([*prefix, pg_ctl, "-D", str(data), "-l", str(root / "log"), "-w", "-t", "60", "-o",
                        f"-p {port} -k {root} -c listen_addresses=127.0.0.1", "start"], check=True,
                       capture_output=True, timeout=120)
        subprocess.run([*prefix, shutil.which("createdb") or "createdb", "-h", "127.0.0.1", "-p", str(port),
                        "-U", "postgres", "optuna"], check=True, capture_output=True, timeout=60)
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired, OSError) as exc:
        detail = getattr(exc, "stderr", b"") or b""
        pytest.skip(f"PostgreSQL could not start: {exc} {detail.decode(errors='replace')[-200:]}")
    yield f"postgresql://postgres:s3cret-pw@127.0.0.1:{port}/optuna"
    subprocess.run([*prefix, pg_ctl, "-D", str(data), "-m", "fast", "stop"], capture_output=True, timeout=60)
    shutil.rmtree(root, ignore_errors=True)


def test_study_on_a_real_postgresql_server(files, postgres):
    result = tune(files, "--trials", "1", "--study-name", "pg", "--storage", postgres)
    assert result.exit_code == 0, result.output
    assert "s3cret-pw" not in result.output and "postgres:***@" in " ".join(result.output.split())
    study = optuna.load_study(study_name="pg", storage=postgres)
    assert len(study.trials) == 1 and study.trials[0].state == optuna.trial.TrialState.COMPLETE
    assert "scripted_reference" in study.user_attrs


def test_two_tune_processes_join_one_postgresql_study(files, postgres):
    """Two separate `g1fall tune` processes (as on two machines) on one PostgreSQL study: both contribute,
    no parameters repeat, the study ends with exactly --trials finished trials, no password is printed."""
    import sys

    cmd = [sys.executable, "-c", "from g1fall_cli.main import main; main()", "tune", "--space", str(files / "space.yml"),
           "--hyperparams", str(files / "base.yml"), "--log-dir", str(files / "logs"), "--trials", "4",
           "--study-name", "pg2", "--storage", postgres]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for _ in range(2)]
    outputs = [p.communicate(timeout=600)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs), outputs
    assert all("s3cret-pw" not in out for out in outputs)
    study = optuna.load_study(study_name="pg2", storage=postgres)
    done = [t for t in study.trials if t.state in tune_mod.FINISHED]
    assert len(done) == 4
    assert len({t.user_attrs["pid"] for t in done}) == 2
    assert_distinct(study)


def test_the_scalar_objective_weighs_actuation_impulse_on_its_log():
    """Halving the actuation impulse is worth about 7 % of contact force and motion energy, whatever its ratio to
    the scripted controllers (which is ~6.5 for the shipped policy): it cannot outweigh them."""
    import math

    from g1fall.learn.tune import scalar_score

    base = {"contact_force": 1.0, "motion_energy": 1.0, "actuation_impulse": 6.5}
    halved = {**base, "actuation_impulse": 3.25}
    assert scalar_score(base) == pytest.approx(1.0 + 0.1 * math.log(6.5))
    assert scalar_score(base) - scalar_score(halved) == pytest.approx(0.1 * math.log(2))
    better_cf = {**base, "contact_force": 0.85}  # 15 % less contact force beats halving the impulse
    assert scalar_score(better_cf) < scalar_score(halved)


def test_ctrl_c_fails_the_trial_without_a_traceback_and_other_failures_still_log():
    """Ctrl-C in a trial: Optuna's two warnings (the second with the traceback of wherever training was) are
    dropped, the command's one line says it; a trial failing otherwise keeps Optuna's line, without the traceback."""
    quiet = tune_mod.QuietInterrupt()

    def record(msg, exc=None):
        exc_info = (type(exc), exc, None) if exc else None
        return logging.LogRecord(tune_mod.OPTUNA_TRIAL_LOGGER, logging.WARNING, __file__, 1, msg, None, exc_info)

    assert not quiet.filter(record("Trial 3 failed with parameters: {} because of the following error: "
                                   "KeyboardInterrupt().", KeyboardInterrupt()))
    assert not quiet.filter(record("Trial 3 failed with value None."))
    other = record("Trial 4 failed with parameters: {} because of the following error: ValueError('x').",
                   ValueError("x"))
    assert quiet.filter(other) and other.exc_info is None
    assert "Traceback" not in logging.Formatter().format(other)
    assert quiet.filter(record("Trial 4 failed with value None."))
    assert quiet.filter(record("Trial 5 finished with value: 0.9"))


def test_each_ended_trial_rewrites_trials_csv_and_best_yml(files, capsys):
    """An interrupted study keeps its files up to date: they are written after every trial, not at the end."""
    result = tune(files, "--trials", "1", "--study-name", "s_ended")
    assert result.exit_code == 0, result.output
    study_dir = files / "logs" / "tune" / "s_ended"
    for name in ("trials.csv", "best.yml"):
        (study_dir / name).unlink()
    settings = tune_mod.TuneSettings(
        study_name="s_ended", log_dir=files / "logs", base_cfg=config_mod.load(files / "base.yml"),
        space=tune_mod.load_space(files / "space.yml"), objective="scalar", trials=1)
    study = load_study(files, "s_ended")
    tune_mod.ended(study, study.trials[0], settings)
    assert capsys.readouterr().out.startswith("trial 0 ")
    assert (study_dir / "trials.csv").read_text().count("\n") == 2 and (study_dir / "best.yml").is_file()
    assert not list(study_dir.glob(".*.tmp"))  # written through temporary files, none left behind


def test_a_setting_added_later_at_its_default_does_not_stop_a_study():
    """A study spans sessions while g1fall grows: a key that the stored settings lack is accepted when the
    hyperparams leave it at its default, and refused (one line) when they set it to something else."""
    settings = tune_mod.TuneSettings(study_name="grow", log_dir=Path("unused"), base_cfg=config_mod.load(),
                                     space=tune_mod.load_space(), trials=3)
    mine = tune_mod.study_settings(settings)
    assert mine["base"]["lcp"]["subsample"] == 1.0 == config_mod.TrainConfig().lcp.subsample  # at its default
    assert mine["base"]["env"]["crouch"] == 1.2 != config_mod.TrainConfig().env.crouch  # ppo.yml's own, not the default
    for path, accepted in ((("lcp", "subsample"), True), (("env", "crouch"), False)):
        stored = json.loads(json.dumps(mine))
        del stored["base"][path[0]][path[1]]  # as written by a g1fall that did not have the key yet
        study = optuna.create_study()
        study.set_user_attr("settings", stored)
        if accepted:
            tune_mod.check_settings(study, settings)
        else:
            with pytest.raises(tune_mod.TuneError, match="was run with other base"):
                tune_mod.check_settings(study, settings)


def test_the_space_defaults_are_hyperparams_tune_yml():
    """Space's defaults, which a space file that leaves a setting out gets, are ``hyperparams/tune.yml``'s: the file
    sets every defaulted setting but max_configs (a quick-check knob, 0: all configs), each to the default's value."""
    from dataclasses import MISSING, fields

    data = yaml.safe_load(tune_mod.DEFAULT_SPACE.read_text())
    defaults = {f.name: f.default for f in fields(tune_mod.Space) if f.default is not MISSING}
    assert set(defaults) - set(data) == {"max_configs"}
    space = tune_mod.load_space()
    assert {name: getattr(space, name) for name in defaults} == defaults
