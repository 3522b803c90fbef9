"""Hand-derived rigid-body dynamics for a tree of hinge joints, in plain JAX: the arm's optional physics.

MJX's `mjx.step` is MuJoCo's general pipeline: for the arm's 4 hinges it still runs the general kinematics,
composite inertias, a library Cholesky factorisation and two triangular solves (twice per step: once for the
smooth acceleration, once for Euler's implicit damping), the general RNE and many empty stages. On a GPU each is a
kernel launch in the decision's sequential chain; on the CPU they are ~290 kernels to compile and run.
`HingeChain` computes the same step for a model MuJoCo's Euler integrator treats without constraints:

- kinematics as `mj_kinematics` (a body's frame from its parent's, then each joint's rotation about its anchor,
  in the body's joint order): body positions and orientations, joint axes and anchors, centres of mass;
- the mass matrix from the bodies' Jacobians, M = sum_b m_b Jv_b' Jv_b + Jw_b' I_b Jw_b (+ armature), which is
  what MuJoCo's composite-rigid-body pass computes;
- the bias force by Newton-Euler projection, c = sum_b Jv_b' m_b (dJv_b qd - g) + Jw_b' (I_b dJw_b qd +
  w_b x I_b w_b), with dJ qd from each joint's axis turning, and its anchor moving, with the joints before it;
- `xfrc_applied` as Jacobian-transposed forces and torques at the centres of mass, joint damping, and MuJoCo's
  Euler step with implicit damping: qacc = (M + h D)^-1 (f - D qd - c), qd += h qacc, q += h qd.

Everything is written as scalar arithmetic on the model's constants: each vector component is its own array
(under `vmap`, one value per env), zeros and ones of the model are folded away while the program is traced, and
there is no matrix product or solver call, so XLA fuses a physics step into a few elementwise loops; the 4 x 4
solve is an unrolled Cholesky factorisation.

It is the same physics as MJX's to float rounding, not bitwise (tests/test_hinge_chain.py checks the kinematics,
M and the smooth force against MuJoCo's own at random states, and each decision of a 1000-decision trajectory
against MJX). Models it does not cover (actuators, contacts or constraints enabled, springs, non-hinge joints,
tendons, fluid forces, another integrator) are refused at construction, naming the reason.
"""

from __future__ import annotations

from typing import Callable, Optional

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

DYNAMICS = ("mjx", "analytic")
"""An arm config's `dynamics`: 'mjx' (MJX's `mjx.step`, the default) or 'analytic' (`HingeChain`)."""


def check_dynamics(value) -> None:
    if value not in DYNAMICS:
        raise ValueError(f"dynamics must be one of {', '.join(DYNAMICS)}, got {value!r}")


def unsupported(m: mujoco.MjModel) -> list:
    """Why `HingeChain` cannot simulate `m` (empty: it can)."""
    why = []
    if np.any(m.jnt_type != mujoco.mjtJoint.mjJNT_HINGE):
        why.append("a joint that is not a hinge")
    if m.nu:
        why.append(f"{m.nu} actuators")
    if not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT:
        why.append("constraints enabled (contacts, limits or equalities; <flag constraint='disable'/> turns them off)")
    if m.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        why.append(f"integrator {mujoco.mjtIntegrator(m.opt.integrator).name} (only Euler)")
    if np.any(m.jnt_stiffness != 0):
        why.append("joint stiffness")
    if m.ntendon or m.neq:
        why.append("tendons or equality constraints")
    if m.opt.density or m.opt.viscosity or np.any(m.opt.wind):
        why.append("fluid forces (density, viscosity or wind)")
    if np.any(m.body_gravcomp != 0) or np.any(m.body_mocapid >= 0):
        why.append("gravity compensation or mocap bodies")
    return why


# ---------------------------------------------------------------------- scalar algebra with constant folding
# A "scalar" is a Python float (a model constant, folded while tracing) or a JAX array; vectors are tuples of 3,
# quaternions tuples of 4 (w, x, y, z).
def _const(a) -> bool:
    return isinstance(a, float)


def _mul(a, b):
    if _const(a) and _const(b):
        return a * b
    if _const(b):
        a, b = b, a
    if _const(a):
        return 0.0 if a == 0.0 else b if a == 1.0 else -b if a == -1.0 else a * b
    return a * b


def _add(a, b):
    if _const(a) and _const(b):
        return a + b
    if _const(a) and a == 0.0:
        return b
    if _const(b) and b == 0.0:
        return a
    return a + b


def _sub(a, b):
    if _const(a) and _const(b):
        return a - b
    if _const(b) and b == 0.0:
        return a
    if _const(a) and a == 0.0:
        return -b
    return a - b


def _mat_t(q):
    """The rows of the transposed rotation matrix of unit quaternion q: _mv(_mat_t(q), v) rotates v by q^-1."""
    w, x, y, z = q
    xx, yy, zz = _mul(x, x), _mul(y, y), _mul(z, z)
    xy, xz, yz, wx, wy, wz = _mul(x, y), _mul(x, z), _mul(y, z), _mul(w, x), _mul(w, y), _mul(w, z)
    return ((_sub(1.0, _mul(2.0, _add(yy, zz))), _mul(2.0, _add(xy, wz)), _mul(2.0, _sub(xz, wy))),
            (_mul(2.0, _sub(xy, wz)), _sub(1.0, _mul(2.0, _add(xx, zz))), _mul(2.0, _add(yz, wx))),
            (_mul(2.0, _add(xz, wy)), _mul(2.0, _sub(yz, wx)), _sub(1.0, _mul(2.0, _add(xx, yy)))))


def _mat(q):
    """The rows of the rotation matrix of unit quaternion q."""
    return tuple(zip(*_mat_t(q)))


def _mv(rows, v):
    return tuple(_dot(r, v) for r in rows)


def _sum(xs):
    out = 0.0
    for x in xs:
        out = _add(out, x)
    return out


def _dot(u, v):
    return _sum(_mul(a, b) for a, b in zip(u, v))


def _vadd(u, v):
    return tuple(_add(a, b) for a, b in zip(u, v))


def _vsub(u, v):
    return tuple(_sub(a, b) for a, b in zip(u, v))


def _sum_vec(vs):
    out = (0.0, 0.0, 0.0)
    for v in vs:
        out = _vadd(out, v)
    return out


def _vscale(s, u):
    return tuple(_mul(s, a) for a in u)


def _cross(u, v):
    return (_sub(_mul(u[1], v[2]), _mul(u[2], v[1])),
            _sub(_mul(u[2], v[0]), _mul(u[0], v[2])),
            _sub(_mul(u[0], v[1]), _mul(u[1], v[0])))


def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (_sub(_sub(_sub(_mul(w1, w2), _mul(x1, x2)), _mul(y1, y2)), _mul(z1, z2)),
            _sub(_add(_add(_mul(w1, x2), _mul(x1, w2)), _mul(y1, z2)), _mul(z1, y2)),
            _add(_add(_sub(_mul(w1, y2), _mul(x1, z2)), _mul(y1, w2)), _mul(z1, x2)),
            _add(_sub(_add(_mul(w1, z2), _mul(x1, y2)), _mul(y1, x2)), _mul(z1, w2)))


def _rotate(q, v):
    """v rotated by the unit quaternion q: v + w t + u x t with t = 2 u x v, u = q's vector part."""
    u = q[1:]
    t = _vscale(2.0, _cross(u, v))
    return _vadd(_vadd(v, _vscale(q[0], t)), _cross(u, t))


def _floats(x) -> tuple:
    return tuple(float(v) for v in np.asarray(x, np.float64))


def _array(scalars, like) -> jax.Array:
    """Stack scalars (constants broadcast) into an array of `like`'s dtype."""
    return jnp.stack([jnp.zeros_like(like) + s if _const(s) else s for s in scalars], axis=-1)


def cholesky_solve(a, b) -> list:
    """x with a x = b for a small symmetric positive-definite `a` given as n lists of n scalars (b: n scalars):
    an unrolled Cholesky factorisation and two substitutions, elementwise operations only."""
    n = len(b)
    low = [[0.0] * n for _ in range(n)]
    for j in range(n):
        low[j][j] = jnp.sqrt(_sub(a[j][j], _sum(_mul(low[j][k], low[j][k]) for k in range(j))))
        for i in range(j + 1, n):
            low[i][j] = _sub(a[i][j], _sum(_mul(low[i][k], low[j][k]) for k in range(j))) / low[j][j]
    y = [0.0] * n
    for i in range(n):
        y[i] = _sub(b[i], _sum(_mul(low[i][k], y[k]) for k in range(i))) / low[i][i]
    x = [0.0] * n
    for i in reversed(range(n)):
        x[i] = _sub(y[i], _sum(_mul(low[k][i], x[k]) for k in range(i + 1, n))) / low[i][i]
    return x


class HingeChain:
    """The dynamics of `mj_model` (hinge joints only, no actuators or constraints; see the module docstring), as
    pure functions of (qpos, qvel, xfrc_applied) for one env (vmap for many)."""

    def __init__(self, mj_model: mujoco.MjModel):
        why = unsupported(mj_model)
        if why:
            raise ValueError("dynamics='analytic' covers hinge chains under Euler without constraints; this model "
                             f"has {'; '.join(why)}: use dynamics='mjx'")
        m = mj_model
        self.nbody, self.nv, self.njnt = m.nbody, m.nv, m.njnt
        self.parent = [int(p) for p in m.body_parentid]
        self.joints = [list(range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])) for b in range(m.nbody)]
        self.qadr = [int(a) for a in m.jnt_qposadr]
        self.dadr = [int(a) for a in m.jnt_dofadr]
        self.body_pos = [_floats(v) for v in m.body_pos]
        self.body_quat = [_floats(v) for v in m.body_quat]
        self.body_ipos = [_floats(v) for v in m.body_ipos]
        self.body_iquat = [_floats(v) for v in m.body_iquat]
        self.mass = _floats(m.body_mass)
        self.inertia = [_floats(v) for v in m.body_inertia]
        self.jnt_pos = [_floats(v) for v in m.jnt_pos]
        self.jnt_axis = [_floats(v) for v in m.jnt_axis]
        self.qpos0 = _floats(m.qpos0)
        self.armature = _floats(m.dof_armature)
        off = lambda bit: bool(m.opt.disableflags & bit)  # noqa: E731
        self.damping = _floats(m.dof_damping * (not off(mujoco.mjtDisableBit.mjDSBL_DAMPER)))
        self.gravity = _floats(m.opt.gravity * (not off(mujoco.mjtDisableBit.mjDSBL_GRAVITY)))
        self.implicit_damping = not off(mujoco.mjtDisableBit.mjDSBL_EULERDAMP) and any(self.damping)
        self.dt = float(m.opt.timestep)
        # The dofs that move body b: its own joints' and its ancestors'.
        self.body_dofs = []
        for b in range(m.nbody):
            dofs, a = [], b
            while a > 0:
                dofs += [self.dadr[j] for j in self.joints[a]]
                a = self.parent[a]
            self.body_dofs.append(sorted(dofs))
        self.dof_jnt = [int(j) for j in m.dof_jntid]
        self.dof_body = [int(b) for b in m.dof_bodyid]
        self.geoms = [(int(b), _floats(p), _floats(q)) for b, p, q in zip(m.geom_bodyid, m.geom_pos, m.geom_quat)]
        self.sites = [(int(b), _floats(p), _floats(q)) for b, p, q in zip(m.site_bodyid, m.site_pos, m.site_quat)]

    # ------------------------------------------------------------------ kinematics (scalars)
    def _frames(self, q) -> dict:
        """Per body 'pos', 'quat' and the inertial frame 'iquat', 'ipos'; per joint 'anchor', 'axis' (scalars)."""
        pos, quat = [(0.0, 0.0, 0.0)], [(1.0, 0.0, 0.0, 0.0)]
        anchor, axis = [None] * self.njnt, [None] * self.njnt
        for b in range(1, self.nbody):
            p = self.parent[b]
            x = _vadd(pos[p], _rotate(quat[p], self.body_pos[b]))
            r = _qmul(quat[p], self.body_quat[b])
            for j in self.joints[b]:
                anchor[j] = _vadd(_rotate(r, self.jnt_pos[j]), x)
                axis[j] = _rotate(r, self.jnt_axis[j])
                half = _mul(0.5, _sub(q[self.qadr[j]], self.qpos0[self.qadr[j]]))
                r = _qmul(r, (jnp.cos(half),) + _vscale(jnp.sin(half), self.jnt_axis[j]))
                x = _vsub(anchor[j], _rotate(r, self.jnt_pos[j]))
            if self.joints[b]:
                norm = jnp.sqrt(_dot(r, r))
                r = tuple(c / norm for c in r)
            pos.append(x)
            quat.append(r)
        ipos = [_vadd(pos[b], _rotate(quat[b], self.body_ipos[b])) for b in range(self.nbody)]
        iquat = [_qmul(quat[b], self.body_iquat[b]) for b in range(self.nbody)]
        return {"pos": pos, "quat": quat, "ipos": ipos, "iquat": iquat, "anchor": anchor, "axis": axis}

    def kinematics(self, qpos: jax.Array) -> dict:
        """`mj_kinematics`' outputs for this tree as arrays: 'xpos', 'xquat', 'xipos' [nbody, ...], 'xanchor',
        'xaxis' [njnt, 3] (for tests and callers that want arrays)."""
        q = [qpos[..., i] for i in range(qpos.shape[-1])]
        f = self._frames(q)
        like = q[0]
        return {"xpos": jnp.stack([_array(v, like) for v in f["pos"]], -2),
                "xquat": jnp.stack([_array(v, like) for v in f["quat"]], -2),
                "xipos": jnp.stack([_array(v, like) for v in f["ipos"]], -2),
                "xanchor": jnp.stack([_array(v, like) for v in f["anchor"]], -2),
                "xaxis": jnp.stack([_array(v, like) for v in f["axis"]], -2)}

    def fill_kinematics(self, data, qpos: jax.Array):
        """`mjx.kinematics(m, data.replace(qpos=qpos))` without MJX: `data` (an `mjx.Data` of this model) with
        qpos and every field that pass writes (body, inertial, joint, geom and site frames) computed here."""
        q = [qpos[i] for i in range(self.nv)]
        f = self._frames(q)
        like = q[0]

        def stack(vectors):
            return jnp.stack([_array(v, like) for v in vectors], axis=-2)

        def frames(items):
            pos = [_vadd(f["pos"][b], _rotate(f["quat"][b], p)) for b, p, _ in items]
            mats = [stack(_mat(_qmul(f["quat"][b], r))) for b, _, r in items]
            return stack(pos), (jnp.stack(mats, axis=-3) if mats else jnp.zeros((0, 3, 3), like.dtype))

        out = {"qpos": qpos, "xpos": stack(f["pos"]), "xquat": stack(f["quat"]),
               "xmat": jnp.stack([stack(_mat(r)) for r in f["quat"]], axis=-3),
               "xipos": stack(f["ipos"]), "ximat": jnp.stack([stack(_mat(r)) for r in f["iquat"]], axis=-3),
               "xanchor": stack(f["anchor"]), "xaxis": stack(f["axis"])}
        if self.geoms:
            out["geom_xpos"], out["geom_xmat"] = frames(self.geoms)
        if self.sites:
            out["site_xpos"], out["site_xmat"] = frames(self.sites)
        return data.replace(**out)

    def point(self, qpos: jax.Array, body: int, local) -> jax.Array:
        """World position [3] of a point given in `body`'s frame (e.g. a site's `site_pos`)."""
        q = [qpos[i] for i in range(qpos.shape[-1])]
        f = self._frames(q)
        return _array(_vadd(f["pos"][body], _rotate(f["quat"][body], _floats(local))), q[0])

    # ------------------------------------------------------------------ dynamics
    def _dynamics(self, q, qd, xfrc, f=None):
        """(M + armature as nv lists of nv scalars, the smooth force: applied - damping qd - bias, nv scalars).
        `f`: the frames of q if already computed."""
        f = self._frames(q) if f is None else f
        axis = {d: f["axis"][self.dof_jnt[d]] for d in range(self.nv)}
        anchor = {d: f["anchor"][self.dof_jnt[d]] for d in range(self.nv)}
        # Each joint's axis is fixed in the frame of the joints before it (its ancestors' and its body's earlier
        # ones): it turns at that frame's angular velocity, and its anchor moves with that frame.
        axis_dot, anchor_vel = {}, {}
        for d in range(self.nv):
            before = [i for i in self.body_dofs[self.dof_body[d]] if i < d]
            w = _sum_vec(_vscale(qd[i], axis[i]) for i in before)
            axis_dot[d] = _cross(w, axis[d])
            anchor_vel[d] = _sum_vec(_vscale(qd[i], _cross(axis[i], _vsub(anchor[d], anchor[i]))) for i in before)
        nv = self.nv
        mass = [[0.0] * nv for _ in range(nv)]
        force = [_mul(-self.damping[d], qd[d]) for d in range(nv)]
        for b in range(1, self.nbody):
            dofs = self.body_dofs[b]
            if not dofs:
                continue
            ipos, rinv = f["ipos"][b], _mat_t(f["iquat"][b])  # world -> the body's principal inertia frame
            jv = {d: _cross(axis[d], _vsub(ipos, anchor[d])) for d in dofs}
            # Angular Jacobian columns in the body's principal inertia frame (I is diagonal there).
            u = {d: _mv(rinv, axis[d]) for d in dofs}
            inertia, mb = self.inertia[b], self.mass[b]
            for i in dofs:
                for k in dofs:
                    if k < i:
                        continue
                    mik = _add(_mul(mb, _dot(jv[i], jv[k])),
                               _sum(_mul(inertia[a], _mul(u[i][a], u[k][a])) for a in range(3)))
                    mass[i][k] = _add(mass[i][k], mik)
            # The body's velocities and their bias accelerations dJ qd.
            w = _sum_vec(_vscale(qd[d], axis[d]) for d in dofs)
            v = _sum_vec(_vscale(qd[d], jv[d]) for d in dofs)
            dw = _sum_vec(_vscale(qd[d], axis_dot[d]) for d in dofs)
            dv = _sum_vec(_vscale(qd[d], _vadd(_cross(axis_dot[d], _vsub(ipos, anchor[d])),
                                               _cross(axis[d], _vsub(v, anchor_vel[d])))) for d in dofs)
            # Newton-Euler residual of the body at zero qacc, minus the applied force and torque.
            lin = _vsub(_vscale(mb, _vsub(dv, self.gravity)), tuple(xfrc[b, a] for a in range(3)))
            wl, dwl = _mv(rinv, w), _mv(rinv, dw)
            iw = tuple(_mul(inertia[a], wl[a]) for a in range(3))
            ang_local = _vadd(tuple(_mul(inertia[a], dwl[a]) for a in range(3)), _cross(wl, iw))
            tau = tuple(xfrc[b, 3 + a] for a in range(3))
            for d in dofs:
                force[d] = _sub(force[d], _sub(_add(_dot(jv[d], lin), _dot(u[d], ang_local)), _dot(axis[d], tau)))
        for i in range(nv):
            mass[i][i] = _add(mass[i][i], self.armature[i])
            for k in range(i):
                mass[i][k] = mass[k][i]
        return mass, force

    def forces(self, qpos, qvel, xfrc_applied):
        """(M [nv, nv], the smooth force [nv]) at (qpos, qvel): MuJoCo's M and qfrc_smooth."""
        q = [qpos[i] for i in range(self.nv)]
        qd = [qvel[i] for i in range(self.nv)]
        mass, force = self._dynamics(q, qd, xfrc_applied)
        return jnp.stack([_array(row, q[0]) for row in mass]), _array(force, q[0])

    def _step(self, qpos, qvel, xfrc_applied, body=None, local=None):
        """One Euler step; also the world position of `local` on `body` at the step's start (None without)."""
        q = [qpos[i] for i in range(self.nv)]
        qd = [qvel[i] for i in range(self.nv)]
        f = self._frames(q)
        mass, force = self._dynamics(q, qd, xfrc_applied, f)
        if self.implicit_damping:
            for i in range(self.nv):
                mass[i][i] = _add(mass[i][i], self.dt * self.damping[i])
        qacc = cholesky_solve(mass, force)
        qd = [_add(qd[i], _mul(self.dt, qacc[i])) for i in range(self.nv)]
        q = [_add(q[i], _mul(self.dt, qd[i])) for i in range(self.nv)]
        start = None if body is None else _array(_vadd(f["pos"][body], _rotate(f["quat"][body], local)), qpos[0])
        return _array(q, qpos[0]), _array(qd, qpos[0]), start

    def step(self, qpos, qvel, xfrc_applied):
        """One physics step as MuJoCo's Euler integrator (implicit in the joint damping unless disabled)."""
        return self._step(qpos, qvel, xfrc_applied)[:2]

    def simulate(self, qpos, qvel, xfrc_applied, steps: int,
                 after: Optional[Callable] = None, body: Optional[int] = None, local=None):
        """`steps` physics steps under one `lax.scan`, `xfrc_applied` held. `after(qvel) -> qvel` runs after each
        (e.g. a velocity cap). With `body` and `local`: that point's world position after each step [steps, 3].
        Returns (qpos, qvel, points or None)."""
        local = None if local is None else _floats(local)

        def one(carry, _):
            q, qd, start = self._step(*carry, xfrc_applied, body, local)
            return (q, qd if after is None else after(qd)), start

        (qpos, qvel), starts = jax.lax.scan(one, (qpos, qvel), None, length=steps)
        if body is None:
            return qpos, qvel, None
        # Each step's start is the previous one's end: the positions after steps 1..n-1, then the final one.
        return qpos, qvel, jnp.concatenate([starts[1:], self.point(qpos, body, local)[None]], axis=0)
