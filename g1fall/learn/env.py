"""``G1Fall-v0``: the benchmark's world + observations + rewards + curriculum, as a gymnasium env.

One episode (fixed length, ``episode_seconds``; no termination on falling, falling is the task):
1. reset to a standing state randomised per Table II (initial DoF, extra waist/shoulder/elbow
   randomisation, root velocity), or, with ``walk_start_prob``, to a state recorded from the walker
   walking at 0.15–0.75 m/s, so the policy also learns walking falls;
2. the policy is in control from the start at 50 Hz over the 200 Hz PD with the fall-protection gains:
   target = nominal pose + ``action_scale`` · a, a ∈ [−1, 1]²⁹ (:class:`~g1fall.contract.Actuation`:
   nominal = default pose unless ``crouch`` is set), through the benchmark's own
   :class:`~g1fall.contract.ActionMapper`; with the hold action (an option: ``leg_gain_max`` > 0) a 30th action s
   latches the stiff hold (DPC's) from the episode's start until the first s ≤ 0 at or after the event (with
   ``hold_window`` k: s counts only in the k steps from the event, then the release rule ``release.yml`` lets go);
   each command reaches the PD ``latency_steps`` physics steps late (drawn per episode,
   :meth:`g1fall.sim.robot.World.set_latency`);
3. the event — a push (magnitude, direction, body from the curriculum) or an actuator failure — comes
   at a random time in ``event_time``.

With ``late_takeover_prob`` an episode is taken over late instead (``--trigger detector`` in the
benchmark): from a recorded walker state, standing or walking, the event comes at once and the walker keeps
control until the fall detector fires (with ``late_takeover_holder: dpc``, DPC's stiff hold until the hold's
release rule fires: ``--trigger hold``; with ``gate``, the shipped fault gate's hold: a failure it holds, at a walk
it holds, under DPC's stiff hold until the gate's own release rule fires); the policy's episode starts there, from
the walker's last 10 observations (``info["takeover_delay"]`` of ``reset``: seconds after the event, 0 for
ordinary episodes).

Observations (a Dict): ``obs`` the actor's [ω torso (3), pelvis roll, pitch, q − q0 (29), q̇ (29),
a_{t−1} (29)] = 92; ``history`` the last 10 of them (oldest first, the last is ``obs``);
``privileged`` for the ROA encoder and the critic (see :func:`privileged_names`); with the hold action
``hold_live`` (1 where the next step's s can release the hold: the policy counts s's probability only there).
A numerically unstable simulation ends the episode (truncated, ``info["unstable"] = True``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import mujoco
import numpy as np

from g1fall.bench.controllers import DPC, Walker
from g1fall.bench.detector import GATE_FILE, RELEASE_FILE, DetectorConfig, FallDetector, hold_release, load_gate
from g1fall.bench.detector import load_config as load_detector_config
from g1fall.bench.metrics import BodyEnergy
from g1fall.bench.rollout import tick, watch
from g1fall.bench.scenarios import WALKER, command_for_speed
from g1fall.contract import HISTORY, N_OBS, ActionMapper, Actuation, actor_obs
from g1fall.learn import rewards
from g1fall.learn.curriculum import (
    CurriculumConfig,
    initial_dof,
    root_velocity_range,
    sample_broken,
    sample_push,
)
from g1fall.sim.robot import BREAKABLE, DECIMATION, DEFAULT_POSE, NJ, PUSH_BODIES, SOFT_LIMIT, World

WALK_SPEEDS = (0.15, 0.4, 0.75)  # m/s: the benchmark's walking speeds
LATE_SPEEDS = (0.0, *WALK_SPEEDS)  # late takeovers start standing under the walker, too
CONTACT_BODIES = ("pelvis", "torso_link", "left_wrist_yaw_link", "right_wrist_yaw_link")


@dataclass
class EnvConfig:
    """Everything that shapes the task; a run builds it from its config (:meth:`g1fall.learn.config.TrainConfig.env_config`)."""

    episode_seconds: float = 3.5
    actuation: Actuation = Actuation()  # action → PD target and gains (action_scale, gain scales, crouch)
    reward_weights: dict[str, float] = field(default_factory=lambda: dict(rewards.PAPER_WEIGHTS))
    # replace reward_weights' weights in actuator-failure episodes; a term left out keeps its weight there. A term
    # that helps the push scenarios may cost the walk-break one (contact_force_peak lowers the contact force of
    # falls and raises walk-break's motion energy)
    break_reward_weights: dict[str, float] = field(default_factory=dict)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    walker_bank_seconds: float = 4.0  # walking recorded per speed for walking starts
    # weight of the ankle links in the all-bodies contact term (body_contact), against 1 for every other body: the
    # feet carry the robot while it stands. The benchmark's contact force counts them like any other body.
    ankle_contact_weight: float = 0.1
    # weight of the wrist links (the hands) in body_contact: a policy that braces lands on them, and the benchmark's
    # contact force, a mean over bodies, counts each like the torso; Table I weighs them as any other body (1)
    wrist_contact_weight: float = 1.0


def privileged_names() -> list[str]:
    names = ["push_fx", "push_fy", "push_fz", "push_active"]
    names += [f"push_{b}" for b in PUSH_BODIES] + ["time_since_event"]
    names += [f"broken_{j}" for j in BREAKABLE]
    names += ["base_vx", "base_vy", "base_vz", "base_height"]
    names += ["friction", "torso_mass_offset", "gain_scale", "latency_steps"]
    names += [f"contact_{b}" for b in CONTACT_BODIES]
    return names


N_PRIV = len(privileged_names())


def env_spaces(actuation: Actuation) -> tuple[gym.spaces.Dict, gym.spaces.Box]:
    """(observation space, action space) of the env with this action mapping; a saved model is rebuilt on them."""
    observation = gym.spaces.Dict({
        "obs": gym.spaces.Box(-np.inf, np.inf, (N_OBS,), np.float32),
        "history": gym.spaces.Box(-np.inf, np.inf, (HISTORY, N_OBS), np.float32),
        "privileged": gym.spaces.Box(-np.inf, np.inf, (N_PRIV,), np.float32),
        # with the hold action: 1 where the next step's s can release the hold, else 0 (ROAPolicy leaves s out of
        # the action's log-probability there: it does nothing, and its noise would drown the few steps it counts)
        **({"hold_live": gym.spaces.Box(0.0, 1.0, (1,), np.float32)} if actuation.has_hold else {}),
    })
    # 29 joints (+ the hold action)
    return observation, gym.spaces.Box(-1.0, 1.0, (actuation.n_actions,), np.float32)


def gate_late_takeovers() -> tuple[tuple[float, ...], tuple[str, ...], DetectorConfig]:
    """What ``late_takeover_holder: gate`` trains on, from ``hyperparams/hold_gate.yml``: the late speeds the gate
    holds at (standing always), the failures it holds and its release rule; ValueError (one line) for a bad gate
    file or one that holds no failure (checked when a config is loaded, before a run starts)."""
    gate, rule = load_gate(GATE_FILE)
    faults = tuple(j for j in BREAKABLE if gate.route(j, 0.0) == "hold")
    if not faults:
        raise ValueError(f"{GATE_FILE}: walker_faults names every actuator, so the gate holds no failure; accepted "
                         "for curriculum.late_takeover_holder gate: a gate with an actuator outside walker_faults")
    return tuple(s for s in LATE_SPEEDS if gate.route(faults[0], s) == "hold"), faults, rule


class WalkerBank:
    """States recorded from the walker at the benchmark's speeds (0: standing), for walking starts and late
    takeovers.

    Each entry holds the MuJoCo state, the last 10 actor observations with a_{t−1} = 0 (exactly what the
    benchmark hands the policy when it takes over from the walker) and the walker's own state, to run it on
    from there. :meth:`shared` records it once per process on the nominal model (the envs randomise their
    physics after a start from it).
    """

    _cache: dict[tuple[float, tuple[float, ...]], WalkerBank] = {}

    @classmethod
    def shared(cls, seconds: float, speeds: tuple[float, ...] = WALK_SPEEDS) -> WalkerBank:
        """The bank of ``seconds`` per speed, recorded on a fresh nominal world at the first call in a process."""
        if (seconds, speeds) not in cls._cache:
            cls._cache[seconds, speeds] = cls(World(), seconds, np.random.default_rng(0), speeds)
        return cls._cache[seconds, speeds]

    def __init__(self, world: World, seconds: float, rng: np.random.Generator,
                 speeds: tuple[float, ...] = WALK_SPEEDS):
        self.states: list[tuple[np.ndarray, np.ndarray, tuple]] = []
        walker = Walker(WALKER)
        no_action = np.zeros(NJ)
        for speed in speeds:
            world.reset(joint_pos=DEFAULT_POSE + rng.uniform(-0.05, 0.05, NJ))
            walker.reset(world)
            walker.set_command(command_for_speed(speed))
            hist = np.zeros((HISTORY, N_OBS), dtype=np.float32)
            for k in range(int((2.0 + seconds) / world.control_dt)):
                tick(world, walker)
                hist[:-1] = hist[1:]
                actor_obs(world, no_action, hist[-1])
                if k * world.control_dt >= 2.0 and k % 5 == 0:
                    self.states.append((world.get_state(), hist.copy(), walker.snapshot()))


class G1FallEnv(gym.Env):
    """The G1 fall-protection task (see the module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, config: EnvConfig | None = None, seed: int | None = None):
        super().__init__()
        self.cfg = config or EnvConfig()
        rewards.validate_weights(self.cfg.reward_weights)
        rewards.validate_weights(self.cfg.break_reward_weights)
        self.world = World()
        w = self.world
        self.progress = 0.0
        self.tick = w.control_dt
        self.n_ticks = int(round(self.cfg.episode_seconds / self.tick))
        # action -> PD command, the benchmark controller's own: the hold action's latch (released from the start
        # without one) and the release rule that lets go of a hold outlasting the hold window; its gains are
        # replaced by each episode's draw
        self.mapper = ActionMapper(self.cfg.actuation, hold_release(self.cfg.actuation))
        self.latch = self.mapper.latch
        self._command = self.mapper.resting()  # the PD command of the last step
        lo, hi = w.joint_range[:, 0], w.joint_range[:, 1]
        span = hi - lo
        self.q_low = lo + (1 - SOFT_LIMIT) * span
        self.q_high = lo + SOFT_LIMIT * span
        self.body_weight = np.ones(w.model.nbody - 1)
        for i, name in enumerate(w.body_names):
            if "ankle" in name:
                self.body_weight[i] = self.cfg.ankle_contact_weight
            elif "wrist" in name:
                self.body_weight[i] = self.cfg.wrist_contact_weight
        self.critical = w.critical_ids
        self.contact_ids = np.array([w.body_id(b) for b in CONTACT_BODIES])
        self.torso_mass0 = float(w.model.body_mass[w.torso_id])
        self.torso_inertia0 = w.model.body_inertia[w.torso_id].copy()
        self.observation_space, self.action_space = env_spaces(self.cfg.actuation)
        n_act = self.cfg.actuation.n_actions
        self._hist = np.zeros((HISTORY, N_OBS), dtype=np.float32)
        self._priv = np.zeros(N_PRIV, dtype=np.float32)
        self._action = self.mapper.action  # the clipped action (s and, while held, a[:29] zeroed)
        self._action_prev = np.zeros(n_act)
        self._joint_action = self.mapper.joint_action  # a view: what the observation's a_{t-1} reads
        nb = w.model.nbody - 1
        self._cf_peak = np.zeros(nb)
        # the hot loop's buffers and views into MjData (its arrays never move): nothing is allocated per step
        # contact force per body at each of a policy step's physics steps (squared norms, then their peak)
        self._cf_sq, self._cf_vec = np.zeros((DECIMATION, nb)), np.zeros((DECIMATION, nb, 3))
        self._cf_peak_sq = np.zeros(nb)
        self._body_energy = BodyEnergy(w.body_mass, w.data.cvel[1:], w.data.xipos[1:], w.data.subtree_com[1])
        self._energy_peak = np.zeros(nb)  # per body, over the episode so far (motion_energy_peak)
        self._contact_peak = np.zeros(nb)  # per body, over the episode so far (contact_force_peak)
        self._cfrc, self._xfrc = w.data.cfrc_ext[1:, 3:], w.data.xfrc_applied[1:, :3]
        self._qd_prev = np.zeros(NJ)
        self.event: tuple | None = None  # ("push", body, force, direction, duration) or ("break", joint); set by reset
        self._set_terms()
        self._term_sums: dict[str, float] = {}
        self._reward_state = rewards.RewardState(
            root_lin_vel=w.data.qvel[0:3], contact_force=self._cf_peak, body_weight=self.body_weight,
            critical=self.critical, q=w.q, qd=w.qd, qd_prev=self._qd_prev, q_low=self.q_low, q_high=self.q_high,
            torque=w.data.actuator_force, torque_limit=w.effort_limit, action=self._action,
            action_prev=self._action_prev, energy_peak=self._energy_peak, contact_peak=self._contact_peak)
        # recorded here, not at the first walking reset: building it costs ~0.5 s, once per process
        self._bank = WalkerBank.shared(self.cfg.walker_bank_seconds) if self.cfg.curriculum.walk_start_prob > 0 else None
        self._late_bank: WalkerBank | None = None  # built at the first late takeover
        self._walker: Walker | None = None
        self._holder: Walker | DPC | None = None  # who holds a late takeover until its rule fires
        # with the gate as holder: the speeds and failures it holds (else any event) and its release rule
        self._late_speeds, self._late_faults, self._gate_rule = (
            gate_late_takeovers() if self.cfg.curriculum.late_takeover_holder == "gate" else (LATE_SPEEDS, (), None))
        self._detector: FallDetector | None = None
        self.takeover_delay = 0.0
        self.n_unstable = 0
        if seed is not None:
            self.reset(seed=seed)

    # ------------------------------------------------------------------ curriculum
    def set_progress(self, p: float) -> None:
        """Called by :class:`g1fall.learn.curriculum.CurriculumCallback` through ``env_method``."""
        self.progress = float(np.clip(p, 0.0, 1.0))

    def set_reward_weights(self, weights: dict[str, float]) -> None:
        """New weights, from this step on (``break_reward_weights`` still override them in actuator failures)."""
        rewards.validate_weights(weights)
        self.cfg.reward_weights = dict(weights)
        self._set_terms()

    def _set_terms(self) -> None:
        """Resolve the active reward terms once per weight change, not per step, for push and for actuator-failure
        episodes (:meth:`reset` picks one per episode); which of them read the body energies and the per-body
        peaks (tracked when either kind's terms read them)."""
        weights = self.cfg.reward_weights
        self._terms_by_event = {"push": rewards.active_terms(weights),
                                "break": rewards.active_terms({**weights, **self.cfg.break_reward_weights})}
        self._terms = self._terms_by_event[self.event[0] if self.event else "push"]
        active = {name for terms in self._terms_by_event.values() for name, _, _ in terms}
        self._tracks_peak = "motion_energy_peak" in active
        self._needs_energy = self._tracks_peak or "motion_energy" in active
        self._tracks_contact_peak = "contact_force_peak" in active

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng, w, c = self.np_random, self.world, self.cfg.curriculum
        self._randomise_physics(rng)
        self.mapper.reset()  # a_{t-1} = 0, held again with the hold action
        w.set_latency(0)  # a late takeover's holder commands without latency: only the policy's commands come late
        late = c.late_takeover_prob > 0 and rng.random() < c.late_takeover_prob
        if not (late and self._late_start(rng)):
            self._start(rng)
        self._terms = self._terms_by_event[self.event[0]]
        self._action_prev[:] = self._action
        # until the policy's first command arrives, the PD holds the mapping's resting command
        self._command = self.mapper.resting()
        w.set_latency(self.latency, self._command)
        self._qd_prev[:] = w.qd
        self._term_sums = {}
        self.t = 0
        self._cf_peak[:] = 0.0
        self._energy_peak[:] = 0.0
        self._contact_peak[:] = 0.0
        self._fill_privileged()
        return self._obs(), {"takeover_delay": self.takeover_delay}

    def _start(self, rng: np.random.Generator) -> None:
        """An ordinary episode: standing (Table II) or walking start, the policy in control before the event."""
        w, c, p = self.world, self.cfg.curriculum, self.progress
        walk = c.walk_start_prob > 0 and rng.random() < c.walk_start_prob
        if walk:
            self._bank = self._bank or WalkerBank.shared(self.cfg.walker_bank_seconds)
            state, hist, _ = self._bank.states[int(rng.integers(len(self._bank.states)))]
            w.reset()
            w.set_state(state)
            self._hist[:] = hist
        else:
            vlo, vhi = root_velocity_range(p)
            w.reset(joint_pos=initial_dof(rng, p, DEFAULT_POSE),
                    base_lin_vel=np.array([rng.uniform(vlo, vhi), rng.uniform(vlo, vhi), 0.0]))
            actor_obs(w, self._joint_action, self._hist[-1])
            self._hist[:] = self._hist[-1]
        self.takeover_delay = 0.0
        self.event_tick = 0 if walk else int(round(rng.uniform(*c.event_time) / self.tick))
        self.event = None
        self._sample_event(rng)

    def _late_start(self, rng: np.random.Generator) -> bool:
        """A late takeover: from a walker state, the event at once, the holder in control until its rule fires
        (as :func:`g1fall.bench.rollout.record_window` hands over): the walker until the fall detector fires
        (``--trigger detector``), DPC's stiff hold until the hold's release rule does (``--trigger hold``), or the
        fault gate's hold (``hyperparams/hold_gate.yml``): a failure of an actuator outside its ``walker_faults``
        from a walk at or below its ``max_speed``, DPC's stiff hold until the gate's release rule fires — the
        states the shipped policy's network takes over in, which the ordinary episodes never reach.
        False, and the world reset, when the holder rides the event out for ``late_takeover_max`` s."""
        w, c = self.world, self.cfg.curriculum
        if self._late_bank is None:
            self._build_late_holder()
        holder, detector = self._holder, self._detector
        state, hist, snap = self._late_bank.states[int(rng.integers(len(self._late_bank.states)))]
        w.reset()
        w.set_state(state)
        self._walker.restore(snap)
        self._hist[:] = hist
        self.event = None
        if self._late_faults:
            self.event = ("break", self._late_faults[int(rng.integers(len(self._late_faults)))])
        else:
            self._sample_event(rng)
        self._start_event()
        detector.reset()
        for k in range(int(round(c.late_takeover_max / self.tick)) + 1):
            if watch(w, detector, self._hist) and k > 0:
                self.event_tick = -k  # the event began k ticks before the policy's first step
                self.takeover_delay = k * self.tick
                return True
            tick(w, holder)
            if w.unstable():
                break
        w.reset()
        return False

    def _build_late_holder(self) -> None:
        """The late takeovers' walker bank, holder and rule, at the first late takeover."""
        holder = self.cfg.curriculum.late_takeover_holder
        rule = self._gate_rule or load_detector_config(RELEASE_FILE if holder == "dpc" else None)
        self._late_bank = WalkerBank.shared(self.cfg.walker_bank_seconds, self._late_speeds)
        self._walker = Walker(WALKER)
        self._detector = FallDetector(rule)
        self._holder = self._walker if holder == "walker" else DPC()

    def _randomise_physics(self, rng: np.random.Generator) -> None:
        c, m = self.cfg.curriculum, self.world.model
        self.friction = float(rng.uniform(*c.friction))
        m.geom_friction[self.world.floor_geom, 0] = self.friction
        self.mass_offset = float(rng.uniform(*c.torso_mass_offset))
        m.body_mass[self.world.torso_id] = self.torso_mass0 + self.mass_offset
        m.body_inertia[self.world.torso_id] = self.torso_inertia0 * (1 + self.mass_offset / self.torso_mass0)
        self.gain_scale = float(rng.uniform(*c.gain_scale))
        a, mapper = self.cfg.actuation, self.mapper
        mapper.soft_gains = tuple(g * self.gain_scale for g in a.gains())
        mapper.hold_gains = tuple(g * self.gain_scale for g in a.hold_gains())
        self.latency = int(rng.integers(c.latency_steps[0], c.latency_steps[1] + 1))  # physics steps

    def _sample_event(self, rng: np.random.Generator) -> None:
        c = self.cfg.curriculum
        if rng.random() < c.break_prob:
            self.event = ("break", sample_broken(rng))
        else:
            body, force, direction = sample_push(rng, self.progress, c.push_force)
            self.event = ("push", body, force, direction, float(rng.uniform(*c.push_duration)))

    def _start_event(self) -> None:
        if self.event[0] == "break":
            self.world.break_actuator(self.event[1])
        else:
            _, body, force, direction, duration = self.event
            self.world.push(body, force, direction, duration, self.cfg.curriculum.push_profile)  # the benchmark's

    def step(self, action: np.ndarray):
        """One 50 Hz policy step: 4 physics steps under the PD, then rewards, observations, privileged vector.

        ``info["reward_terms"]`` holds this step's weighted terms; at the episode's last step
        ``info["episode_reward_terms"]`` holds their sums over the episode (what vec envs pass on).
        """
        w, m, d = self.world, self.world.model, self.world.data
        if self.t == self.event_tick:
            self._start_event()
        self._action_prev[:] = self._action
        # the benchmark hands over at the event: before it, s cannot release the hold (a policy that could learned to
        # release at a standing start's first tick, before anything had happened), and the hold window and the
        # release rule start there
        self._command = target, kp, kd = self.mapper.step(action, w, live=self.t >= self.event_tick)
        self._qd_prev[:] = w.qd
        vec, sq = self._cf_vec, self._cf_sq
        for k in range(DECIMATION):
            w.step(target, kp, kd)  # the world applies the episode's latency
            mujoco.mj_rnePostConstraint(m, d)
            np.subtract(self._cfrc, self._xfrc, out=vec[k])  # contact force per body, the push excluded
        # peak over the 4 physics steps, taken squared (one sqrt after): two calls for the four steps
        np.einsum("kij,kij->ki", vec, vec, out=sq)
        np.max(sq, axis=0, out=self._cf_peak_sq)
        np.sqrt(self._cf_peak_sq, out=self._cf_peak)
        self.t += 1
        if w.unstable():
            self.n_unstable += 1
            info = {"unstable": True, "reward_terms": {}, "episode_reward_terms": self._term_sums}
            return self._obs(), 0.0, False, True, info
        state = self._reward_state
        if self._needs_energy:  # the body energies only when a term reads them
            state.body_energy = self._body_energy()
        reward, terms = rewards.compute(state, self._terms, self.tick)
        if self._tracks_peak:
            np.maximum(self._energy_peak, state.body_energy, out=self._energy_peak)
        if self._tracks_contact_peak:
            np.maximum(self._contact_peak, self._cf_peak, out=self._contact_peak)
        sums = self._term_sums
        for name, value in terms.items():
            sums[name] = sums.get(name, 0.0) + value
        self._hist[:-1] = self._hist[1:]
        actor_obs(w, self._joint_action, self._hist[-1])
        self._fill_privileged()
        truncated = self.t >= self.n_ticks
        info = {"reward_terms": terms, "unstable": False}
        if truncated:
            info["episode_reward_terms"] = sums
        return self._obs(), reward, False, truncated, info

    # ------------------------------------------------------------------ read-outs
    def _fill_privileged(self) -> None:
        w, d, e = self.world, self.world.data, self._priv
        e[:] = 0.0
        started = self.t > self.event_tick
        if self.event[0] == "push":
            _, body, force, direction, _ = self.event
            if started:
                e[0:3] = (force * np.cos(direction) / 100.0, force * np.sin(direction) / 100.0, 0.0)
                e[3] = float(w.pushing)
                e[4 + PUSH_BODIES.index(body)] = 1.0
        elif started:
            e[8 + BREAKABLE.index(self.event[1])] = 1.0
        e[7] = (self.t - self.event_tick) * self.tick if started else 0.0
        o = 8 + len(BREAKABLE)
        e[o : o + 3] = d.qvel[0:3]
        e[o + 3] = d.qpos[2]
        e[o + 4 : o + 8] = (self.friction, self.mass_offset, self.gain_scale, self.latency)
        e[o + 8 : o + 8 + len(CONTACT_BODIES)] = self._cf_peak[self.contact_ids - 1] > 1.0

    def hold_live(self) -> bool:
        """Whether the next step's s can release the hold: held, from the event on, inside the hold window."""
        return self.t >= self.event_tick and self.latch.reads_s

    def _obs(self) -> dict[str, np.ndarray]:
        obs = {"obs": self._hist[-1].copy(), "history": self._hist.copy(), "privileged": self._priv.copy()}
        if self.latch.active:
            obs["hold_live"] = np.array([self.hold_live()], dtype=np.float32)
        return obs

