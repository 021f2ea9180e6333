"""One composed robot description feeding both MuJoCo and pinocchio.

A :class:`Description` is an MJCF robot, optionally with a tool attached at its ``attachment``
site and placed in a scene, composed with MuJoCo's model editing (``mujoco.MjSpec``). The robot
and its tool, and nothing of the scene, are handed to ``pinocchio.buildModelFromMJCF``, so the
controller's model and the simulated plant come from the same text.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf import models
from wbcf.errors import ConfigurationError, WbcfError

VELOCITY_LIMITS_KEY = "wbcf_velocity_limits"
ATTACHMENT_SITE = "attachment"


@dataclass(frozen=True)
class JointLimits:
    """Hard limits of the actuated joints, in joint order.

    Attributes:
        q_min: lower position limits [rad].
        q_max: upper position limits [rad].
        v_max: velocity limits (symmetric) [rad/s].
        tau_max: torque limits (symmetric) [N·m].
    """

    q_min: npt.NDArray[np.float64]
    q_max: npt.NDArray[np.float64]
    v_max: npt.NDArray[np.float64]
    tau_max: npt.NDArray[np.float64]


@contextlib.contextmanager
def _quiet_attach() -> Iterator[None]:
    """Silence MuJoCo's notes about attaching with an empty prefix and option conflicts.

    The robot is attached to a scene without a prefix on purpose (joint and site names stay
    those of the robot file), and physics options belong to the plant, which sets them.
    """
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: None)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _spec_from(source: str | os.PathLike[str] | mujoco.MjSpec, kind: str) -> mujoco.MjSpec:
    if isinstance(source, mujoco.MjSpec):
        return source
    text = str(source)
    if text.lstrip().startswith("<"):
        return mujoco.MjSpec.from_string(text)
    file = Path(text)
    if not file.suffix:
        file = models.path(text, kind=kind)
    if not file.is_file():
        raise WbcfError(f"{kind} file {str(file)!r} does not exist")
    return mujoco.MjSpec.from_file(str(file))


def _root_body(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    children = spec.worldbody.bodies
    if len(children) != 1:
        names = [b.name for b in children]
        raise ConfigurationError(
            f"a robot or tool description must have exactly one body under <worldbody>, "
            f"found {len(children)}: {names}"
        )
    return children[0]


def _pinocchio_xml(xml: str) -> str:
    """MJCF text that pinocchio's parser reads: drop class references to undefined defaults.

    ``MjSpec.to_xml`` writes ``childclass="main"`` on attached bodies while the default class
    is renamed with the prefix; MuJoCo resolves it, pinocchio's parser knows no implicit
    "main" class.
    """
    root = ET.fromstring(xml)
    defined = {d.get("class") for d in root.iter("default") if d.get("class")}
    for element in root.iter():
        for attribute in ("class", "childclass"):
            if element.get(attribute) is not None and element.get(attribute) not in defined:
                del element.attrib[attribute]
    return ET.tostring(root, encoding="unicode")


def _place_sites(model: pin.Model, m: mujoco.MjModel) -> None:
    """Make every MuJoCo site an OP_FRAME of the same name, placed as MuJoCo places it.

    ``pin.buildModelFromMJCF`` keeps no site of a body welded to the world (e.g. site "base"
    on the robot's root body) and misplaces the sites of a body welded to a welded body (a
    tool's "tip": the offset of the intermediate body is lost). Each site is set here from the
    compiled MuJoCo model, relative to its body's BODY frame, which the parser places right.
    """
    for s in range(m.nsite):
        name = m.site(s).name
        b = int(m.site_bodyid[s])
        body = "universe" if b == 0 else m.body(b).name
        body_type = pin.FrameType.FIXED_JOINT if b == 0 else pin.FrameType.BODY
        if not model.existFrame(body, body_type):
            raise ConfigurationError(f"site {name!r}: body {body!r} is not in pinocchio's model")
        parent = model.getFrameId(body, body_type)
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, m.site_quat[s])
        transform_site_to_body = pin.SE3(R.reshape(3, 3), m.site_pos[s].copy())
        frame = pin.Frame(
            name,
            model.frames[parent].parentJoint,
            parent,
            model.frames[parent].placement * transform_site_to_body,
            pin.FrameType.OP_FRAME,
        )
        if model.existFrame(name, pin.FrameType.OP_FRAME):
            model.frames[model.getFrameId(name, pin.FrameType.OP_FRAME)] = frame
        else:
            model.addFrame(frame)


class Description:
    """A robot (+ tool) description, and the scene it is simulated in.

    Args:
        robot: a shipped robot name (see ``wbcf.models.available()``), an MJCF path, an MJCF
            string or an ``MjSpec``.
        tool: optional tool (name, path, string or spec), attached at the robot's
            ``attachment`` site with the prefix ``"tool/"``.
        scene: optional scene (name, path, string or spec) the robot is placed in, its base at
            the scene's world origin. Scene bodies are simulated but not part of the
            controller's pinocchio model.
    """

    def __init__(
        self,
        robot: str | os.PathLike[str] | mujoco.MjSpec = "tx90",
        tool: str | os.PathLike[str] | mujoco.MjSpec | None = None,
        scene: str | os.PathLike[str] | mujoco.MjSpec | None = None,
    ) -> None:
        self.robot_spec = _spec_from(robot, "robot")
        self.name = self.robot_spec.modelname or "robot"
        if tool is not None:
            tool_spec = _spec_from(tool, "tool")
            site = self.robot_spec.site(ATTACHMENT_SITE)
            if site is None:
                raise ConfigurationError(
                    f"robot {self.name!r} has no site {ATTACHMENT_SITE!r} to attach a tool to"
                )
            with _quiet_attach():
                site.attach_body(_root_body(tool_spec), "tool/", "")
        # MuJoCo and pinocchio both read the same text (MjSpec.to_xml rounds numbers).
        text = self.robot_spec.to_xml()
        self.robot_model: mujoco.MjModel = mujoco.MjSpec.from_string(text).compile()
        self.xml = _pinocchio_xml(text)
        self.pin_model = self._build_pinocchio(self.xml)
        _place_sites(self.pin_model, self.robot_model)
        self.joint_names: list[str] = [
            self.robot_model.joint(i).name for i in range(self.robot_model.njnt)
        ]
        self._check_fixed_base()
        self.limits = self._read_limits()
        self.scene_spec = self._compose_scene(scene)

    # ------------------------------------------------------------------ construction
    @staticmethod
    def _build_pinocchio(xml: str) -> pin.Model:
        fd, name = tempfile.mkstemp(suffix=".xml", prefix="wbcf_")
        try:
            with os.fdopen(fd, "w") as handle:
                handle.write(xml)
            return pin.buildModelFromMJCF(name)
        finally:
            os.unlink(name)

    def _check_fixed_base(self) -> None:
        m = self.robot_model
        kinds = {int(t) for t in m.jnt_type}
        if kinds - {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}:
            raise ConfigurationError(
                f"robot {self.name!r}: only fixed-base robots with hinge or slide joints are "
                "supported (found a free or ball joint)"
            )
        if m.nq != self.pin_model.nq:
            raise ConfigurationError(
                f"robot {self.name!r}: MuJoCo has nq={m.nq}, pinocchio nq={self.pin_model.nq}"
            )

    def _read_limits(self) -> JointLimits:
        m = self.robot_model
        n = m.njnt
        q_min, q_max = m.jnt_range[:, 0].copy(), m.jnt_range[:, 1].copy()
        unlimited = ~m.jnt_limited.astype(bool)
        q_min[unlimited], q_max[unlimited] = -np.inf, np.inf
        tau_max = np.full(n, np.inf)
        for i in range(n):
            if m.jnt_actfrclimited[i]:
                tau_max[i] = np.max(np.abs(m.jnt_actfrcrange[i]))
        for a in range(m.nu):
            if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_ctrllimited[a]:
                j = m.actuator_trnid[a, 0]
                gear = abs(m.actuator_gear[a, 0])
                tau_max[j] = min(tau_max[j], gear * np.max(np.abs(m.actuator_ctrlrange[a])))
        v_max = np.full(n, np.inf)
        numeric = self.robot_spec.numeric(VELOCITY_LIMITS_KEY)
        if numeric is not None:
            data = np.asarray(numeric.data, dtype=float)
            if data.shape != (n,):
                raise ConfigurationError(
                    f"robot {self.name!r}: {VELOCITY_LIMITS_KEY} has {data.size} values for "
                    f"{n} joints"
                )
            v_max = data
        return JointLimits(q_min=q_min, q_max=q_max, v_max=v_max, tau_max=tau_max)

    def _compose_scene(self, scene: str | os.PathLike[str] | mujoco.MjSpec | None) -> mujoco.MjSpec:
        robot_copy = mujoco.MjSpec.from_string(self.robot_spec.to_xml())
        if scene is None:
            return robot_copy
        scene_spec = _spec_from(scene, "scene")
        with _quiet_attach():
            scene_spec.worldbody.add_frame().attach_body(_root_body(robot_copy), "", "")
        return scene_spec

    # ------------------------------------------------------------------ products
    def compile_plant(self) -> mujoco.MjModel:
        """Compile the simulated model (scene + robot + tool)."""
        with _quiet_attach():
            return self.scene_spec.compile()

    @property
    def nq(self) -> int:
        return int(self.pin_model.nq)

    def __repr__(self) -> str:
        return f"Description({self.name!r}, joints={self.joint_names})"


__all__ = ["Description", "JointLimits"]
