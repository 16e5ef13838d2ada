"""Robot model files in and out: MJCF and URDF to :class:`~rssm_jax.robot.RobotModel`.

Import (:func:`from_mjcf`, :func:`from_urdf`, :func:`load_robot`) runs in three steps:

1. read: MuJoCo's own compiler parses the file (URDF too, with its visual and collision
   geometry dropped, so meshes need not be on disk) into an ``MjModel``;
2. select and validate: the arm is a chain of hinge joints, chosen by name (``joints``)
   or as every hinge on the path from the root to ``tool_site``; whatever RNEA cannot
   represent on that chain is refused with a message naming the joint or body;
3. build: joint frames at the model's rest pose (``qpos0``: q = 0), every body that
   moves with a link (joints outside the chain frozen at ``qpos0``, e.g. a gripper)
   welded into that link's inertia, limits and friction per joint.

What is read, per chain joint:

* torque limit: the joint's ``actuatorfrcrange``, or the sum over the actuators driving
  it of ``|gear| · max|forcerange|`` (a direct-torque ``motor``, whose force is its
  control, may give ``|gear · gain| · max|ctrlrange|`` instead); a servo's ``ctrlrange``
  is a position or velocity, never a torque. A joint with none is an error unless
  ``tau_max`` is given.
* velocity limit: MJCF has none, so ``qd_max`` must be given, except for a URDF
  ``<limit velocity>`` or a model written by :func:`to_mjcf` (the ``rssm_qd_max`` numeric).
* ``armature`` (rotor inertia, τ += armature q̈), ``damping`` as viscous friction
  ``fv`` and ``frictionloss`` as Coulomb friction ``fc``.

The base frame is the frame of the body the chain is mounted on (the first chain joint's
parent), fixed where the model places it at ``qpos0``; gravity, the zones' ``base`` point
and the human's line are in it. Bodies above the chain (a floating base's free joint
included) do not move and do not enter the dynamics. The payload body, the flange and
the tool must move with the chain's last link.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import jax
import numpy as np

from rssm_jax.robot import RobotModel, build_model, inertial_pi, pi_to_inertial

__all__ = ["from_mjcf", "from_urdf", "load_robot", "to_mjcf"]


# --------------------------------------------------------------------------------------
# Export
# --------------------------------------------------------------------------------------


def _quat_from_mat(R):
    """(w, x, y, z) of a rotation matrix (numpy)."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, dtype=float).reshape(9))
    return q


def _fmt(v):
    return " ".join(repr(float(x)) for x in np.ravel(v))


def _inertia_attr(I):
    # MuJoCo rejects a zero fullinertia but takes a zero diaginertia (a massless body).
    if not np.any(I):
        return {"diaginertia": "0 0 0"}
    return {"fullinertia": _fmt([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}


def to_mjcf(robot: RobotModel, timestep: float = 0.001, link_radius: float | None = None) -> str:
    """An MJCF model of ``robot`` that MuJoCo compiles, for the MJX plant and the oracles.

    Bodies ``link1..linkN`` nest along the chain with hinge joints ``joint1..`` about their
    local z carrying the robot's ``armature``, ``damping`` (= fv) and ``frictionloss``
    (= fc); one torque motor per joint limited to ±tau_max; a body ``payload`` on the
    flange; sites ``flange`` and ``tool``. The velocity limits travel in the custom
    numeric ``rssm_qd_max``, so ``from_mjcf(to_mjcf(r))`` gives back ``r``. Contacts are
    disabled. ``link_radius`` (m) adds a massless, contact-free capsule per link from its
    joint origin to the next one (the last to the tool point), for rendering.
    """
    r = jax.tree.map(np.asarray, robot)
    n = r.mass.shape[0]
    armature = np.zeros(n) if r.armature is None else r.armature
    root = ET.Element("mujoco", model=robot.name)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    opt = ET.SubElement(root, "option", timestep=repr(float(timestep)), gravity=_fmt(r.gravity))
    ET.SubElement(opt, "flag", contact="disable")
    custom = ET.SubElement(root, "custom")
    ET.SubElement(custom, "numeric", name="rssm_qd_max", data=_fmt(r.qd_max))
    world = ET.SubElement(root, "worldbody")
    parent = world
    for i in range(n):
        body = ET.SubElement(
            parent,
            "body",
            name=f"link{i + 1}",
            pos=_fmt(r.pos[i]),
            quat=_fmt(_quat_from_mat(r.rot[i])),
        )
        ET.SubElement(
            body,
            "joint",
            name=f"joint{i + 1}",
            type="hinge",
            axis="0 0 1",
            range=_fmt([r.q_lo[i], r.q_hi[i]]),
            armature=repr(float(armature[i])),
            damping=repr(float(r.fv[i])),
            frictionloss=repr(float(r.fc[i])),
        )
        ET.SubElement(
            body,
            "inertial",
            pos=_fmt(r.com[i]),
            mass=repr(float(r.mass[i])),
            **_inertia_attr(r.inertia[i]),
        )
        if link_radius is not None:
            end = r.pos[i + 1] if i + 1 < n else r.flange_pos + r.flange_rot @ r.tool_pos
            shape = (
                dict(type="capsule", fromto=_fmt([0.0, 0.0, 0.0, *end]))
                if np.linalg.norm(end) > 1e-9
                else dict(type="sphere")
            )
            ET.SubElement(body, "geom", **shape, size=repr(float(link_radius)), contype="0",
                          conaffinity="0", rgba="0.85 0.85 0.9 1")
        parent = body
    flange = ET.SubElement(
        parent,
        "body",
        name="flange",
        pos=_fmt(r.flange_pos),
        quat=_fmt(_quat_from_mat(r.flange_rot)),
    )
    ET.SubElement(flange, "site", name="flange", pos="0 0 0", size="0.005")
    ET.SubElement(flange, "site", name="tool", pos=_fmt(r.tool_pos), size="0.005")
    payload = ET.SubElement(flange, "body", name="payload", pos="0 0 0")
    ET.SubElement(
        payload,
        "inertial",
        pos=_fmt(r.payload_com),
        mass=repr(float(r.payload_mass)),
        **_inertia_attr(r.payload_inertia),
    )
    act = ET.SubElement(root, "actuator")
    for i in range(n):
        lim = float(r.tau_max[i])
        ET.SubElement(
            act,
            "motor",
            name=f"motor{i + 1}",
            joint=f"joint{i + 1}",
            gear="1",
            ctrlrange=_fmt([-lim, lim]),
            forcerange=_fmt([-lim, lim]),
        )
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


# --------------------------------------------------------------------------------------
# 1. Read
# --------------------------------------------------------------------------------------


def _is_path(x) -> bool:
    return isinstance(x, os.PathLike) or (isinstance(x, str) and not x.lstrip().startswith("<"))


def _read_mjcf(xml_or_path):
    """An ``MjModel`` from an MJCF file path or string (MuJoCo's errors as ValueError)."""
    import mujoco

    try:
        if _is_path(xml_or_path):
            path = os.fspath(xml_or_path)
            if not os.path.isfile(path):
                raise FileNotFoundError(f"from_mjcf: no such file: {path}")
            return mujoco.MjModel.from_xml_path(path)
        return mujoco.MjModel.from_xml_string(xml_or_path)
    except ValueError as e:
        raise ValueError(f"from_mjcf: MuJoCo could not compile the model: {e}") from None


def _read_urdf(xml_or_path):
    """An ``MjModel`` of a URDF (geometry dropped, fixed links kept as bodies, so a tool
    frame such as ``tool0`` stays addressable) and its joints' ``<limit velocity>``."""
    import mujoco

    if _is_path(xml_or_path):
        path = os.fspath(xml_or_path)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"from_urdf: no such file: {path}")
        tree = ET.parse(path).getroot()
    else:
        tree = ET.fromstring(xml_or_path)
    if tree.tag != "robot":
        raise ValueError(f"from_urdf: the root element is <{tree.tag}>, not <robot>")
    for link in tree.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    velocity = {}
    for joint in tree.iter("joint"):
        lim = joint.find("limit")
        if lim is not None and lim.get("velocity") is not None:
            velocity[joint.get("name")] = float(lim.get("velocity"))
    ext = tree.find("mujoco")
    if ext is None:
        ext = ET.SubElement(tree, "mujoco")
    compiler = ext.find("compiler")
    if compiler is None:
        compiler = ET.SubElement(ext, "compiler")
    compiler.set("fusestatic", "false")
    compiler.set("discardvisual", "true")
    try:
        m = mujoco.MjModel.from_xml_string(ET.tostring(tree, encoding="unicode"))
    except ValueError as e:
        raise ValueError(f"from_urdf: MuJoCo could not compile the URDF: {e}") from None
    return m, velocity


# --------------------------------------------------------------------------------------
# 2. Select and validate the chain
# --------------------------------------------------------------------------------------


def _name(m, kind: str, i: int) -> str:
    import mujoco

    obj = getattr(mujoco.mjtObj, f"mjOBJ_{kind}")
    return mujoco.mj_id2name(m, obj, int(i)) or f"#{int(i)}"


def _id(m, kind: str, name: str) -> int:
    import mujoco

    return mujoco.mj_name2id(m, getattr(mujoco.mjtObj, f"mjOBJ_{kind}"), name)


_JOINT_TYPES = {0: "free", 1: "ball", 2: "slide", 3: "hinge"}


def _ancestors(m, body: int) -> list[int]:
    """Bodies from the world's child down to ``body`` (inclusive), root first."""
    path = []
    while body > 0:
        path.append(body)
        body = int(m.body_parentid[body])
    return path[::-1]


def _frame_body(m, name: str, who: str) -> int:
    """The body carrying the site ``name`` (or the body ``name``)."""
    sid = _id(m, "SITE", name)
    if sid >= 0:
        return int(m.site_bodyid[sid])
    bid = _id(m, "BODY", name)
    if bid >= 0:
        return bid
    raise ValueError(f"{who}: no site or body named {name!r}")


def _frame(m, d, name: str):
    """World rotation (3, 3) and origin (3,) of the site ``name``, else of the body."""
    sid = _id(m, "SITE", name)
    if sid >= 0:
        return d.site_xmat[sid].reshape(3, 3), d.site_xpos[sid].copy()
    bid = _id(m, "BODY", name)
    return d.xmat[bid].reshape(3, 3), d.xpos[bid].copy()


def _chain(m, joints, tool_site, who: str) -> list[int]:
    """The chain's joint ids, base to tip: ``joints`` by name, else every hinge on the
    path to ``tool_site``, else every joint of the model (which must then all qualify)."""
    if joints:
        ids = []
        for name in joints:
            j = _id(m, "JOINT", name)
            if j < 0:
                known = [_name(m, "JOINT", k) for k in range(m.njnt)]
                raise ValueError(f"{who}: no joint named {name!r}; the model's joints: {known}")
            ids.append(j)
    elif tool_site:
        path = _ancestors(m, _frame_body(m, tool_site, who))
        ids = [
            j
            for b in path
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])
            if not (b == path[0] and m.jnt_type[j] == 0)  # a floating base stays put
        ]
    else:
        ids = list(range(m.njnt))
    if not ids:
        raise ValueError(f"{who}: the chain has no joints")
    for j in ids:
        t = int(m.jnt_type[j])
        if t != 3:
            raise ValueError(
                f"{who}: joint {_name(m, 'JOINT', j)!r} is a {_JOINT_TYPES[t]} joint; the "
                "chain takes hinge joints only: choose the arm's joints with `joints` or "
                "`tool_site`"
            )
    bodies = [int(m.jnt_bodyid[j]) for j in ids]
    if len(set(bodies)) != len(bodies):
        b = next(b for b in bodies if bodies.count(b) > 1)
        raise ValueError(f"{who}: body {_name(m, 'BODY', b)!r} carries two chain joints")
    for k in range(1, len(ids)):
        path = _ancestors(m, bodies[k])
        if bodies[k - 1] not in path:
            raise ValueError(
                f"{who}: joint {_name(m, 'JOINT', ids[k])!r} does not follow "
                f"{_name(m, 'JOINT', ids[k - 1])!r} down the tree: the chain must be serial, "
                "base to tip"
            )
        between = path[path.index(bodies[k - 1]) + 1 : -1] + [bodies[k]]
        for b in between:
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                if j not in ids:
                    raise ValueError(
                        f"{who}: joint {_name(m, 'JOINT', j)!r} moves part of the chain but "
                        "is not in it"
                    )
    if tool_site:  # nothing between the last chain joint and the tool may move either
        path = _ancestors(m, _frame_body(m, tool_site, who))
        if bodies[-1] not in path:
            raise ValueError(f"{who}: {tool_site!r} is not below the chain's last joint")
        for b in path[path.index(bodies[-1]) :]:
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                if j not in ids:
                    raise ValueError(
                        f"{who}: joint {_name(m, 'JOINT', j)!r} moves {tool_site!r} but is "
                        "not in the chain"
                    )
    return ids


def _link_of_body(m, ids) -> np.ndarray:
    """(nbody,) the chain link each body moves with (-1: the fixed base or the world)."""
    link = np.full(m.nbody, -1)
    first = {int(m.jnt_bodyid[j]): k for k, j in enumerate(ids)}
    for b in range(1, m.nbody):  # parents come before children in MuJoCo's body order
        link[b] = first.get(b, link[m.body_parentid[b]])
    return link


def _validate(m, ids, link, who: str) -> None:
    """Refuses what RNEA on the chain cannot represent."""
    for j in ids:
        name = _name(m, "JOINT", j)
        if m.qpos0[m.jnt_qposadr[j]] != 0:
            raise ValueError(f"{who}: joint {name!r} has a non-zero reference (ref/qpos0)")
        if m.jnt_stiffness[j] != 0:
            raise ValueError(f"{who}: joint {name!r} has a spring (stiffness), not modelled")
    for b in np.flatnonzero(link >= 0):
        if m.body_gravcomp[b] != 0:
            raise ValueError(
                f"{who}: body {_name(m, 'BODY', b)!r} has gravity compensation (gravcomp)"
            )
    moving = set(np.flatnonzero(link >= 0).tolist())
    mj = _mj()
    for e in range(m.neq):
        objs = {int(m.eq_obj1id[e]), int(m.eq_obj2id[e])}
        if m.eq_type[e] == mj.mjtEq.mjEQ_JOINT:
            hit = bool(objs & set(ids))
        elif m.eq_type[e] == mj.mjtEq.mjEQ_TENDON:
            hit = False  # a tendon on the chain is refused below
        else:  # connect, weld: bodies or sites; inside one rigid link they change nothing
            if m.eq_objtype[e] == mj.mjtObj.mjOBJ_SITE:
                objs = {int(m.site_bodyid[s]) for s in objs if s >= 0}
            hit = bool(objs & moving) and len({int(link[b]) for b in objs}) > 1
        if hit:
            raise ValueError(
                f"{who}: equality constraint {_name(m, 'EQUALITY', e)!r} acts on the chain "
                "(closed loops and coupled joints are not modelled)"
            )
    for w in range(m.nwrap):
        if m.wrap_type[w] == _mj().mjtWrap.mjWRAP_JOINT and int(m.wrap_objid[w]) in ids:
            j = int(m.wrap_objid[w])
            raise ValueError(
                f"{who}: a tendon couples joint {_name(m, 'JOINT', j)!r} (not modelled)"
            )


def _mj():
    import mujoco

    return mujoco


def _reach(r) -> float:
    """The torque reachable in both directions of a range (lo, hi): min(|lo|, |hi|), as
    the stop-time problem bounds |τ| by one limit per joint."""
    return float(min(abs(r[0]), abs(r[1])))


def _torque_limits(m, ids, names, who: str) -> np.ndarray:
    """(n,) N m from ``actuatorfrcrange`` or the actuators' ``forcerange`` (module doc)."""
    mj = _mj()
    lim = np.full(len(ids), np.inf)
    for k, j in enumerate(ids):
        if m.jnt_actfrclimited[j]:
            lim[k] = _reach(m.jnt_actfrcrange[j])
        acts = [
            a
            for a in range(m.nu)
            if m.actuator_trntype[a] == mj.mjtTrn.mjTRN_JOINT and m.actuator_trnid[a, 0] == j
        ]
        bounds = []
        for a in acts:
            gear = abs(m.actuator_gear[a, 0])
            direct = (
                m.actuator_gaintype[a] == mj.mjtGain.mjGAIN_FIXED
                and m.actuator_biastype[a] == mj.mjtBias.mjBIAS_NONE
                and m.actuator_dyntype[a] == mj.mjtDyn.mjDYN_NONE
            )
            b = np.inf
            if m.actuator_forcelimited[a]:
                b = gear * _reach(m.actuator_forcerange[a])
            if direct and m.actuator_ctrllimited[a]:
                gain = abs(m.actuator_gainprm[a, 0])
                b = min(b, gear * gain * _reach(m.actuator_ctrlrange[a]))
            bounds.append(b)
        if acts:
            lim[k] = min(lim[k], sum(bounds))
    missing = [names[k] for k in range(len(ids)) if not np.isfinite(lim[k])]
    if missing:
        raise ValueError(
            f"{who}: joints {missing} have no torque limit: no actuatorfrcrange, and no "
            "actuator with a forcerange (a servo's ctrlrange is a position or velocity, not "
            "a torque); give tau_max (robot.tau_max in a study config)"
        )
    return lim


def _velocity_limits(m, names, velocity, who: str) -> np.ndarray:
    """(n,) rad/s from a URDF's ``<limit velocity>`` or the ``rssm_qd_max`` numeric."""
    nid = _id(m, "NUMERIC", "rssm_qd_max")
    if nid >= 0 and m.numeric_size[nid] == len(names):
        adr = m.numeric_adr[nid]
        return np.array(m.numeric_data[adr : adr + len(names)])
    missing = [n for n in names if n not in velocity]
    if missing:
        raise ValueError(
            f"{who}: joints {missing} have no velocity limit (MJCF has none); give qd_max "
            "(robot.qd_max in a study config)"
        )
    return np.array([velocity[n] for n in names])


# --------------------------------------------------------------------------------------
# 3. Build
# --------------------------------------------------------------------------------------


def _frame_with_z(axis, R_body):
    """A rotation whose z is ``axis``, x chosen from the body's axes for a stable frame."""
    z = axis
    for cand in (R_body[:, 0], R_body[:, 1], R_body[:, 2]):
        x = cand - np.dot(cand, z) * z
        if np.linalg.norm(x) > 1e-6:
            break
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def _to_base(m, d, ids) -> np.ndarray:
    """Re-expresses ``d``'s world poses in the base frame, the frame of the body the chain
    is mounted on; returns that frame's world rotation (3, 3)."""
    mount = int(m.body_parentid[m.jnt_bodyid[ids[0]]])
    B_R, B_p = d.xmat[mount].reshape(3, 3).copy(), d.xpos[mount].copy()
    for pos, mat in ((d.xpos, d.xmat), (d.xipos, d.ximat), (d.site_xpos, d.site_xmat)):
        pos[:] = (pos - B_p) @ B_R
        mat[:] = np.einsum("ji,bjk->bik", B_R, mat.reshape(-1, 3, 3)).reshape(-1, 9)
    d.xanchor[:] = (d.xanchor - B_p) @ B_R
    d.xaxis[:] = d.xaxis @ B_R
    return B_R


def _joint_frames(d, m, ids):
    """The joint frames at q = 0 (hinge anchor, z along the axis) in ``d``'s frame, and
    each in its predecessor (the first in ``d``'s frame)."""
    W_R, W_p = [], []
    for j in ids:
        axis = d.xaxis[j] / np.linalg.norm(d.xaxis[j])
        W_R.append(_frame_with_z(axis, d.xmat[m.jnt_bodyid[j]].reshape(3, 3)))
        W_p.append(d.xanchor[j].copy())
    rot, pos = [], []
    prev_R, prev_p = np.eye(3), np.zeros(3)
    for R, p in zip(W_R, W_p, strict=True):
        rot.append(prev_R.T @ R)
        pos.append(prev_R.T @ (p - prev_p))
        prev_R, prev_p = R, p
    return W_R, W_p, np.stack(rot), np.stack(pos)


def _link_inertias(m, d, link, W_R, W_p, payload_id):
    """Mass, CoM and inertia (n,), (n, 3), (n, 3, 3) of every link in its joint frame,
    each the sum of the bodies moving with it, and the payload body's (in the last joint
    frame) or None."""
    n = len(W_R)
    pis = np.zeros((n, 10))
    payload = None
    for b in np.flatnonzero(link >= 0):
        R, p = W_R[link[b]], W_p[link[b]]
        c = R.T @ (d.xipos[b] - p)
        Rb = R.T @ d.ximat[b].reshape(3, 3)
        Ic = Rb @ np.diag(m.body_inertia[b]) @ Rb.T
        if b == payload_id:
            payload = (float(m.body_mass[b]), c, Ic)
        elif m.body_mass[b] != 0 or np.any(m.body_inertia[b]):
            pis[link[b]] += np.asarray(inertial_pi(m.body_mass[b], c, Ic))
    mass, com, inertia = (np.asarray(x) for x in pi_to_inertial(pis))
    return mass, com, inertia, payload


def _from_model(m, who, joints, tool_site, tau_max, qd_max, velocity, payload_body, flange_site):
    mj = _mj()
    ids = _chain(m, joints, tool_site, who)
    link = _link_of_body(m, ids)
    _validate(m, ids, link, who)
    names = [_name(m, "JOINT", j) for j in ids]
    n = len(ids)
    tau = _torque_limits(m, ids, names, who) if tau_max is None else tau_max
    qd = _velocity_limits(m, names, velocity, who) if qd_max is None else qd_max
    for key, v in (("tau_max", tau), ("qd_max", qd)):
        if np.shape(v) != (n,):
            raise ValueError(f"{who}: {key} has {np.size(v)} values for the {n} joints {names}")
    d = mj.MjData(m)
    mj.mj_kinematics(m, d)  # at qpos0: the chain's rest pose defines q = 0
    B_R = _to_base(m, d, ids)
    W_R, W_p, rot, pos = _joint_frames(d, m, ids)
    payload_id = _id(m, "BODY", payload_body) if payload_body else -1
    mass, com, inertia, payload = _link_inertias(m, d, link, W_R, W_p, payload_id)
    R_last, p_last = W_R[-1], W_p[-1]

    def on_last_link(name, body):
        if link[body] != n - 1:
            raise ValueError(
                f"{who}: {name!r} must move with the chain's last link ({names[-1]!r}), but "
                f"it is on body {_name(m, 'BODY', body)!r}"
            )

    if payload_id >= 0:
        on_last_link(payload_body, payload_id)
    fR, fp = np.eye(3), np.zeros(3)
    if flange_site and (_id(m, "SITE", flange_site) >= 0 or _id(m, "BODY", flange_site) >= 0):
        R, x = _frame(m, d, flange_site)
        on_last_link(flange_site, _frame_body(m, flange_site, who))
        fR, fp = R_last.T @ R, R_last.T @ (x - p_last)
    tool_pos = np.zeros(3)
    tool = tool_site or ("tool" if _id(m, "SITE", "tool") >= 0 else None)
    if tool:
        on_last_link(tool, _frame_body(m, tool, who))
        tool_pos = fR.T @ (R_last.T @ (_frame(m, d, tool)[1] - p_last) - fp)
    if payload is not None:  # payload CoM and inertia from the last joint frame to the flange
        pm, pc, pI = payload
        payload = (pm, fR.T @ (pc - fp), fR.T @ pI @ fR)
    jnt = lambda field: np.array([getattr(m, field)[j] for j in ids])
    dof = lambda field: np.array([getattr(m, field)[m.jnt_dofadr[j]] for j in ids])
    limited = jnt("jnt_limited").astype(bool)
    rng = jnt("jnt_range")
    model_name = bytes(m.names[: m.names.index(b"\0")]).decode()  # the model name leads names
    try:
        return build_model(
            rot,
            pos,
            mass,
            com,
            inertia,
            fv=dof("dof_damping"),
            fc=dof("dof_frictionloss"),
            tau_max=tau,
            qd_max=qd,
            q_lo=np.where(limited, rng[:, 0], -np.pi),
            q_hi=np.where(limited, rng[:, 1], np.pi),
            flange_rot=fR,
            flange_pos=fp,
            tool_pos=tool_pos,
            gravity=B_R.T @ np.array(m.opt.gravity),
            armature=dof("dof_armature"),
            payload=payload,
            name=model_name or "robot",
            joint_names=names,
        )
    except ValueError as e:
        raise ValueError(f"{who}: {e}") from None


# --------------------------------------------------------------------------------------
# Public entry points
# --------------------------------------------------------------------------------------


def from_mjcf(xml_or_path, joints=None, tool_site: str | None = None, tau_max=None,
              qd_max=None, payload_body: str = "payload",
              flange_site: str = "flange") -> RobotModel:
    """A RobotModel from an MJCF file or string (see the module docstring).

    joints: the chain's hinge joints by name, base to tip; None: every hinge on the path
      to ``tool_site`` (or, without it, every joint of the model).
    tool_site: a site (or body) on the last link: the tool point (default: a site
      ``tool`` if present, else the flange).
    tau_max, qd_max: (n,) N m and rad/s, replacing what the model gives (qd_max is
      needed for MJCF files that :func:`to_mjcf` did not write).
    payload_body: a body welded to the last link that becomes the payload (if present).
    flange_site: the flange frame (if present; else the last joint frame).
    """
    m = _read_mjcf(xml_or_path)
    return _from_model(
        m, "from_mjcf", joints, tool_site, tau_max, qd_max, {}, payload_body, flange_site
    )


def from_urdf(xml_or_path, joints=None, tool_site: str | None = None, tau_max=None,
              qd_max=None, flange_site: str = "flange") -> RobotModel:
    """A RobotModel from a URDF file or string through MuJoCo's URDF compiler.

    As :func:`from_mjcf`; ``tool_site`` may name a link (its frame's origin), e.g. a
    ``tool0`` fixed to the flange. Torque limits come from ``<limit effort>``, velocity
    limits from ``<limit velocity>``, friction from ``<dynamics damping friction>``.
    """
    m, velocity = _read_urdf(xml_or_path)
    return _from_model(m, "from_urdf", joints, tool_site, tau_max, qd_max, velocity, None,
                       flange_site)


def load_robot(path, **kw) -> RobotModel:
    """:func:`from_urdf` for a ``.urdf`` file, else :func:`from_mjcf`."""
    reader = from_urdf if os.fspath(path).lower().endswith(".urdf") else from_mjcf
    return reader(path, **kw)
