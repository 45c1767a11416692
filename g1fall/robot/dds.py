"""The G1's low-level interface over DDS, as Unitree's own tools speak it: ``rt/lowstate`` in, ``rt/lowcmd`` out.

The robot publishes ``unitree_hg`` ``LowState_`` (the pelvis IMU, 35 motor slots with position, velocity, estimated
torque and error bits) and reads ``LowCmd_`` (per motor: mode, q, dq, τ, Kp, Kd; a CRC over the whole message). The
message types and the CRC are Unitree's, from their Python SDK (the optional extra ``robot``: README, "On the
robot"); the channels are Cyclone DDS's own, on one named network interface, with the SDK's default QoS (what the
robot's other clients use) and no trace file.

Motor slot ``i`` of a 29-DoF G1 is joint ``i`` of :data:`g1fall.sim.robot.JOINT_NAMES` (Unitree's ``G1JointIndex``,
:data:`MOTOR_ORDER`); the six slots after them carry nothing here. The ankles are read and commanded in Unitree's PR
mode (``mode_pr`` 0: pitch and roll, the model's two ankle joints).
"""

from __future__ import annotations

import atexit
import math
import socket
import threading
import time
import weakref
from dataclasses import dataclass

import numpy as np

from g1fall.sim.robot import JOINT_NAMES, NJ

try:  # the optional extra: pip install -e ".[robot]"
    from cyclonedds.core import DDSException, Listener
    from cyclonedds.domain import Domain, DomainParticipant
    from cyclonedds.internal import InvalidSample
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from unitree_sdk2py.idl.default import unitree_hg_msg_dds__LowCmd_, unitree_hg_msg_dds__LowState_
    from unitree_sdk2py.idl.std_msgs.msg.dds_ import String_
    from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_, LowState_
    from unitree_sdk2py.utils.crc import CRC

    MISSING = ""
except ImportError as exc:  # pragma: no cover - the extra's absence is one line at the command line
    MISSING = f"{exc.name or exc}"

LOWSTATE_TOPIC = "rt/lowstate"
LOWCMD_TOPIC = "rt/lowcmd"
# the runtime's route each tick (damping, standing, walker, hold, network): the robot ignores the topic; the sim
# bridge reads it to let the robot off its gantry when the walker starts and to time the takeover
ROUTE_TOPIC = "rt/g1fall/route"
NUM_MOTORS = 35  # motor slots of a unitree_hg message
MOTOR_ENABLE = 1  # MotorCmd_.mode: 1 drives the motor, 0 leaves it without torque
MODE_PR = 0  # LowCmd_.mode_pr: ankles in pitch/roll
MAX_DOMAIN_ID = 232  # the largest DDS domain id (ports of higher ids overflow the RTPS port formula)

# Unitree's G1JointIndex for the 29-DoF robot, slot by slot (unitree_sdk2's g1 examples): checked against the model's
# joint order at start (check_motor_order), so that a reordered model can never drive the wrong motor
MOTOR_ORDER = (
    "left_hip_pitch", "left_hip_roll", "left_hip_yaw", "left_knee", "left_ankle_pitch", "left_ankle_roll",
    "right_hip_pitch", "right_hip_roll", "right_hip_yaw", "right_knee", "right_ankle_pitch", "right_ankle_roll",
    "waist_yaw", "waist_roll", "waist_pitch",
    "left_shoulder_pitch", "left_shoulder_roll", "left_shoulder_yaw", "left_elbow",
    "left_wrist_roll", "left_wrist_pitch", "left_wrist_yaw",
    "right_shoulder_pitch", "right_shoulder_roll", "right_shoulder_yaw", "right_elbow",
    "right_wrist_roll", "right_wrist_pitch", "right_wrist_yaw",
)

# Cyclone DDS on one interface, without the SDK's trace file (/tmp/cdds.LOG): a command writes only where it is told
_CONFIG = """<?xml version="1.0" encoding="UTF-8" ?>
<CycloneDDS><Domain Id="any"><General><Interfaces>
<NetworkInterface name="{iface}" priority="default" multicast="default"/>
</Interfaces></General></Domain></CycloneDDS>"""


_DOMAINS: dict[int, tuple[str, object]] = {}  # domain id -> (interface, Domain) of this process


class RobotError(ValueError):
    """Bad robot-side input or a DDS that cannot start; one line naming the bad value and the accepted ones."""


def require_sdk() -> None:
    """:class:`RobotError` (one line) where the extra ``robot`` is not installed."""
    if MISSING:
        raise RobotError(f"the robot interface needs the optional extra 'robot' ({MISSING} is not installed); "
                         "accepted: pip install -e \".[robot]\" (or make install)")


def check_motor_order(joint_names: tuple[str, ...] = JOINT_NAMES) -> None:
    """:class:`RobotError` unless motor slot i is joint i of the model (and of the policies, which use its order)."""
    if tuple(joint_names) != MOTOR_ORDER:
        bad = next(i for i, (a, b) in enumerate(zip(joint_names, MOTOR_ORDER)) if a != b) if len(joint_names) == NJ \
            else len(joint_names)
        raise RobotError(f"the model's joint order differs from the G1's motor slots at slot {bad}; accepted: "
                         f"{', '.join(MOTOR_ORDER)}")


def interfaces() -> list[str]:
    """The network interfaces of this machine, by name."""
    return sorted(name for _, name in socket.if_nameindex())


def check_link(interface: str, domain_id: int) -> None:
    """:class:`RobotError` for an interface this machine lacks or a domain id outside 0..232."""
    names = interfaces()
    if interface not in names:
        raise RobotError(f"unknown network interface '{interface}'; accepted: {', '.join(names)} (the one wired to "
                         "the robot, lo for the sim bridge on this machine)")
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= MAX_DOMAIN_ID:
        raise RobotError(f"bad --domain-id {domain_id!r}; accepted: an integer 0..{MAX_DOMAIN_ID} (the robot's is 0)")


@dataclass
class Reading:
    """One ``LowState_`` as arrays, in the model's joint order (float64; the message carries float32)."""

    quaternion: np.ndarray  # (4,) w, x, y, z of the pelvis IMU, world frame
    gyro: np.ndarray  # (3,) rad/s, pelvis IMU frame
    q: np.ndarray  # (29,) rad
    dq: np.ndarray  # (29,) rad/s
    tau_est: np.ndarray  # (29,) N·m, the motor drivers' estimate
    motor_error: np.ndarray  # (29,) uint32: the drivers' error bits (0: none)
    mode_machine: int  # the robot's type code, echoed in every LowCmd_
    tick: int

    def finite(self) -> bool:
        return bool(np.isfinite(self.quaternion).all() and np.isfinite(self.gyro).all() and np.isfinite(self.q).all()
                    and np.isfinite(self.dq).all())


def reading_of(msg) -> Reading:
    """The arrays of a ``LowState_``."""
    motors = msg.motor_state[:NJ]
    return Reading(
        quaternion=np.array(msg.imu_state.quaternion, dtype=np.float64),
        gyro=np.array(msg.imu_state.gyroscope, dtype=np.float64),
        q=np.array([m.q for m in motors]), dq=np.array([m.dq for m in motors]),
        tau_est=np.array([m.tau_est for m in motors]),
        motor_error=np.array([m.motorstate for m in motors], dtype=np.uint32),
        mode_machine=int(msg.mode_machine), tick=int(msg.tick))


def crc_of(msg) -> int:
    """Unitree's CRC32 of a ``LowCmd_`` or ``LowState_`` (over the message but its own ``crc`` word)."""
    return CRC().Crc(msg)


def low_cmd(target: np.ndarray, kp: np.ndarray, kd: np.ndarray, mode_machine: int, msg=None):
    """A ``LowCmd_`` for a PD command (target, Kp, Kd per joint; dq* = τ_ff = 0, as the contract's PD law) with its
    CRC; the unused slots stay off. ``msg``: the message to fill (a new one otherwise)."""
    msg = unitree_hg_msg_dds__LowCmd_() if msg is None else msg
    msg.mode_pr = MODE_PR
    msg.mode_machine = int(mode_machine) & 0xFF
    kp, kd = np.broadcast_to(kp, (NJ,)).tolist(), np.broadcast_to(kd, (NJ,)).tolist()
    for i, (m, q) in enumerate(zip(msg.motor_cmd, np.asarray(target, dtype=np.float64).tolist())):
        m.mode, m.q, m.dq, m.tau, m.kp, m.kd = MOTOR_ENABLE, q, 0.0, 0.0, kp[i], kd[i]
        if i == NJ - 1:
            break
    for m in msg.motor_cmd[NJ:]:
        m.mode, m.q, m.dq, m.tau, m.kp, m.kd = 0, 0.0, 0.0, 0.0, 0.0, 0.0
    msg.crc = crc_of(msg)
    return msg


@dataclass
class Command:
    """One ``LowCmd_`` as arrays in the model's joint order: what a motor controller applies."""

    enabled: np.ndarray  # (29,) bool
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    crc_ok: bool


def command_of(msg) -> Command:
    motors = msg.motor_cmd[:NJ]
    return Command(enabled=np.array([m.mode & 1 for m in motors], dtype=bool),
                   q=np.array([m.q for m in motors]), dq=np.array([m.dq for m in motors]),
                   tau=np.array([m.tau for m in motors]), kp=np.array([m.kp for m in motors]),
                   kd=np.array([m.kd for m in motors]), crc_ok=crc_of(msg) == msg.crc)


def low_state(quaternion, gyro, q, dq, tau_est, motor_error, tick: int, mode_machine: int, msg=None):
    """A ``LowState_`` of a (simulated) robot with its CRC (the sim bridge's); ``rpy`` from the quaternion."""
    msg = unitree_hg_msg_dds__LowState_() if msg is None else msg
    msg.tick = int(tick) & 0xFFFFFFFF
    msg.mode_machine = int(mode_machine) & 0xFF
    msg.mode_pr = MODE_PR
    imu = msg.imu_state
    w, x, y, z = (float(v) for v in quaternion)
    imu.quaternion = [w, x, y, z]
    imu.gyroscope = [float(v) for v in gyro]
    imu.rpy = [math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
               math.asin(min(1.0, max(-1.0, 2 * (w * y - z * x)))),
               math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))]
    errors = np.asarray(motor_error).tolist()
    for i, (m, qi, dqi, ti) in enumerate(zip(msg.motor_state, np.asarray(q).tolist(), np.asarray(dq).tolist(),
                                             np.asarray(tau_est).tolist())):
        m.mode, m.q, m.dq, m.tau_est, m.motorstate = MOTOR_ENABLE, qi, dqi, ti, int(errors[i])
    msg.crc = crc_of(msg)
    return msg


_OPEN: weakref.WeakSet = weakref.WeakSet()  # the Links of this process not yet closed


@atexit.register
def _close_all() -> None:
    """Close every open Link, then this process's Domains, before the interpreter's exit finalises them."""
    for link in list(_OPEN):
        link.close()
    for _, domain in _DOMAINS.values():
        domain.__del__()
    _DOMAINS.clear()


class Link:
    """A DDS participant on one interface and domain with the topics of one side: the runtime's (``robot`` False:
    reads LowState_, writes LowCmd_ and the route) or the robot's (the sim bridge: reads LowCmd_ and the route,
    writes LowState_). The newest message of each read topic is kept with the monotonic time it arrived."""

    def __init__(self, interface: str, domain_id: int, robot: bool = False):
        require_sdk()
        check_link(interface, domain_id)
        try:
            if domain_id not in _DOMAINS:  # Cyclone DDS allows one Domain object per id and process
                _DOMAINS[domain_id] = (interface, Domain(domain_id, _CONFIG.format(iface=interface)))
            if _DOMAINS[domain_id][0] != interface:
                raise RobotError(f"domain {domain_id} runs on interface '{_DOMAINS[domain_id][0]}' in this process; "
                                 f"accepted: that interface, or another domain id for '{interface}'")
            self.domain = _DOMAINS[domain_id][1]
            self.participant = DomainParticipant(domain_id)
            state = Topic(self.participant, LOWSTATE_TOPIC, LowState_)
            cmd = Topic(self.participant, LOWCMD_TOPIC, LowCmd_)
            route = Topic(self.participant, ROUTE_TOPIC, String_)
        except DDSException as exc:
            raise RobotError(f"DDS cannot start on interface '{interface}', domain {domain_id} ({exc.msg}); "
                             "accepted: an interface that is up") from None
        self._lock = threading.Lock()
        self._latest: dict[str, tuple[object, float]] = {}
        self._readers = []
        _OPEN.add(self)
        if robot:
            self._state_writer = DataWriter(self.participant, state)
            self._readers += [self._reader(cmd, LOWCMD_TOPIC), self._reader(route, ROUTE_TOPIC)]
        else:
            self._cmd_writer = DataWriter(self.participant, cmd)
            self._route_writer = DataWriter(self.participant, route)
            self._readers.append(self._reader(state, LOWSTATE_TOPIC))

    def close(self) -> None:
        """Delete this side's participant (its topics, readers and writers with it) now. Cyclone's listener threads
        call back into Python: a participant left for the interpreter's exit to delete can wait there for a
        listener that can no longer run, and the process never ends. Idempotent; every open Link is closed at exit."""
        participant = getattr(self, "participant", None)
        if participant is None:
            return
        for reader in self._readers:
            reader.set_listener(None)
        self._readers = []
        for writer in ("_state_writer", "_cmd_writer", "_route_writer"):
            self.__dict__.pop(writer, None)
        self.participant = None
        participant.__del__()  # cyclonedds' own deletion (dds_delete), which its finaliser would run at exit
        _OPEN.discard(self)

    def _reader(self, topic, name: str):
        def on_data(reader) -> None:
            for sample in reader.take(N=16):
                if not isinstance(sample, InvalidSample):  # a writer that went away leaves one
                    with self._lock:
                        self._latest[name] = (sample, time.monotonic())

        return DataReader(self.participant, topic, listener=Listener(on_data_available=on_data))

    def latest(self, topic: str) -> tuple[object | None, float]:
        """The newest message of ``topic`` and when it arrived (monotonic s); (None, -inf) before the first."""
        with self._lock:
            return self._latest.get(topic, (None, -math.inf))

    def send_command(self, msg) -> None:
        self._cmd_writer.write(msg)

    def send_route(self, route: str) -> None:
        self._route_writer.write(String_(data=route))

    def send_state(self, msg) -> None:
        self._state_writer.write(msg)
