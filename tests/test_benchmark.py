"""Scenario grids, seeding, determinism across worker counts, resume."""

import json

import numpy as np
import pytest

from g1fall.bench import benchmark, rollout
from g1fall.bench.benchmark import AlgorithmSpec, evaluate, load_result
from g1fall.bench.scenarios import Grid, command_for_speed, configs
from g1fall.sim.robot import World

ALGS = [AlgorithmSpec(a) for a in ("baseline", "ztc", "dpc")]


def test_paper_grids():
    assert len(configs("stance-push")) == 72
    assert len(configs("walk-push")) == 72
    assert len(configs("walk-break")) == 18
    assert {c.force for c in configs("stance-push")} == {350.0, 550.0, 750.0}
    assert {c.direction for c in configs("walk-push")} == {0, 45, 90, 135, 180, 225, 270, 315}
    assert {c.broken for c in configs("walk-break")} == {
        "left_ankle_roll", "left_ankle_pitch", "left_knee", "left_hip_roll", "left_hip_pitch", "left_hip_yaw"}
    assert len({c.id for s in ("stance-push", "walk-push", "walk-break") for c in configs(s)}) == 162


def test_grid_overrides_and_errors():
    g = Grid(forces=(0.0,), directions=(30.0,), bodies=("pelvis",))
    assert [c.id for c in configs("stance-push", g)] == ["0N_30deg_pelvis"]
    assert len(configs("walk-break", Grid(broken=("right_knee",), speeds=(0.4,)))) == 1
    with pytest.raises(ValueError, match="unknown body 'arm'; accepted: head, torso, pelvis"):
        configs("stance-push", Grid(bodies=("arm",)))
    with pytest.raises(ValueError, match="unknown actuator 'left_elbow'"):
        configs("walk-break", Grid(broken=("left_elbow",)))
    with pytest.raises(ValueError, match="unknown scenario 'fly'"):
        configs("fly")


def test_speed_calibration_is_monotone_and_capped():
    assert 0.15 < command_for_speed(0.15) < command_for_speed(0.4) < command_for_speed(0.75) == 1.0


def test_seed_depends_on_config_not_order():
    a, b = configs("stance-push")[:2]
    assert a.seed(0, 0).generate_state(2).tolist() != b.seed(0, 0).generate_state(2).tolist()
    assert a.seed(0, 1).generate_state(2).tolist() == a.seed(0, 1).generate_state(2).tolist()


def _small():
    return configs("stance-push", Grid(forces=(750.0,), directions=(0.0, 180.0), bodies=("torso",))) + configs(
        "walk-break", Grid(broken=("left_knee",), speeds=(0.4,)))


def test_same_seed_same_summary_whatever_the_workers(tmp_path):
    s1 = evaluate(_small(), ALGS, 1, seed=3, out=tmp_path / "w1", workers=1)
    s2 = evaluate(_small(), ALGS, 1, seed=3, out=tmp_path / "w2", workers=2)
    assert json.loads((tmp_path / "w1" / "summary.json").read_text()) == json.loads(
        (tmp_path / "w2" / "summary.json").read_text())
    assert s1 == s2
    s3 = evaluate(_small(), ALGS, 1, seed=4, out=tmp_path / "w3", workers=1)
    assert s3 != s1
    # the paper's ranking claim that holds everywhere here: DPC has the lowest actuation impulse
    for scenario in s1.values():
        assert scenario["dpc"]["actuation_impulse"] < scenario["ztc"]["actuation_impulse"]
    assert set(s1) == {"stance-push", "walk-break"}
    assert s1["walk-break"]["ztc"]["fall_rate"] == 1.0
    rows = (tmp_path / "w1" / "metrics.csv").read_text().splitlines()
    assert rows[0].startswith("scenario,config,algorithm,object,metric,upper_mean")
    assert len(rows) == 1 + 3 * 3 * (30 * 4 + 29)  # configs × algorithms × (4 body metrics + joints)


def _interrupted_run(cfgs, out, monkeypatch, ran=None):
    """A run of ``cfgs`` stopped (Ctrl-C) once the first config is written."""
    real = benchmark.run_config

    def stop_after_first(cfg, *a, **k):
        if cfg.id != cfgs[0].id:
            raise KeyboardInterrupt
        return real(cfg, *a, **k)

    monkeypatch.setattr(benchmark, "run_config", stop_after_first)
    with pytest.raises(KeyboardInterrupt):
        evaluate(cfgs, ALGS, 1, seed=0, out=out, workers=1)
    monkeypatch.setattr(benchmark, "run_config", real)


def test_resume_keeps_finished_configs(tmp_path, monkeypatch):
    cfgs = _small()
    _interrupted_run(cfgs, tmp_path, monkeypatch)
    first = load_result(tmp_path, cfgs[0], "dpc")
    assert first is not None and load_result(tmp_path, cfgs[1], "dpc") is None
    ran = []
    real = benchmark.run_config
    monkeypatch.setattr(benchmark, "run_config", lambda cfg, *a, **k: ran.append(cfg.id) or real(cfg, *a, **k))
    summary = evaluate(cfgs, ALGS, 1, seed=0, out=tmp_path, workers=1, resume=True)
    assert ran == [c.id for c in cfgs[1:]]  # the finished config was not run again
    np.testing.assert_array_equal(load_result(tmp_path, cfgs[0], "dpc")["contact_force"], first["contact_force"])
    assert summary["stance-push"]["dpc"]["n_configs"] == 2
    with pytest.raises(benchmark.BenchmarkError, match="different settings"):
        evaluate(cfgs, ALGS, 2, seed=0, out=tmp_path, workers=1, resume=True)
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["configs"] == [f"{c.scenario}/{c.id}" for c in cfgs]
    assert set(run["algorithms"]) == {"baseline", "ztc", "dpc"}


@pytest.fixture
def one_finished_config(tmp_path):
    """A folder holding one finished config of ZTC, DPC and a copy of the shipped policy (named 'mine')."""
    from g1fall.sim.assets import shipped_policy

    policy = tmp_path / "mine.onnx"
    policy.write_bytes(shipped_policy().read_bytes())
    cfgs = configs("stance-push", Grid(forces=(550.0,), directions=(90.0,), bodies=("torso",)))
    specs = [AlgorithmSpec("ztc"), AlgorithmSpec("mine", str(policy), kind="learned")]
    evaluate(cfgs, specs, 1, seed=0, out=tmp_path / "ev", workers=1)
    return tmp_path / "ev", cfgs, specs, policy


def test_resume_with_replace_reruns_one_policy_beside_the_results_it_keeps(one_finished_config, tmp_path,
                                                                           monkeypatch):
    """--resume --replace NAME: a new file for NAME (a new shipped policy) runs afresh, the others' results stay;
    without --resume, or for a name the command does not run, one line."""
    import onnx

    out, cfgs, specs, policy = one_finished_config
    model = onnx.load(str(policy))
    entry = model.metadata_props.add()
    entry.key, entry.value = "note", "another file"
    other = tmp_path / "other.onnx"
    onnx.save(model, str(other))
    new = [specs[0], AlgorithmSpec("mine", str(other), kind="learned")]
    with pytest.raises(benchmark.BenchmarkError, match="--replace needs --resume"):
        evaluate(cfgs, new, 1, seed=0, out=out, workers=1, replace=["mine"])
    _resume_refused(out, cfgs, new, "bad --replace 'nope'; accepted: an algorithm of this command: ztc, mine",
                    replace=["nope"])
    _resume_refused(out, cfgs, new, "holds algorithms")  # without --replace: refused, as before
    before = load_result(out, cfgs[0], "ztc")["contact_force"]
    ran = []
    real = benchmark.run_config
    monkeypatch.setattr(benchmark, "run_config",
                        lambda cfg, algs, *a, **k: ran.extend(x.label for x in algs) or real(cfg, algs, *a, **k))
    summary = evaluate(cfgs, new, 1, seed=0, out=out, workers=1, resume=True, replace=["mine"])
    assert ran == ["mine"] and set(summary["stance-push"]) == {"ztc", "mine"}
    np.testing.assert_array_equal(load_result(out, cfgs[0], "ztc")["contact_force"], before)
    run = json.loads((out / "run.json").read_text())
    assert run["algorithms"]["mine"]["policy_sha256"] == benchmark.policy_sha256(new[1])
    ran.clear()
    evaluate(cfgs, new, 1, seed=0, out=out, workers=1, resume=True)  # the new file's results are the run's now
    assert ran == []


def _resume_refused(out, cfgs, specs, match, **kw):
    before = sorted(p.name for p in (out / "raw" / "stance-push").iterdir())
    with pytest.raises(benchmark.BenchmarkError, match=match) as info:
        evaluate(cfgs, specs, 1, seed=0, out=out, workers=1, resume=True, **kw)
    assert "\n" not in str(info.value)
    assert sorted(p.name for p in (out / "raw" / "stance-push").iterdir()) == before  # nothing run


def test_resume_refuses_another_grid_push_or_policy(one_finished_config, tmp_path):
    """(Another trigger is another label, ``ztc@det``: a new algorithm, which a resume may add.)"""
    from dataclasses import replace

    out, cfgs, specs, policy = one_finished_config
    run = json.loads((out / "run.json").read_text())
    assert len(run["algorithms"]["mine"]["policy_sha256"]) == 64 and run["algorithms"]["ztc"]["trigger"] == "oracle"
    # the same command resumes (nothing left to run), also from a run.json written before the window was recorded
    evaluate(cfgs, specs, 1, seed=0, out=out, workers=1, resume=True)
    assert run["window"] == 3.0
    (out / "run.json").write_text(json.dumps({k: v for k, v in run.items() if k != "window"}))
    evaluate(cfgs, specs, 1, seed=0, out=out, workers=1, resume=True)
    other_grid = configs("stance-push", Grid(forces=(550.0,), directions=(90.0, 180.0), bodies=("torso",)))
    _resume_refused(out, other_grid, specs, "different settings: .* holds grid 1 configs")
    longer = [replace(c, push_duration=0.3) for c in cfgs]
    _resume_refused(out, longer, specs, "holds push_duration 0.1, this run asks 0.3")
    _resume_refused(out, [replace(c, window=5.0) for c in cfgs], specs, "holds window 3.0, this run asks 5.0")
    # an algorithm may be added to a finished run (same seeded rollouts) or left out; the summary keeps them all
    before = load_result(out, cfgs[0], "ztc")["contact_force"]
    s = evaluate(cfgs, [specs[0], AlgorithmSpec("dpc")], 1, seed=0, out=out, workers=1, resume=True)
    assert set(s["stance-push"]) == {"ztc", "mine", "dpc"} and "paired" in s["stance-push"]["mine"]
    np.testing.assert_array_equal(load_result(out, cfgs[0], "ztc")["contact_force"], before)  # not rerun
    assert set(json.loads((out / "run.json").read_text())["algorithms"]) == {"ztc", "mine", "dpc"}
    other = tmp_path / "other.onnx"
    other.write_bytes(policy.read_bytes() + b"\0")  # another policy file under the same name
    _resume_refused(out, cfgs, [specs[0], AlgorithmSpec("mine", str(other), kind="learned")], "holds algorithms")
    policy.write_bytes(policy.read_bytes()[:-1] + b"\1")  # the same path, other content
    _resume_refused(out, cfgs, specs, "holds algorithms")
    (out / "run.json").write_text('{"n_rollouts": {"stance-push": 1}, "seed": 0}')  # an older g1fall's run.json
    _resume_refused(out, cfgs, specs, "older g1fall")
    (out / "run.json").unlink()
    _resume_refused(out, cfgs, specs, "no run.json")


def test_a_run_json_that_names_the_a0_role_prior_resumes(one_finished_config):
    """Older run.json files record an a = 0 controller's role as "prior": such a folder resumes, its run.json then
    names the role "a0", and any other role is still refused."""
    out, cfgs, specs, policy = one_finished_config
    with_a0 = [*specs, AlgorithmSpec("mine-a0", str(policy), kind="a0")]
    evaluate(cfgs, with_a0, 1, seed=0, out=out, workers=1, resume=True)  # adds mine-a0 to the finished run
    run = json.loads((out / "run.json").read_text())
    assert run["algorithms"]["mine-a0"]["role"] == "a0"
    for old, refused in (("prior", False), ("crouch", True)):
        run["algorithms"]["mine-a0"]["role"] = old
        (out / "run.json").write_text(json.dumps(run))
        if refused:
            _resume_refused(out, cfgs, with_a0, "holds algorithms")
        else:
            evaluate(cfgs, with_a0, 1, seed=0, out=out, workers=1, resume=True)
            assert json.loads((out / "run.json").read_text())["algorithms"]["mine-a0"]["role"] == "a0"


def test_a_longer_window_records_the_same_rollouts_for_longer():
    """--window: the seed does not depend on it, so the first 3 s of a 4.5 s rollout are the 3 s rollout's; a
    run.json written before the window was recorded resumes as a 3 s run."""
    from dataclasses import replace

    from g1fall.bench.benchmark import replay, run_settings

    cfg = configs("walk-break", Grid(broken=("left_knee",), speeds=(0.15,)))[0]
    world = World()
    short = replay(cfg, AlgorithmSpec("dpc"), 0, 0, world)
    long = replay(replace(cfg, window=4.5), AlgorithmSpec("dpc"), 0, 0, world)
    assert short["contact_force"].shape[0] == 600 and long["contact_force"].shape[0] == 900
    for key in ("contact_force", "motion_energy", "actuation_impulse"):
        np.testing.assert_array_equal(long[key][:600], short[key])
    assert run_settings([cfg], ALGS, {"walk-break": 1}, 0)["window"] == 3.0
    with pytest.raises(ValueError, match="bad window 0.5 s; accepted: 1 <= window <= 20"):
        configs("walk-break", Grid(window=0.5))


def test_a_killed_worker_ends_the_run_with_one_line_and_resume_finishes(tmp_path):
    import multiprocessing as mp
    import os
    import signal
    import time

    cfgs = configs("stance-push", Grid(forces=(550.0,), directions=(0.0, 90.0, 180.0, 270.0), bodies=("torso",)))
    ztc = [AlgorithmSpec("ztc")]
    killed = []

    def kill_a_worker(cfg):
        if not killed:
            victim = mp.active_children()[0]
            os.kill(victim.pid, signal.SIGKILL)
            killed.append(cfg.id)

    start = time.monotonic()
    with pytest.raises(benchmark.BenchmarkError, match="worker process died.*--resume") as info:
        evaluate(cfgs, ztc, 1, seed=0, out=tmp_path, workers=2, progress=kill_a_worker)
    assert time.monotonic() - start < 60 and "\n" not in str(info.value)
    assert killed and not mp.active_children()  # no worker left behind
    summary = evaluate(cfgs, ztc, 1, seed=0, out=tmp_path, workers=1, resume=True)
    assert summary["stance-push"]["ztc"]["n_configs"] == 4


def test_a_worker_saves_its_results_and_sends_back_a_message_written_atomically(tmp_path, monkeypatch):
    """A worker killed while it wrote a large result into the pipe left a partial message that the pool's reader
    waited on forever (a hang seen under load, gdb: ``wait_result_broken_or_wakeup`` in ``recv``). The worker
    saves its results itself; what it returns pickles to less than PIPE_BUF, which a pipe writes atomically."""
    import pickle
    import select
    from concurrent.futures.process import _ResultItem

    cfg = configs("stance-push", Grid(forces=(550.0,), directions=(90.0,), bodies=("torso",)))[0]
    monkeypatch.setattr(benchmark, "_WORKER_WORLD", World())
    back = benchmark._worker_run((cfg, (AlgorithmSpec("ztc"), AlgorithmSpec("dpc")), 1, 0, tmp_path))
    assert back == cfg and len(pickle.dumps(_ResultItem(2**31, result=back))) < select.PIPE_BUF
    for name in ("ztc", "dpc"):
        assert benchmark.load_result(tmp_path, cfg, name)["contact_force"].shape == (World().model.nbody - 1,)


def test_unperturbed_control_run_does_not_fall(tmp_path):
    cfgs = configs("stance-push", Grid(forces=(0.0,), directions=(0.0,), bodies=("torso",)))
    s = evaluate(cfgs, [AlgorithmSpec("dpc"), AlgorithmSpec("baseline")], 2, seed=0, out=tmp_path, workers=1)
    assert s["stance-push"]["dpc"]["fall_rate"] == 0.0
    assert s["stance-push"]["baseline"]["fall_rate"] == 0.0


def test_unstable_rollout_is_left_out_and_counted(monkeypatch):
    real = rollout.record_window
    calls = []

    def flaky(world, ctrl, *args, **kwargs):
        arrays, unstable = real(world, ctrl, *args, **kwargs)
        calls.append(1)
        if len(calls) == 1:  # the first rollout "diverges" after 50 steps
            return {k: (v[:50] if v.ndim == 2 else v) for k, v in arrays.items()}, True
        return arrays, unstable

    monkeypatch.setattr(rollout, "record_window", flaky)
    cfg = configs("stance-push", Grid(forces=(550.0,), directions=(0.0,), bodies=("torso",)))[0]
    res = benchmark.run_config(cfg, [AlgorithmSpec("ztc")], 3, seed=0)["ztc"]
    assert res["unstable"].tolist() == [True, False, False]
    assert res["contact_force_per_step"].shape == (600, 30) and np.isfinite(res["contact_force"]).all()


def test_crouch_is_the_learned_mapping_at_zero_action(world):
    """The scripted crouch holds the shipped action mapping's a = 0 target with its gains; a policy whose
    network always outputs 0 gives exactly the crouch's rollout."""
    from g1fall.bench.controllers import Crouch, LearnedPolicy
    from g1fall.contract import SCRIPTED_CROUCH

    crouch = Crouch()
    target, kp, kd = crouch.act(world)
    np.testing.assert_array_equal(target, SCRIPTED_CROUCH.nominal())
    assert kp[3] == pytest.approx(0.1 * benchmark.DPC().kp[3])  # left knee: leg gains x0.1
    zero = LearnedPolicy(lambda h: np.zeros(29), SCRIPTED_CROUCH)
    cfg = configs("stance-push", Grid(forces=(550.0,), directions=(90.0,), bodies=("torso",)))[0]
    res = benchmark.run_config(cfg, [AlgorithmSpec("crouch"), AlgorithmSpec("ours", zero)], 1, seed=3, world=world)
    for m in ("contact_force", "motion_energy", "actuation_impulse"):
        np.testing.assert_array_equal(res["crouch"][m], res["ours"][m])


def test_named_learned_policies_and_their_a0_controllers(tmp_path):
    from g1fall.sim.assets import shipped_policy

    path = str(shipped_policy())
    specs = benchmark.parse_algorithms(["dpc", f"mine={path}", "mine-a0", "ours"])
    assert [(s.label, s.role) for s in specs] == [("dpc", "dpc"), ("mine", "learned"), ("mine-a0", "a0"),
                                                  ("ours", "ours")]
    # the shipped mapping is the scripted crouch, but the file carries a hold gate: its a = 0 controller is the crouch behind
    # that gate, added by default (mine's is there already)
    assert [s.label for s in benchmark.with_a0_controllers(specs)] == ["dpc", "mine", "mine-a0", "ours", "ours-a0"]
    cfgs = configs("stance-push", Grid(forces=(550.0,), directions=(90.0,), bodies=("torso",)))
    s = evaluate(cfgs, specs, 1, seed=0, out=tmp_path, workers=1)["stance-push"]
    assert s["mine"]["contact_force"] == s["ours"]["contact_force"]  # the same file, the same rollouts
    for bad, says in ((["dpc=x.onnx"], "bad algorithm name 'dpc'"), ([f"a b={path}"], "bad algorithm name"),
                      (["m=/nope.onnx"], "policy '/nope.onnx' of algorithm 'm' not found"),
                      (["zz-a0"], "unknown algorithm 'zz-a0'"), (["dpc", "dpc"], "algorithm named twice")):
        with pytest.raises(benchmark.BenchmarkError, match=says):
            benchmark.parse_algorithms(bad)


def test_bootstrap_interval_and_paired_comparison_by_hand():
    assert benchmark.bootstrap_ci([5.0, 5.0, 5.0]) == [5.0, 5.0]
    assert benchmark.bootstrap_ci([1.0]) is None  # one config: no interval (and no NaN in summary.json)
    values = np.arange(20.0)
    lo, hi = benchmark.bootstrap_ci(values)
    assert lo < values.mean() < hi and benchmark.bootstrap_ci(values) == [lo, hi]  # seeded: the same twice
    se = values.std() / np.sqrt(values.size)
    assert hi - lo == pytest.approx(2 * 1.96 * se, rel=0.1)  # the normal interval of a mean
    c = benchmark.paired_comparison([1.0, 2.0, 6.0], [2.0, 2.0, 2.0])
    assert c["diff"] == pytest.approx(1.0) and c["rel"] == pytest.approx(0.5) and c["won"] == pytest.approx(1 / 3)
    assert c["n_configs"] == 3 and c["diff_ci95"][0] <= 1.0 <= c["diff_ci95"][1]
    assert benchmark.paired_comparison([1.0, 1.0], [0.0, 0.0])["rel"] is None


def test_summary_carries_intervals_and_paired_differences(tmp_path):
    cfgs = configs("stance-push", Grid(forces=(550.0,), directions=(90.0, 270.0), bodies=("torso",)))
    s = evaluate(cfgs, [AlgorithmSpec("dpc"), AlgorithmSpec("crouch"), AlgorithmSpec("ours")], 1, seed=5,
                 out=tmp_path, workers=1)["stance-push"]
    per = {a: [load_result(tmp_path, c, a)["contact_force"].mean() for c in cfgs] for a in ("dpc", "ours")}
    cmp = s["ours"]["paired"]["dpc"]["contact_force"]
    assert cmp["diff"] == pytest.approx(np.mean(per["ours"]) - np.mean(per["dpc"]))
    assert cmp["won"] == np.mean(np.array(per["ours"]) < np.array(per["dpc"]))
    assert set(s["ours"]["paired"]) == {"dpc", "crouch"} and "paired" not in s["dpc"]
    lo, hi = s["dpc"]["contact_force_ci95"]
    assert min(per["dpc"]) <= lo <= s["dpc"]["contact_force"] <= hi <= max(per["dpc"])
    json.loads((tmp_path / "summary.json").read_text())  # strict JSON: no NaN


def test_learned_policy_acts_as_the_plain_onnx_feed():
    # LearnedPolicy.from_onnx writes its history straight into the bound ONNX input and clips in place; it must
    # act exactly as the plain sess.run feed with np.clip does
    from g1fall.bench.controllers import LearnedPolicy
    from g1fall.contract import onnx_session
    from g1fall.sim.assets import shipped_policy
    from g1fall.sim.robot import World

    world = World()
    world.reset()
    fast = LearnedPolicy.from_onnx(shipped_policy())
    sess = onnx_session(shipped_policy())
    plain = LearnedPolicy(lambda h: np.clip(sess.run(None, {"history": h})[0][0].astype(np.float64), -1, 1),
                          fast.actuation)
    fast.reset(world)
    plain.reset(world)
    for _ in range(30):
        (t1, kp1, kd1), (t2, _, _) = fast.act(world), plain.act(world)
        assert np.array_equal(t1, t2) and np.array_equal(fast.history, plain.history)
        world.step(t1, kp1, kd1)
    assert np.abs(fast.last_action).max() > 0.01  # the network acted
