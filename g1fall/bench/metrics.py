"""The paper's three damage metrics, recorded at 200 Hz and reduced to upper means.

Per physics step the :class:`Recorder` copies a few MuJoCo arrays into preallocated buffers (no
per-contact Python loop); :meth:`Recorder.finish` turns them into per-step metric arrays in one
vectorised pass:

- contact force (N) per rigid body: ‖Σ of the contact forces on the body‖, decoded from ``efc_force`` for all
  steps at once (what ``mj_rnePostConstraint``'s ``cfrc_ext`` minus the push in ``xfrc_applied`` holds, to
  rounding, without running it every step); split into floor and self contact;
- motion energy (J) per rigid body: ½·m·‖v‖², v the linear velocity of the body's centre of mass
  (``cvel`` is given at the subtree centre of mass and is shifted to ``xipos``);
- actuation impulse (rad/s) per joint: the paper's
  𝕀(q − q_min ≥ 0.95 q_range)·max(q̇, 0) + 𝕀(q − q_min ≤ 0.05 q_range)·min(q̇, 0), as a magnitude.

Per rollout it also flags a fall (head, torso or pelvis on the floor, or the pelvis ending low) and an
inversion (torso_link's up axis below world z −0.5 at any step: the robot somersaulted), with their times.

The upper mean of one (config, object) is the mean of the top 5 % of its values over rollouts × time.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from g1fall.sim.robot import SOFT_LIMIT, World

METRICS = ("contact_force", "motion_energy", "actuation_impulse")
UPPER_FRACTION = 0.05
# a rollout is "inverted" (a somersault rather than a fall) when torso_link's up axis points below this
# world z at any recorded step, i.e. the torso is turned more than 120° from upright
INVERTED_UP_Z = -0.5
FALLEN_PELVIS_Z = 0.45  # m: a rollout that ends with the pelvis lower than this fell, whatever touched the floor


# ---------------------------------------------------------------------------- pure functions
def motion_energy(mass: np.ndarray, cvel: np.ndarray, xipos: np.ndarray, subtree_com: np.ndarray) -> np.ndarray:
    """½ m ‖v_com‖² per body. ``cvel`` (…, B, 6) = [ω, v at ``subtree_com``]; ``xipos`` (…, B, 3)."""
    r = xipos - subtree_com[..., None, :]
    w = cvel[..., :3]
    # ω × r written out: the same products as np.cross (bit for bit), at a third of its cost per call
    v = cvel[..., 3:] + np.stack((w[..., 1] * r[..., 2] - w[..., 2] * r[..., 1],
                                  w[..., 2] * r[..., 0] - w[..., 0] * r[..., 2],
                                  w[..., 0] * r[..., 1] - w[..., 1] * r[..., 0]), axis=-1)
    return 0.5 * mass * np.einsum("...i,...i->...", v, v)


class BodyEnergy:
    """:func:`motion_energy` of one MjData's bodies, bit for bit, into preallocated buffers: the training env's
    reward takes it every policy step, where ``np.stack`` and the temporaries cost half of the function.

    ``cvel``, ``xipos`` and ``subtree_com`` are views into MjData (bound once); calling returns the (B,) energies
    in a buffer that the next call overwrites.
    """

    def __init__(self, mass: np.ndarray, cvel: np.ndarray, xipos: np.ndarray, subtree_com: np.ndarray):
        self._half_mass = 0.5 * mass  # motion_energy's 0.5 * mass * (v·v), evaluated left to right
        self._w, self._v_com, self._xipos, self._com = cvel[:, :3], cvel[:, 3:], xipos, subtree_com
        n = mass.size
        self._r, self._v, self._a, self._b = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n), np.zeros(n)
        self.energy = np.zeros(n)

    def __call__(self) -> np.ndarray:
        r, v, a, b, w = self._r, self._v, self._a, self._b, self._w
        np.subtract(self._xipos, self._com, out=r)
        for i, (j, k) in enumerate(((1, 2), (2, 0), (0, 1))):  # (ω × r)_i = ω_j r_k − ω_k r_j
            np.multiply(w[:, j], r[:, k], out=a)
            np.multiply(w[:, k], r[:, j], out=b)
            np.subtract(a, b, out=v[:, i])
        np.add(self._v_com, v, out=v)
        np.einsum("...i,...i->...", v, v, out=self.energy)
        return np.multiply(self._half_mass, self.energy, out=self.energy)


def norm3(x: np.ndarray) -> np.ndarray:
    """‖x‖ over a last axis of 3: the same sums as ``np.linalg.norm(x, axis=-1)`` (bit for bit), at a fifth of its
    cost (``Recorder.finish`` takes three per rollout)."""
    return np.sqrt(x[..., 0] * x[..., 0] + x[..., 1] * x[..., 1] + x[..., 2] * x[..., 2])


def actuation_impulse(q: np.ndarray, qd: np.ndarray, joint_range: np.ndarray) -> np.ndarray:
    """The paper's actuation impulse per joint, as a magnitude (rad/s). ``q``, ``qd``: (…, J)."""
    lo, hi = joint_range[:, 0], joint_range[:, 1]
    frac = (q - lo) / (hi - lo)
    upper = np.where(frac >= SOFT_LIMIT, np.maximum(qd, 0.0), 0.0)
    lower = np.where(frac <= 1 - SOFT_LIMIT, np.minimum(qd, 0.0), 0.0)
    return np.abs(upper + lower)


def upper_mean(values: np.ndarray, fraction: float = UPPER_FRACTION) -> np.ndarray:
    """Mean of the top ``fraction`` of the values of each object.

    ``values``: (N, T, O) or (S, O) — all leading axes are pooled (rollouts × time); returns (O,).
    The count is ceil(fraction · samples), at least 1.
    """
    flat = values.reshape(-1, values.shape[-1])
    k = max(1, math.ceil(fraction * flat.shape[0]))
    top = np.partition(flat, flat.shape[0] - k, axis=0)[flat.shape[0] - k :]
    return top.mean(axis=0)


def contact_forces(
    geom: np.ndarray, addr: np.ndarray, dim: np.ndarray, frame: np.ndarray, friction: np.ndarray,
    efc_force: np.ndarray, elliptic: bool,
) -> np.ndarray:
    """World-frame force that geom1 exerts on geom2 for many contacts at once, (n, 3).

    The vectorised twin of ``mj_contactForce``: ``addr`` indexes ``efc_force``; pyramidal cones are
    decoded as normal = Σ edges, tangent_i = (edge_2i − edge_2i+1)·μ_i.
    """
    local = np.zeros((addr.size, 3))
    # one pass per contact dimension (the G1's contacts all have condim 3); each normal is summed edge by edge in
    # mj_contactForce's order, which a cumulative sum over all rows would round differently
    groups = [(dim[0], slice(None))] if (dim == dim[0]).all() else [(k, dim == k) for k in np.unique(dim)]
    for k, rows in groups:
        a = addr[rows]
        if elliptic:
            local[rows, 0] = efc_force[a]
            if k >= 3:
                local[rows, 1] = efc_force[a + 1]
                local[rows, 2] = efc_force[a + 2]
            continue
        normal = efc_force[a]
        for edge in range(1, 1 if k == 1 else 2 * (k - 1)):
            normal += efc_force[a + edge]
        local[rows, 0] = normal
        if k >= 3:
            mu = friction[rows]
            local[rows, 1] = (efc_force[a] - efc_force[a + 1]) * mu[:, 0]
            local[rows, 2] = (efc_force[a + 2] - efc_force[a + 3]) * mu[:, 1]
    return np.einsum("nij,ni->nj", frame.reshape(-1, 3, 3), local)


def floor_forces_per_body(
    geom: np.ndarray, force: np.ndarray, floor_geom: int, bins: np.ndarray, n_bins: int,
) -> np.ndarray:
    """Sum the floor's force on each robot body into ``n_bins`` bins, (n_bins, 3).

    ``bins`` maps each contact to its bin given its robot body (e.g. step·n_bodies + body − 1).
    """
    floor_first = geom[:, 0] == floor_geom
    sign = np.where(floor_first, 1.0, -1.0)
    return sum_into_bins(bins, sign[:, None] * force, n_bins)


def sum_into_bins(bins: np.ndarray, force: np.ndarray, n_bins: int) -> np.ndarray:
    """(n_bins, 3): the rows of ``force`` (n, 3) summed by ``bins`` (n,), in row order."""
    out = np.zeros((n_bins, 3))
    for axis in range(3):
        out[:, axis] = np.bincount(bins, weights=force[:, axis], minlength=n_bins)
    return out


# ---------------------------------------------------------------------------- recorder
class Recorder:
    """Buffers per-step MuJoCo arrays for ``n_steps`` steps; call :meth:`record` after each step.

    Contacts are only copied per step (a few µs), into preallocated buffers that grow when a step brings more
    than they hold, and decoded for all steps at once in :meth:`finish` (no per-step arrays to concatenate).
    """

    CONTACTS_PER_STEP = 16  # initial capacity of the contact buffers per step (a fallen G1 has ~8-20 contacts)
    EFC_PER_STEP = 96  # and of the constraint-force buffer (a pyramidal contact of dim 3 has 4 rows)

    def __init__(self, world: World, n_steps: int):
        self.world = world
        nb = world.model.nbody - 1
        self.n_bodies = nb
        self.n_steps = n_steps
        self.t = 0
        self.cvel = np.zeros((n_steps, nb, 6))
        self.xipos = np.zeros((n_steps, nb, 3))
        self.com = np.zeros((n_steps, 3))
        self.q = np.zeros((n_steps, world.q.size))
        self.qd = np.zeros((n_steps, world.q.size))
        self.torso_up = np.zeros(n_steps)  # z of torso_link's up axis in the world (xmat[2, 2])
        # every recorded contact in step order (geom, efc_address, dim, frame, friction), each step's count and
        # its first row in the concatenated efc_force of all steps
        cap = self.CONTACTS_PER_STEP * n_steps
        self._geom, self._addr = np.empty((cap, 2), np.int32), np.empty(cap, np.int32)
        self._dim, self._frame, self._friction = np.empty(cap, np.int32), np.empty((cap, 9)), np.empty((cap, 2))
        self._efc = np.empty(self.EFC_PER_STEP * n_steps)
        self._ncon = np.zeros(n_steps, np.int64)
        self._efc_start = np.zeros(n_steps, np.int64)
        self._n_contacts = 0
        self._efc_offset = 0
        # views into MjData, bound once (its buffers never move): record() runs at 200 Hz
        d = world.data
        self._cvel, self._xipos, self._com = d.cvel[1:], d.xipos[1:], d.subtree_com[1]

    def record(self) -> None:
        # each MjData attribute read costs ~1 µs at 200 Hz: the counts come from the arrays' shapes
        w, d, t = self.world, self.world.data, self.t
        con = d.contact
        geom = con.geom
        n = geom.shape[0]
        if n:
            efc = d.efc_force
            k, e, ne = self._n_contacts, self._efc_offset, efc.shape[0]
            if k + n > self._addr.size or e + ne > self._efc.size:
                self._grow(k + n, e + ne)
            self._geom[k : k + n] = geom
            self._addr[k : k + n] = con.efc_address
            self._dim[k : k + n] = con.dim
            self._frame[k : k + n] = con.frame
            self._friction[k : k + n] = con.friction[:, :2]
            self._efc[e : e + ne] = efc
            self._ncon[t], self._efc_start[t] = n, e
            self._n_contacts, self._efc_offset = k + n, e + ne
        self.cvel[t] = self._cvel
        self.xipos[t] = self._xipos
        self.com[t] = self._com
        self.q[t] = w.q
        self.qd[t] = w.qd
        self.torso_up[t] = w.torso_xmat[2, 2]
        self.t += 1

    def _grow(self, contacts: int, efc: int) -> None:
        """Double the contact buffers until they hold ``contacts`` contacts and ``efc`` constraint rows."""
        def grown(a: np.ndarray, size: int) -> np.ndarray:
            new = np.empty((max(size, 2 * a.shape[0]),) + a.shape[1:], a.dtype)
            new[: a.shape[0]] = a
            return new

        if contacts > self._addr.size:
            self._geom, self._addr, self._dim, self._frame, self._friction = (
                grown(a, contacts) for a in (self._geom, self._addr, self._dim, self._frame, self._friction))
        if efc > self._efc.size:
            self._efc = grown(self._efc, efc)

    def body_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """(all contacts, floor contacts): the contact force on each body at each recorded step, (T, bodies, 3) each.

        A contact's force is geom1's on geom2: geom2's body gets +f, geom1's −f (the world body is dropped), as
        ``mj_rnePostConstraint`` sums them into ``cfrc_ext``; a push (``xfrc_applied``) is no contact.
        """
        w, T, nb, n = self.world, self.t, self.n_bodies, self._n_contacts
        if not n:
            return np.zeros((T, nb, 3)), np.zeros((T, nb, 3))
        steps = np.repeat(np.arange(T), self._ncon[:T])
        offset = np.repeat(self._efc_start[:T], self._ncon[:T])
        geom, addr, dim, frame, friction = (a[:n] for a in (self._geom, self._addr, self._dim, self._frame, self._friction))
        active = addr >= 0  # an excluded contact has efc_address −1: no force
        addr = addr + offset
        if not active.all():
            geom, addr, dim, frame, friction, steps = (x[active] for x in (geom, addr, dim, frame, friction, steps))
        elliptic = w.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        force = contact_forces(geom, addr, dim, frame, friction, self._efc[: self._efc_offset], elliptic)
        on_floor = (geom[:, 0] == w.floor_geom) | (geom[:, 1] == w.floor_geom)
        g, f, st = geom[on_floor], force[on_floor], steps[on_floor]
        robot = np.where(g[:, 0] == w.floor_geom, g[:, 1], g[:, 0])
        floor = floor_forces_per_body(g, f, w.floor_geom, st * nb + w.model.geom_bodyid[robot] - 1, T * nb)
        # the other contacts (the robot on itself) are few: sum them apart and add
        body, f, st = w.model.geom_bodyid[geom[~on_floor]], force[~on_floor], steps[~on_floor]
        on2, on1 = body[:, 1] > 0, body[:, 0] > 0
        bins = np.concatenate((st[on2] * nb + body[on2, 1] - 1, st[on1] * nb + body[on1, 0] - 1))
        other = sum_into_bins(bins, np.concatenate((f[on2], -f[on1])), T * nb)
        return (floor + other).reshape(T, nb, 3), floor.reshape(T, nb, 3)

    def finish(self) -> dict[str, np.ndarray]:
        """Per-step metric arrays of the recorded steps (T, objects) and the fall read-outs."""
        w, T = self.world, self.t
        cf, floor = self.body_forces()
        crit = w.critical_ids
        floor_mag = norm3(floor)
        touched = (floor_mag[:, crit] > 1.0).any(axis=1)
        first = int(np.argmax(touched)) if touched.any() else -1
        hands = (floor_mag[:, w.wrist_ids - 1] > 1.0).any(axis=1)  # bracing: a wrist/hand link on the floor
        first_hand = int(np.argmax(hands)) if hands.any() else -1
        pelvis_z = self.xipos[:T, w.pelvis_id - 1, 2]
        upside_down = self.torso_up[:T] < INVERTED_UP_Z
        first_inverted = int(np.argmax(upside_down)) if upside_down.any() else -1
        return {
            "contact_force": norm3(cf),
            "contact_force_floor": floor_mag,
            "contact_force_self": norm3(cf - floor),
            "motion_energy": motion_energy(w.body_mass, self.cvel[:T], self.xipos[:T], self.com[:T]),
            "actuation_impulse": actuation_impulse(self.q[:T], self.qd[:T], w.joint_range),
            "fell": np.array(bool(touched.any() or pelvis_z[-1] < FALLEN_PELVIS_Z)),
            "critical_touch_time": np.array(first * w.dt if first >= 0 else np.nan),
            "hand_touch_time": np.array(first_hand * w.dt if first_hand >= 0 else np.nan),
            "inverted": np.array(bool(upside_down.any())),
            "inverted_time": np.array(first_inverted * w.dt if first_inverted >= 0 else np.nan),
        }
