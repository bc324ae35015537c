"""Load an MJCF robot and find what the plant drives and reads: base, wheels, motors, tyres.

Every check of a user's model is made here, at load time, with an MjcfError naming the MJCF
and the element: a missing or malformed file, a body or joint that does not exist or is of
the wrong kind, an actuator that is not a torque motor on its wheel, a right wheel that is
not on the right of the heading (the base body's x axis), a wheel whose positive rotation
does not drive forward, a wheel without a tyre geom.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Tuple

from plant.mujoco import import_mujoco
from plant.mujoco.params import DEFAULT_MJCF, DEFAULT_MJCF_NAME, MjcfNames

TYRE_SHAPES = ("sphere", "cylinder", "ellipsoid")   # geom types whose size[0] is the wheel radius


class MjcfError(ValueError):
    """An MJCF the MuJoCo plant cannot drive: the message names the file and the element."""


@dataclass
class Wheel:
    """One driven wheel: its joint, motor and tyre geoms."""

    joint: int
    qadr: int                   # index of its angle in qpos
    dadr: int                   # index of its speed in qvel
    actuator: int
    gain: float                 # joint torque per unit of ctrl (N.m): gear x gain of the motor
    limit: float                # the motor's own torque limit (N.m); inf when it has none
    geoms: Tuple[int, ...]      # the tyre's collision geoms
    pairs: Tuple[int, ...]      # the explicit contact pairs (<contact><pair>) of those geoms
    anchor: Tuple[float, float, float] = (0.0, 0.0, 0.0)   # its axle point in the base frame (m)


@dataclass
class Loaded:
    """A compiled model with the indices and the geometry the plant uses."""

    model: Any                  # mujoco.MjModel
    path: Path
    base: int                   # body id of the base
    qadr: int                   # qpos index of the base's free joint (x, y, z, quaternion)
    dadr: int                   # qvel index of it (linear world velocity, angular body velocity)
    R: Wheel
    L: Wheel
    radius: float               # wheel radius r (m), from the tyre geoms
    half_track: float           # b (m): half the distance between the wheel joints
    m_offset: Tuple[float, float, float]   # M, the midpoint of the wheel axes, in the base frame


def resolve(name: str, resources: Optional[str] = None) -> Path:
    """The MJCF file of a name: an absolute path as it is, a relative one in ``resources``
    (the FMU's) first, then the working directory; "" is the shipped paper robot (in the
    FMU's resources as DEFAULT_MJCF_NAME, else beside this source)."""
    if not name:
        cand = Path(resources) / DEFAULT_MJCF_NAME if resources else None
        return cand if cand is not None and cand.exists() else DEFAULT_MJCF
    if os.path.isabs(name):
        return Path(name)
    if resources:
        cand = Path(resources) / name
        if cand.exists():
            return cand
    return Path(name)


def _id(mujoco, m, kind, name: str, what: str, field: str, path: Path) -> int:
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:
        n = {mujoco.mjtObj.mjOBJ_BODY: m.nbody, mujoco.mjtObj.mjOBJ_JOINT: m.njnt,
             mujoco.mjtObj.mjOBJ_ACTUATOR: m.nu}[kind]
        names = [mujoco.mj_id2name(m, kind, j) for j in range(n)]
        listed = ", ".join(repr(x) for x in names if x) or "none"
        raise MjcfError(f"MJCF {path}: no {what} named {name!r} ({field}); its {what}s: {listed}")
    return i


def _wheel(mujoco, m, path: Path, names: MjcfNames, side: str, base: int) -> Wheel:
    jfield, afield = f"wheel_{side}_joint", f"motor_{side}"
    jname, aname = getattr(names, jfield), getattr(names, afield)
    j = _id(mujoco, m, mujoco.mjtObj.mjOBJ_JOINT, jname, "joint", jfield, path)
    if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
        raise MjcfError(f"MJCF {path}: joint {jname!r} ({jfield}) is not a hinge joint")
    body = int(m.jnt_bodyid[j])
    b = body
    while b not in (0, base):
        b = int(m.body_parentid[b])
    if b != base:
        raise MjcfError(f"MJCF {path}: joint {jname!r} ({jfield}) is not in the base body {names.base_body!r}")
    a = _id(mujoco, m, mujoco.mjtObj.mjOBJ_ACTUATOR, aname, "actuator", afield, path)
    why = []
    if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or int(m.actuator_trnid[a, 0]) != j:
        why.append(f"it does not act on joint {jname!r}")
    if m.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_NONE:
        why.append("it has activation dynamics")
    if m.actuator_gaintype[a] != mujoco.mjtGain.mjGAIN_FIXED:
        why.append("its gain is not fixed")
    if m.actuator_biastype[a] != mujoco.mjtBias.mjBIAS_NONE and any(float(v) != 0.0 for v in m.actuator_biasprm[a, :3]):
        why.append("it has a bias (a position or velocity servo)")
    gain = float(m.actuator_gainprm[a, 0]) * float(m.actuator_gear[a, 0])
    if gain == 0.0:
        why.append("its gain x gear is 0")
    if why:
        raise MjcfError(f"MJCF {path}: actuator {aname!r} ({afield}) is not a torque motor on the wheel: "
                        f"{'; '.join(why)} (write it as <motor joint=\"{jname}\" .../>)")
    limit = math.inf
    if m.actuator_ctrllimited[a]:
        limit = min(abs(float(v)) for v in m.actuator_ctrlrange[a]) * abs(gain)
    if m.actuator_forcelimited[a]:
        limit = min(limit, min(abs(float(v)) for v in m.actuator_forcerange[a]) * abs(float(m.actuator_gear[a, 0])))
    paired = {int(m.pair_geom1[i]) for i in range(m.npair)} | {int(m.pair_geom2[i]) for i in range(m.npair)}
    geoms = tuple(g for g in range(m.ngeom) if int(m.geom_bodyid[g]) == body
                  and (m.geom_contype[g] or m.geom_conaffinity[g] or g in paired))
    pairs = tuple(i for i in range(m.npair) if int(m.pair_geom1[i]) in geoms or int(m.pair_geom2[i]) in geoms)
    if not geoms:
        raise MjcfError(f"MJCF {path}: the body of joint {jname!r} ({jfield}) has no collision geom: "
                        "the tyre (a sphere or a cylinder of the wheel's radius)")
    for g in geoms:
        shape = mujoco.mjtGeom(m.geom_type[g]).name[len("mjGEOM_"):].lower()
        gname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"#{g}"
        if shape not in TYRE_SHAPES:
            raise MjcfError(f"MJCF {path}: tyre geom {gname!r} of joint {jname!r} is a {shape}; the plant "
                            f"reads the wheel radius of a {', '.join(TYRE_SHAPES)}")
        if m.geom_condim[g] < 3 and (m.geom_contype[g] or m.geom_conaffinity[g]):
            raise MjcfError(f"MJCF {path}: tyre geom {gname!r} of joint {jname!r} has condim "
                            f"{int(m.geom_condim[g])}: it cannot grip (condim 3 or more)")
    for i in pairs:
        if m.pair_dim[i] < 3:
            raise MjcfError(f"MJCF {path}: the contact pair of tyre geom {gname!r} of joint {jname!r} has "
                            f"condim {int(m.pair_dim[i])}: it cannot grip (condim 3 or more)")
    return Wheel(j, int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j]), a, gain, limit, geoms, pairs)


def load(names: MjcfNames = MjcfNames(), resources: Optional[str] = None) -> Loaded:
    """Compile the MJCF of ``names`` and check it; MjcfError naming what is wrong."""
    mujoco = import_mujoco()
    path = resolve(names.mjcf, resources)
    if not path.is_file():
        raise MjcfError(f"MJCF {path} (mjcf = {names.mjcf!r}): no such file")
    try:
        m = mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:  # noqa: BLE001 - mujoco raises ValueError; its message names the line
        raise MjcfError(f"MJCF {path}: cannot be loaded: {str(exc).strip()}") from None
    base = _id(mujoco, m, mujoco.mjtObj.mjOBJ_BODY, names.base_body, "body", "base_body", path)
    jnt = int(m.body_jntadr[base])
    if m.body_jntnum[base] < 1 or m.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
        raise MjcfError(f"MJCF {path}: base body {names.base_body!r} (base_body) has no free joint "
                        "(<freejoint/>): the robot must move on the floor")
    R = _wheel(mujoco, m, path, names, "R", base)
    L = _wheel(mujoco, m, path, names, "L", base)
    if R.joint == L.joint:
        raise MjcfError(f"MJCF {path}: wheel_R_joint and wheel_L_joint are the same joint {names.wheel_R_joint!r}")
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    xm = d.xmat[base]
    hx, hy = float(xm[0]), float(xm[3])         # the base's x axis, on the floor
    hn = math.hypot(hx, hy)
    if hn < 0.5:
        raise MjcfError(f"MJCF {path}: the x axis of base body {names.base_body!r} (the heading) "
                        "points off the floor; the base's x axis must point forward")
    hx, hy = hx / hn, hy / hn
    aR, aL = d.xanchor[R.joint], d.xanchor[L.joint]
    side = (float(aR[0]) - float(aL[0])) * -hy + (float(aR[1]) - float(aL[1])) * hx   # along "left"
    if side >= 0.0:
        raise MjcfError(f"MJCF {path}: wheel_R_joint {names.wheel_R_joint!r} is not on the right of the "
                        f"heading (the x axis of {names.base_body!r}) but on its left: swap wheel_R_joint "
                        "with wheel_L_joint and motor_R with motor_L")
    for w, field in ((R, "wheel_R_joint"), (L, "wheel_L_joint")):
        ax = d.xaxis[w.joint]
        # a positive turn about the axis rolls the wheel along axis x up
        fwd = float(ax[1]) * hx - float(ax[0]) * hy
        if fwd < 0.9:
            raise MjcfError(f"MJCF {path}: {field} {getattr(names, field)!r}: a positive wheel speed does "
                            f"not drive forward (its axis must point to the left of the heading, "
                            f"e.g. axis=\"0 1 0\" in a body aligned with the base)")
    radius = max(float(m.geom_size[g, 0]) for g in R.geoms + L.geoms)
    half_track = 0.5 * math.dist(aR, aL)
    mid = [0.5 * (float(aR[k]) + float(aL[k])) - float(d.xpos[base][k]) for k in range(3)]
    # in the base frame: R^T (M - base origin)
    off = tuple(sum(float(xm[3 * i + k]) * mid[i] for i in range(3)) for k in range(3))
    for w in (R, L):
        rel = [float(d.xanchor[w.joint][k]) - float(d.xpos[base][k]) for k in range(3)]
        w.anchor = tuple(sum(float(xm[3 * i + k]) * rel[i] for i in range(3)) for k in range(3))
    # the tyres' friction is the plant's mu_R / mu_L whatever the floor's: the higher priority wins
    top = int(max(m.geom_priority)) + 1
    for g in R.geoms + L.geoms:
        m.geom_priority[g] = top
    return Loaded(m, path, base, int(m.jnt_qposadr[jnt]), int(m.jnt_dofadr[jnt]), R, L, radius,
                  half_track, (off[0], off[1], off[2]))
