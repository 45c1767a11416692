"""g1fall deploy and sim-bridge: the runtime's commands are the contract's, its safety, the CRC, and a push over
loopback DDS that ends in the fall policy's takeover."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from g1fall.robot import dds

if dds.MISSING:
    pytest.skip(f"the robot extra is not installed ({dds.MISSING}): pip install -e '.[robot]'",
                allow_module_level=True)

from g1fall.bench.controllers import LearnedPolicy, Walker  # noqa: E402
from g1fall.bench.detector import DEFAULT_FILE, FallDetector, load_config  # noqa: E402
from g1fall.bench.rollout import take_over, watch  # noqa: E402
from g1fall.bench.scenarios import command_for_speed  # noqa: E402
from g1fall.contract import HISTORY, N_OBS, actor_obs  # noqa: E402
from g1fall.robot.runtime import FallStack, Messages, Runtime, check_policy, damping_gains, log_metrics, read_log  # noqa: E402
from g1fall.sim.assets import shipped_policy  # noqa: E402
from g1fall.sim.robot import DECIMATION, DEFAULT_POSE, JOINT_NAMES, NJ, World  # noqa: E402

DOMAIN = 100 + os.getpid() % 60  # a domain of this test run's own: runs side by side do not hear each other


@pytest.fixture(scope="module")
def links():
    """A runtime-side and a robot-side link on loopback, or a skip with the one reason DDS could not start."""
    try:
        runtime_side, robot_side = dds.Link("lo", DOMAIN), dds.Link("lo", DOMAIN, robot=True)
    except dds.RobotError as exc:
        pytest.skip(f"DDS cannot start on the loopback interface: {exc}")
    yield runtime_side, robot_side
    runtime_side.close()
    robot_side.close()


def test_a_process_with_open_links_exits(tmp_path):
    """Links left open (a script that never closes them, a command ended by an error) are closed at exit: the
    process ends instead of waiting in Cyclone's deletion for a listener thread at the interpreter's exit."""
    script = ("import time\nfrom g1fall.robot import dds\n"
              f"a, b = dds.Link('lo', {DOMAIN - 60}), dds.Link('lo', {DOMAIN - 60}, robot=True)\n"
              "a.send_route('walker')\ntime.sleep(0.5)\nprint('sent', flush=True)\n")
    try:
        done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.fail("a process with open DDS links did not end within 120 s of its last line")
    assert done.returncode == 0 and "sent" in done.stdout, done.stderr


def message_of(world: World, tick_no: int = 0):
    d = world.data
    return dds.low_state(d.qpos[3:7], d.qvel[3:6], world.q, world.qd, d.actuator_force,
                         np.where(world.alive == 0.0, 1, 0), tick_no, 0)


def test_the_runtimes_commands_are_the_contracts_for_recorded_states():
    """Walker, then a push, the detector's takeover and the fall policy: each tick the runtime, reading only the
    LowState_ of the simulated robot's state, commands what the benchmark's controllers command on that state."""
    world = World()
    world.reset(joint_pos=DEFAULT_POSE + np.random.default_rng(3).uniform(-0.05, 0.05, NJ))
    policy = LearnedPolicy.load(shipped_policy())
    stack = FallStack(LearnedPolicy.load(shipped_policy()), speed=0.4, stand_seconds=0.02)
    walker = Walker()
    walker.reset(world)
    walker.set_command(command_for_speed(0.4))
    detector = FallDetector(load_config(DEFAULT_FILE))
    history = np.repeat(actor_obs(world, np.zeros(NJ))[None], HISTORY, axis=0)
    stack.step(dds.reading_of(message_of(world)), arm=True)  # the one standing tick: the walker starts here
    assert stack.route == "walker"
    active, took_over = walker, None
    for k in range(140):
        world.set_state(world.get_state())  # a recorded state, its kinematics computed from it
        reading = dds.reading_of(message_of(world, k))
        target, kp, kd = stack.step(reading)
        if active is walker and watch(world, detector, history):
            take_over(world, policy, history)
            active, took_over = policy, k
        ref_target, ref_kp, ref_kd = active.act(world)
        assert stack.route == ("walker" if active is walker else "network"), k
        np.testing.assert_allclose(target, ref_target, atol=2e-4, err_msg=f"tick {k}")
        np.testing.assert_array_equal(kp, ref_kp)
        np.testing.assert_array_equal(kd, ref_kd)
        cmd = dds.command_of(dds.low_cmd(target, kp, kd, reading.mode_machine))
        np.testing.assert_allclose(cmd.q, target, rtol=0, atol=1e-7)  # float32 on the wire
        np.testing.assert_allclose(cmd.kp, kp, rtol=1e-6)
        if k == 50:
            world.push("torso", 750.0, np.pi / 2, 0.1, "half-sine")
        for _ in range(DECIMATION):
            world.step(ref_target, ref_kp, ref_kd)
    assert took_over is not None and took_over > 50  # the detector fired after the push, in both


def with_metadata(path: Path, **changes: str) -> Path:
    """A copy of the shipped policy with some metadata values changed."""
    import onnx

    model = onnx.load(str(shipped_policy()))
    for entry in model.metadata_props:
        if entry.key in changes:
            entry.value = changes[entry.key]
    onnx.save(model, str(path))
    return path


@pytest.mark.parametrize("changes, expected", [
    ({"joint_names": json.dumps(list(reversed(JOINT_NAMES)))}, "has joint_names '[\"right_wrist_yaw"),
    ({"joint_names": "not json"}, "has joint_names 'not json'"),
    ({"history": "5"}, "has history '5'; accepted: 10, the contract's"),
    ({"policy_rate_hz": "100"}, "has policy_rate_hz '100'; accepted: 50"),
    ({"g1fall_version": "99"}, "has g1fall_version '99'; accepted: 1.."),
])
def test_a_policy_that_is_not_the_contracts_interface_is_refused(tmp_path, changes, expected):
    path = with_metadata(tmp_path / "p.onnx", **changes)
    with pytest.raises(dds.RobotError) as err:
        check_policy(path)
    assert expected in str(err.value) and "\n" not in str(err.value)
    check_policy(with_metadata(tmp_path / "same.onnx"))  # the shipped file's own values pass


class FakeLink:
    """The DDS link with a hand-set newest state and the commands it was sent."""

    def __init__(self):
        self.state, self.at = None, -np.inf
        self.sent, self.routes = [], []

    def latest(self, topic):
        return self.state, self.at

    def send_command(self, msg):
        self.sent.append(msg)

    def send_route(self, route):
        self.routes.append(route)


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def fake_runtime(stale_after=0.05):
    link, clock, said = FakeLink(), Clock(), []
    codec = Messages(reading_of=lambda r: r, low_cmd=lambda t, kp, kd, mm, msg: (np.array(t), np.array(kp),
                                                                                 np.array(kd)), state_topic="s")
    rt = Runtime(FallStack(LearnedPolicy.load(shipped_policy()), stand_seconds=0.1), link, codec,
                 stale_after=stale_after, clock=clock, say=said.append)
    world = World()
    world.reset()
    return rt, link, clock, said, dds.reading_of(message_of(world))


def is_damping(cmd) -> bool:
    kp, kd = damping_gains()
    return np.array_equal(cmd[1], kp) and np.array_equal(cmd[2], kd)


def test_it_starts_damped_and_a_stale_state_damps_from_the_first_tick_past_the_limit():
    rt, link, clock, said, reading = fake_runtime(stale_after=0.05)
    link.state, link.at = reading, 0.0
    rt.tick(arm=True)
    assert is_damping(link.sent[-1]) and link.routes[-1] == "damping"  # the first command damps, armed or not
    for k in range(30):  # armed, standing, then walking, the state fresh every tick
        clock.now = 0.02 * (k + 1)
        link.at = clock.now - 0.004
        rt.tick(arm=k == 0)
    assert link.routes[-1] == "walker" and not is_damping(link.sent[-1])
    last = clock.now - 0.004  # the state stops coming
    ages = []
    for _ in range(10):
        clock.now += 0.02
        rt.tick()
        ages.append(clock.now - last)
        assert is_damping(link.sent[-1]) == (ages[-1] > 0.05), ages
    link.at = clock.now  # it comes back: the runtime stays damped until restarted
    clock.now += 0.02
    rt.tick()
    assert is_damping(link.sent[-1]) and link.routes[-1] == "stale"
    assert [s for s in said if s.startswith("damping")] == [
        "damping: no LowState_ for 64 ms (limit 50 ms); restart g1fall deploy to arm again"]


def test_a_non_finite_reading_damps_for_good_in_one_line():
    rt, link, clock, said, reading = fake_runtime()
    for k in range(12):
        clock.now = link.at = 0.02 * k
        link.state = reading
        rt.tick(arm=k == 1)
    assert link.routes[-1] == "walker"
    bad = dds.Reading(**{**reading.__dict__, "q": reading.q.copy()})
    bad.q[3] = np.nan
    link.state = bad
    clock.now = link.at = clock.now + 0.02
    rt.tick()
    assert is_damping(link.sent[-1]) and np.isfinite(link.sent[-1][0]).all()
    link.state = reading
    for _ in range(3):
        clock.now = link.at = clock.now + 0.02
        rt.tick()
        assert is_damping(link.sent[-1]) and link.routes[-1] == "nonfinite"
    assert [s for s in said if s.startswith("damping")] == [
        "damping: a non-finite reading or command (NaN or infinity); restart g1fall deploy to arm again"]


def unitree_crc32(words: list[int]) -> int:
    """Unitree's CRC32 (polynomial 0x04C11DB7, MSB first, init 0xFFFFFFFF) over 32-bit words, written out here as
    an independent check of the SDK's compiled one."""
    crc = 0xFFFFFFFF
    for word in words:
        bit = 1 << 31
        for _ in range(32):
            crc = ((crc << 1) & 0xFFFFFFFF) ^ (0x04C11DB7 if crc & 0x80000000 else 0)
            if word & bit:
                crc ^= 0x04C11DB7
            bit >>= 1
    return crc


def low_cmd_crc(msg) -> int:
    """The CRC of a LowCmd_ from its wire layout (unitree_hg: 2 bytes and 2 of padding, 35 motors, 4 words)."""
    values = [msg.mode_pr, msg.mode_machine]
    for m in msg.motor_cmd:
        values += [m.mode, m.q, m.dq, m.tau, m.kp, m.kd, m.reserve]
    values += [*msg.reserve, msg.crc]
    packed = struct.pack("<2B2x" + "B3x5fI" * dds.NUM_MOTORS + "5I", *values)
    words = list(struct.unpack(f"<{len(packed) // 4}I", packed))
    return unitree_crc32(words[:-1])  # every word but the crc itself


def test_the_commands_on_the_wire_carry_a_valid_crc(links):
    """Over loopback DDS: a state in, the runtime's LowCmd_ out, its CRC the one an independent implementation
    computes (and the SDK's), its targets the runtime's."""
    runtime_side, robot_side = links
    world = World()
    world.reset()
    rt = Runtime(FallStack(LearnedPolicy.load(shipped_policy()), stand_seconds=0.1), runtime_side,
                 Messages(dds.reading_of, dds.low_cmd, dds.LOWSTATE_TOPIC), say=lambda line: None)
    deadline = time.monotonic() + 20
    got = []
    while time.monotonic() < deadline and len(got) < 5:
        robot_side.send_state(message_of(world))
        time.sleep(0.01)
        if rt.fresh():
            rt.tick(arm=True)
        time.sleep(0.02)
        msg, _ = robot_side.latest(dds.LOWCMD_TOPIC)
        if msg is not None and (not got or msg is not got[-1]):
            got.append(msg)
    assert len(got) >= 5, f"{len(got)} commands came back over loopback DDS"
    for msg in got:
        assert msg.crc == low_cmd_crc(msg) == dds.crc_of(msg)
        assert all(m.mode == dds.MOTOR_ENABLE for m in msg.motor_cmd[:NJ])
        assert all(m.mode == 0 and m.kp == 0 for m in msg.motor_cmd[NJ:])
    np.testing.assert_allclose(dds.command_of(got[-1]).kp, rt.stack.walker.kp, rtol=1e-6)  # float32 on the wire


ROLLOUT_LIMIT = 300  # s the two processes get for one rollout: bounded, and minutes more than a loaded machine needs


def test_a_push_in_the_bridge_leads_to_a_detector_takeover_and_a_fall(tmp_path, links):
    """The two commands as two processes on loopback DDS: the bridge's push (walk-push config 0), the runtime's
    walker, the detector's takeover, the fall policy's route, a fall; SIGTERM ends the runtime in damping."""
    g1fall = str(Path(sys.executable).with_name("g1fall"))
    domain = str(DOMAIN + 60)
    # lockstep: the bridge's physics waits for each command, so a loaded machine slows the rollout but does not
    # change it; the runtime outlives the bridge's limit (it ends by SIGTERM below) and, under load, may see 50 ms
    # and more between states, so its stale limit is the largest accepted
    commands = {
        "sim-bridge": ["sim-bridge", "--scenario", "walk-push", "--config", "0", "--lockstep", "--domain-id", domain,
                       "--wait", "120", "--out", str(tmp_path / "bridge")],
        "deploy": ["deploy", "--network-interface", "lo", "--domain-id", domain, "--arm", "--speed", "0.15",
                   "--stand-seconds", "0.5", "--seconds", str(ROLLOUT_LIMIT + 60), "--stale-ms", "1000",
                   "--log", str(tmp_path / "ticks")]}
    procs = {name: subprocess.Popen([g1fall, *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for name, args in commands.items()}
    bridge, runtime = procs["sim-bridge"], procs["deploy"]
    said = dict.fromkeys(procs, "")
    try:
        try:
            said["sim-bridge"], _ = bridge.communicate(timeout=ROLLOUT_LIMIT)
        except subprocess.TimeoutExpired:
            pass
        runtime.send_signal(signal.SIGTERM)
        with contextlib.suppress(subprocess.TimeoutExpired):
            said["deploy"], _ = runtime.communicate(timeout=60)
    finally:
        for name, proc in procs.items():  # never left running, whatever failed above
            if proc.poll() is None:
                proc.kill()
                said[name] += f"\n[killed by the test after its limit]\n{proc.communicate()[0]}"
    bridge_out, runtime_out = said["sim-bridge"], said["deploy"]
    report = f"sim-bridge said:\n{bridge_out}\ng1fall deploy said:\n{runtime_out}"
    assert "[killed" not in bridge_out, f"the bridge's rollout did not end within {ROLLOUT_LIMIT} s; {report}"
    assert "[killed" not in runtime_out, f"g1fall deploy did not end within 60 s of SIGTERM; {report}"
    assert bridge.returncode == 0, report
    assert runtime.returncode == 128 + signal.SIGTERM, report
    assert "route: network" in runtime_out and "stopped in damping; tick log" in runtime_out, report
    with np.load(next((tmp_path / "bridge" / "rollouts").glob("*.npz"))) as f:
        assert bool(f["fell"]) and 0 < float(f["trigger_time"]) < 1.0
    info, rows = read_log(next((tmp_path / "ticks").iterdir()))
    routes = [info["routes"][i] for i in rows["route"]]
    changes = [r for i, r in enumerate(routes) if i == 0 or r != routes[i - 1]]
    assert changes[:4] == ["damping", "standing", "walker", "network"], changes
    assert changes[-1] in ("damping", "stale") and rows["kp"][-1].max() == 0.0
    assert log_metrics(rows)["takeover_after_walk_start_s"] > 2.5  # the event comes 2.5 s or more into the walk
    assert rows["obs"].shape[1] == N_OBS
