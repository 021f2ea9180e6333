"""One composed robot description feeding both MuJoCo and pinocchio.

A :class:`Description` is an MJCF or URDF robot, optionally with a tool attached at its
``attachment`` site and placed in a scene, composed with MuJoCo's model editing
(``mujoco.MjSpec``). The robot and its tool, and nothing of the scene, are handed to
``pinocchio.buildModelFromMJCF``, so the controller's model and the simulated plant come from the
same text: the same bodies and inertias, the same joint armature (in the mass matrix), joint
damping and springs (the passive forces, :class:`JointPassive`) and limits.

A tool with joints of its own (a gripper's fingers, each with its own actuator) is the one
exception to "the same text": the plant simulates it whole, while the controller's model has
it rigid, its joints and actuators removed and its bodies welded at the joints' reference
positions, so that the controller never commands the tool's joints but carries its mass (see
:attr:`Description.tool_joints`; the plant drives them, :meth:`wbcf.MujocoPlant.set_gripper`).

A URDF is read by MuJoCo's own URDF parser (static links kept as bodies, visual geometry
dropped, collision geometry kept); each moving joint gets a torque motor limited to its
``<limit effort>``, and the ``<limit velocity>`` values become the velocity limits.
"""

from __future__ import annotations

import contextlib
import difflib
import math
import os
import tempfile
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import numpy as np
import numpy.typing as npt

from wbcf import models
from wbcf._lazy import LazyModule
from wbcf.errors import ConfigurationError, WbcfError

if TYPE_CHECKING:
    import mujoco
    import pinocchio as pin
else:  # imported when a description is first read (wbcf list imports this module, uses none)
    mujoco = LazyModule("mujoco", globals())
    pin = LazyModule("pinocchio", globals(), "pin")

VELOCITY_LIMITS_KEY = "wbcf_velocity_limits"
ATTACHMENT_SITE = "attachment"
#: Massless body at the world origin the robot hangs from in pinocchio's model.
PINOCCHIO_MOUNT = "wbcf_mount"
#: Flange frames by convention (MuJoCo Menagerie's site, ROS-Industrial's link): a robot
#: without an ``attachment`` site gets one at the first of these it has.
DEFAULT_TOOL_FRAMES = ("attachment_site", "tool0")
#: URDF joint types that become MuJoCo joints (``fixed`` links stay bodies).
URDF_MOVING_JOINTS = ("revolute", "continuous", "prismatic")

_T = TypeVar("_T")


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


@dataclass(frozen=True)
class FrameInfo:
    """A frame of the controller's model: its name, kind (site, body, joint) and position in
    the world (= robot base) frame [m]."""

    name: str
    kind: str
    position: npt.NDArray[np.float64]


@dataclass(frozen=True)
class GeomInfo:
    """A geom or site of the scene: name, kind ("geom" or "site"), shape, the body it is on,
    its position in the world frame [m] and MuJoCo's size parameters [m] (box: half sizes;
    sphere: radius; capsule and cylinder: radius, half length; plane: half sizes, grid)."""

    name: str
    kind: str
    shape: str
    body: str
    position: npt.NDArray[np.float64]
    size: npt.NDArray[np.float64]


@dataclass(frozen=True)
class JointPassive:
    """The joints' passive properties, in joint order, as the file gives them to MuJoCo.

    The controller models all but the friction loss exactly: the armature adds to the diagonal
    of the mass matrix, and the passive force is
    :math:`\\tau_{passive} = -D \\dot q - K (q - q_{spring})` (MuJoCo's ``qfrc_passive``).
    The friction loss is dry friction, which MuJoCo solves as a constraint: at rest it takes
    whatever value up to ``friction_loss`` keeps the joint still, so no model of the state
    predicts it; it is kept here so that users can bound its effect (a static error of up to
    ``friction_loss`` over the joint stiffness of the control law).

    MuJoCo's Euler and implicit integrators apply the damping implicitly over a physics step
    h: the simulated robot then responds as if its mass matrix were :math:`M + h D`, a
    numerical effect that vanishes with h (1-5 % of the diagonal for cobot6 at h = 1 ms) and
    that the controller does not model; a torque that cancels :math:`D \\dot q` cancels it
    in both.

    Attributes:
        armature: rotor inertia reflected at the joint [kg·m² or kg].
        damping: viscous damping D [N·m·s/rad or N·s/m].
        friction_loss: dry friction bound [N·m or N].
        stiffness: spring stiffness K [N·m/rad or N/m].
        spring_ref: spring rest position q_spring [rad or m].
    """

    armature: npt.NDArray[np.float64]
    damping: npt.NDArray[np.float64]
    friction_loss: npt.NDArray[np.float64]
    stiffness: npt.NDArray[np.float64]
    spring_ref: npt.NDArray[np.float64]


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


def _xml_root(text: str, where: str) -> ET.Element:
    try:
        return ET.fromstring(text)
    except ET.ParseError as error:
        raise ConfigurationError(f"{where}: not well-formed XML ({error})") from None


def _urdf_spec(text: str, where: str, folder: Path | None) -> mujoco.MjSpec:
    """A URDF read by MuJoCo, with a torque motor per moving joint and its velocity limits.

    MuJoCo's URDF parser is told to keep static links as bodies (``fusestatic="false"``: a
    ``tool0`` link stays a frame the tasks can name) and to drop visual geometry; it reads
    ``<limit effort>`` as the joint's ``actuatorfrcrange``, ``<dynamics damping friction>`` as
    damping and friction loss. The velocity limits, which it drops, are kept here.
    """
    root = _xml_root(text, where)
    extension = root.find("mujoco")
    if extension is None:
        extension = ET.SubElement(root, "mujoco")
    compiler = extension.find("compiler")
    if compiler is None:
        compiler = ET.SubElement(extension, "compiler")
    compiler.set("fusestatic", "false")
    compiler.set("discardvisual", "true")
    if folder is not None and compiler.get("meshdir") is None:
        compiler.set("meshdir", str(folder))
    effort: dict[str, float] = {}
    velocity: dict[str, float] = {}
    for joint in root.iter("joint"):
        name, kind = joint.get("name", ""), joint.get("type", "")
        if kind not in URDF_MOVING_JOINTS:
            if kind in ("floating", "planar"):
                raise ConfigurationError(
                    f"{where}: joint {name!r} is {kind!r}; only fixed-base robots with joints "
                    f"of types {list(URDF_MOVING_JOINTS)} (and fixed) are supported"
                )
            continue
        limit = joint.find("limit")
        values = {} if limit is None else limit.attrib
        try:
            effort[name] = float(values.get("effort", "0"))
            velocity[name] = float(values.get("velocity", "inf"))
        except ValueError:
            raise ConfigurationError(
                f"{where}: joint {name!r}: <limit> effort and velocity must be numbers, got "
                f"{dict(values)}"
            ) from None
        if not (math.isfinite(effort[name]) and effort[name] > 0):
            raise ConfigurationError(
                f"{where}: joint {name!r} has no <limit effort> > 0; a URDF robot is driven by "
                "torque motors whose limits are the joints' effort limits [N·m or N]"
            )
        if not velocity[name] > 0:
            raise ConfigurationError(
                f"{where}: joint {name!r}: <limit velocity> must be > 0, got {velocity[name]}"
            )
    try:
        spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    except ValueError as error:
        raise ConfigurationError(f"{where}: MuJoCo cannot read this URDF: {error}") from None
    for name, torque in effort.items():
        spec.add_actuator(
            name=f"{name}_motor",
            target=name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrllimited=True,
            ctrlrange=[-torque, torque],
        )
    compiled = _mujoco_call(spec.compile, where)
    names = [compiled.joint(j).name for j in range(compiled.njnt)]
    spec.add_numeric(name=VELOCITY_LIMITS_KEY, data=[velocity.get(n, math.inf) for n in names])
    return spec


def _spec_from(source: str | os.PathLike[str] | mujoco.MjSpec, kind: str) -> mujoco.MjSpec:
    if isinstance(source, mujoco.MjSpec):
        return source
    text = str(source)
    folder = None
    if text.lstrip().startswith("<"):
        where = f"{kind} text"
    else:
        file = Path(text)
        if not file.suffix:
            file = models.path(text, kind=kind)
        if not file.is_file():
            raise WbcfError(f"{kind} file {str(file)!r} does not exist")
        if file.suffix.lower() != ".urdf":
            return _mujoco_call(lambda: mujoco.MjSpec.from_file(str(file)), str(file))
        where, folder, text = str(file), file.parent, file.read_text()
    if _xml_root(text, where).tag == "robot":
        return _urdf_spec(text, where, folder)
    return _mujoco_call(lambda: mujoco.MjSpec.from_string(text), where)


def _mujoco_call(read: Callable[[], _T], where: str) -> _T:
    """``read()``, with MuJoCo's parse or compile errors raised as a ConfigurationError."""
    try:
        return read()
    except ValueError as error:
        raise ConfigurationError(f"{where}: MuJoCo cannot read this file: {error}") from None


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
    "main" class. The robot's root body is hung from a massless body :data:`PINOCCHIO_MOUNT`
    at the origin, whose placement pinocchio may drop (its own is the identity).
    """
    root = ET.fromstring(xml)
    defined = {d.get("class") for d in root.iter("default") if d.get("class")}
    for element in root.iter():
        for attribute in ("class", "childclass"):
            if element.get(attribute) is not None and element.get(attribute) not in defined:
                del element.attrib[attribute]
    _flatten_frames(root)
    # pinocchio's parser drops the placement (pos, quat) of the bodies directly under
    # <worldbody> (a Menagerie base turned about z): hang them from an identity body.
    world = root.find("worldbody")
    if world is not None:
        bodies = world.findall("body")
        mount = ET.Element("body", name=PINOCCHIO_MOUNT)
        ET.SubElement(mount, "inertial", pos="0 0 0", mass="0", diaginertia="0 0 0")
        for body in bodies:
            world.remove(body)
            mount.append(body)
        world.append(mount)
    return ET.tostring(root, encoding="unicode")


def _numbers(element: ET.Element, key: str, default: str) -> npt.NDArray[np.float64]:
    return np.array([float(x) for x in element.get(key, default).split()])


def _flatten_frames(root: ET.Element) -> None:
    """Replace every ``<frame pos quat>`` (which pinocchio's parser skips, and ``MjSpec.to_xml``
    writes for a tool attached at a site away from its body's origin) by its children, with
    the frame's placement composed into theirs."""
    parents = {child: parent for parent in root.iter() for child in parent}
    for frame in reversed([e for e in root.iter("frame")]):  # innermost first
        parent = parents[frame]
        index = list(parent).index(frame)
        p_frame = _numbers(frame, "pos", "0 0 0")
        q_frame = _numbers(frame, "quat", "1 0 0 0")
        q_frame /= np.linalg.norm(q_frame)
        for offset, child in enumerate(list(frame)):
            if child.tag in ("body", "geom", "site", "frame", "camera", "light"):
                position = np.empty(3)
                mujoco.mju_rotVecQuat(position, _numbers(child, "pos", "0 0 0"), q_frame)
                child.set("pos", " ".join(repr(float(x)) for x in position + p_frame))
                if any(child.get(k) for k in ("euler", "axisangle", "xyaxes", "zaxis")):
                    raise ConfigurationError(
                        f"<{child.tag} name={child.get('name')!r}> inside a <frame>: give its "
                        "orientation as a quat"
                    )
                quat = np.empty(4)
                mujoco.mju_mulQuat(quat, q_frame, _numbers(child, "quat", "1 0 0 0"))
                child.set("quat", " ".join(repr(float(x)) for x in quat))
            frame.remove(child)
            parent.insert(index + offset, child)
            parents[child] = parent
        parent.remove(frame)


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
        robot: a shipped robot name (see ``wbcf.models.available()``), an MJCF or URDF path,
            an MJCF or URDF string, or an ``MjSpec``.
        tool: optional tool (name, path, string or spec), attached at the robot's
            ``attachment`` site with the prefix ``"tool/"``. A tool with joints of its own (a
            gripper's fingers, each driven by its own actuator) is simulated whole, while the
            controller's model has it rigid, its bodies at the joints' reference positions:
            see :attr:`tool_joints`.
        scene: optional scene (name, path, string or spec) the robot is placed in, its base at
            the scene's world origin. Scene bodies are simulated but not part of the
            controller's pinocchio model.
        tool_frame: a body or site of the robot where an ``attachment`` site is placed, for
            robots that have none; the tool is attached there. Default: the site
            ``attachment_site`` (MuJoCo Menagerie's flange) or the body ``tool0``
            (ROS-Industrial's flange link), if there is one.
        pinocchio: build the controller's pinocchio model now (the default); with False it is
            built when :attr:`pin_model` is first read, so that reading the robot's joints,
            limits and (with :class:`MujocoFrames`) frames imports MuJoCo only.

    Raises:
        ConfigurationError: a file MuJoCo cannot read, or a robot the controller cannot model
            (no joints, a floating base or ball joint, tendons, equality constraints, an
            actuator that does not drive one joint, gravity compensation, nonlinear springs or
            dampers); the message names the element.
    """

    def __init__(
        self,
        robot: str | os.PathLike[str] | mujoco.MjSpec = "tx90",
        tool: str | os.PathLike[str] | mujoco.MjSpec | None = None,
        scene: str | os.PathLike[str] | mujoco.MjSpec | None = None,
        tool_frame: str | None = None,
        *,
        pinocchio: bool = True,
    ) -> None:
        self.robot_spec = _spec_from(robot, "robot")
        self.name = self.robot_spec.modelname or "robot"
        if tool_frame is None and self.robot_spec.site(ATTACHMENT_SITE) is None:
            tool_frame = next(  # Menagerie's flange site, ROS-Industrial's flange link
                (f for f in DEFAULT_TOOL_FRAMES if self._spec_frame(f) is not None), None
            )
        if tool_frame is not None:
            self._place_attachment(tool_frame)
        #: The tool's own joints (a gripper's fingers), "tool/"-prefixed, simulated by the
        #: plant but welded at their reference positions in the controller's model.
        self.tool_joints: list[str] = []
        self._plant_robot_spec: mujoco.MjSpec | None = None
        self._tool_spec: mujoco.MjSpec | None = None
        if tool is not None:
            tool_spec = _spec_from(tool, "tool")
            site = self.robot_spec.site(ATTACHMENT_SITE)
            if site is None:
                raise ConfigurationError(
                    f"robot {self.name!r} has no site {ATTACHMENT_SITE!r} to attach a tool to; "
                    "name the frame to attach it at with tool_frame (wbcf list frames "
                    f"{self.name} shows them)"
                )
            if tool_spec.joints:
                tool_spec = self._split_tool(tool_spec)
                site = self.robot_spec.site(ATTACHMENT_SITE)
            with _quiet_attach():
                site.attach_body(_root_body(tool_spec), "tool/", "")
        # MuJoCo and pinocchio both read the same text (MjSpec.to_xml rounds numbers).
        where = f"robot {self.name!r}"
        text = _mujoco_call(self.robot_spec.to_xml, where)  # compiles the spec
        self.robot_model: mujoco.MjModel = _mujoco_call(
            lambda: mujoco.MjSpec.from_string(text).compile(), where
        )
        self.joint_names: list[str] = [
            self.robot_model.joint(i).name for i in range(self.robot_model.njnt)
        ]
        self._check_usable()
        self.xml = _pinocchio_xml(text)
        self.passive = self._read_passive()
        self._pin_model: pin.Model | None = None
        if pinocchio:
            self._pin_model = self._build_controller_model()
        self.limits = self._read_limits()
        self.scene_spec = self._compose_scene(scene)

    @property
    def pin_model(self) -> pin.Model:
        """The controller's pinocchio model (built by the constructor, or when first read if
        the description was made with ``pinocchio=False``)."""
        if self._pin_model is None:
            self._pin_model = self._build_controller_model()
        return self._pin_model

    @property
    def has_pin_model(self) -> bool:
        """Whether the pinocchio model is built (reading :attr:`pin_model` builds it)."""
        return self._pin_model is not None

    # ------------------------------------------------------------------ construction
    def _spec_frame(self, frame: str) -> mujoco.MjsSite | mujoco.MjsBody | None:
        """The robot's site, else body (not the world), of that name, or None."""
        site = self.robot_spec.site(frame)
        if site is not None:
            return site
        body = self.robot_spec.body(frame)
        return body if body is not None and body.name != "world" else None

    def _split_tool(self, tool_spec: mujoco.MjSpec) -> mujoco.MjSpec:
        """A tool with joints of its own (a gripper's fingers): the plant's robot gets it whole
        (a copy of the robot with the tool attached, joints and actuators included), and the
        rigid copy returned, for the controller's model, has the tool's joints and actuators
        removed, so each of its bodies stays welded where the file draws it: at the joints'
        reference positions (``ref``, MuJoCo's ``qpos0``).

        The controller then neither sees nor commands the tool's joints, and its model carries
        the tool's whole mass. For fingers that open symmetrically about the tool's axis (as a
        parallel gripper's do) the lumped model is exact in mass and centre of mass at every
        opening, so in gravity; only the fingers' share of the rotational inertia about the
        tool, a few 1e-5 kg·m², depends on the opening.
        """
        where = f"tool {tool_spec.modelname or 'tool'!r}"
        joints = list(tool_spec.joints)
        for joint in joints:
            if joint.type not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
                kind = mujoco.mjtJoint(int(joint.type)).name.removeprefix("mjJNT_").lower()
                raise ConfigurationError(
                    f"{where}: joint {joint.name!r} is a {kind} joint; a tool's joints (a "
                    "gripper's fingers) must be hinge or slide joints"
                )
        if tool_spec.tendons or tool_spec.equalities:
            raise ConfigurationError(
                f"{where} has tendons or equality constraints: a tool's joints must be "
                "independent, each driven by its own actuator"
            )
        names = {j.name for j in joints}
        for actuator in tool_spec.actuators:
            if actuator.trntype != mujoco.mjtTrn.mjTRN_JOINT or actuator.target not in names:
                raise ConfigurationError(
                    f"{where}: actuator {actuator.name!r} must drive one of the tool's joints "
                    f"{sorted(names)}"
                )
        self.tool_joints = [f"tool/{j.name}" for j in joints]
        rigid = mujoco.MjSpec.from_string(_mujoco_call(tool_spec.to_xml, where))
        plant_robot = mujoco.MjSpec.from_string(_mujoco_call(self.robot_spec.to_xml, where))
        with _quiet_attach():
            plant_robot.site(ATTACHMENT_SITE).attach_body(_root_body(tool_spec), "tool/", "")
        self._plant_robot_spec = plant_robot
        self._tool_spec = tool_spec  # the attached body's spec must outlive the attachment
        for actuator in list(rigid.actuators):
            rigid.delete(actuator)
        for joint in list(rigid.joints):
            rigid.delete(joint)
        return rigid

    def _place_attachment(self, frame: str) -> None:
        spec = self.robot_spec
        if spec.site(ATTACHMENT_SITE) is not None:
            raise ConfigurationError(
                f"robot {self.name!r} already has a site {ATTACHMENT_SITE!r}; give tool_frame "
                "only for robots without one"
            )
        found = self._spec_frame(frame)
        if isinstance(found, mujoco.MjsSite):
            found.parent.add_site(name=ATTACHMENT_SITE, pos=found.pos, quat=found.quat)
        elif found is not None:
            found.add_site(name=ATTACHMENT_SITE)
        else:
            names = [b.name for b in spec.bodies if b.name != "world"] + [
                s.name for s in spec.sites
            ]
            close = difflib.get_close_matches(frame, names, n=3)
            hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
            raise ConfigurationError(
                f"tool_frame {frame!r} is not a body or site of robot {self.name!r}{hint}; "
                f"bodies and sites are: {', '.join(map(repr, names))}"
            )

    @staticmethod
    def _build_pinocchio(xml: str) -> pin.Model:
        fd, name = tempfile.mkstemp(suffix=".xml", prefix="wbcf_")
        try:
            with os.fdopen(fd, "w") as handle:
                handle.write(xml)
            return pin.buildModelFromMJCF(name)
        except (ValueError, RuntimeError) as error:
            message = " ".join(str(error).split("message:")[-1].split())
            raise ConfigurationError(
                f"pinocchio cannot read the robot's description: {message}"
            ) from None
        finally:
            os.unlink(name)

    def _check_usable(self) -> None:
        """Raise one ConfigurationError naming what the controller's model cannot represent."""
        m, robot = self.robot_model, f"robot {self.name!r}"
        if m.njnt == 0:
            raise ConfigurationError(
                f"{robot} has no joints: nothing to control (a robot needs hinge or slide "
                "joints between its links)"
            )
        for j in range(m.njnt):
            kind = int(m.jnt_type[j])
            if kind == mujoco.mjtJoint.mjJNT_FREE:
                raise ConfigurationError(
                    f"{robot}: joint {m.joint(j).name!r} is a free joint (a floating base); "
                    "only fixed-base robots with hinge or slide joints are supported: weld the "
                    "base (remove the free joint) or mount it in a scene"
                )
            if kind == mujoco.mjtJoint.mjJNT_BALL:
                raise ConfigurationError(
                    f"{robot}: joint {m.joint(j).name!r} is a ball joint; only hinge and slide "
                    "joints are supported"
                )
        if m.ntendon:
            names = [m.tendon(t).name or f"#{t}" for t in range(m.ntendon)]
            raise ConfigurationError(
                f"{robot} has tendons {names}: coupled joints are not modelled by the "
                "controller (pinocchio has no tendons); remove them"
            )
        if m.neq:
            names = [m.equality(e).name or f"#{e}" for e in range(m.neq)]
            raise ConfigurationError(
                f"{robot} has equality constraints {names}: closed chains and coupled joints "
                "are not modelled by the controller; remove them"
            )
        joint_transmissions = {
            int(mujoco.mjtTrn.mjTRN_JOINT),
            int(mujoco.mjtTrn.mjTRN_JOINTINPARENT),
        }
        for a in range(m.nu):
            if int(m.actuator_trntype[a]) not in joint_transmissions:
                kind = mujoco.mjtTrn(int(m.actuator_trntype[a])).name.removeprefix("mjTRN_")
                raise ConfigurationError(
                    f"{robot}: actuator {m.actuator(a).name or f'#{a}'!r} drives a {kind.lower()}"
                    ", not one joint; each actuator must drive exactly one robot joint"
                )
        for b in range(m.nbody):
            if m.body_gravcomp[b] != 0:
                raise ConfigurationError(
                    f"{robot}: body {m.body(b).name!r} has gravcomp={m.body_gravcomp[b]:g}; "
                    "MuJoCo's gravity compensation is not modelled by the controller (which "
                    "compensates gravity itself): remove it"
                )
        numbers = {
            "body masses": m.body_mass,
            "body inertias": m.body_inertia,
            "body positions": m.body_pos,
            "body orientations": m.body_quat,
            "joint axes": m.jnt_axis,
            "joint positions": m.jnt_pos,
            "joint armature": m.dof_armature,
            "joint damping": m.dof_damping,
            "joint friction loss": m.dof_frictionloss,
            "joint stiffness": m.jnt_stiffness,
            "joint spring references": m.qpos_spring,
            "joint reference positions": m.qpos0,
            "actuator gains": m.actuator_gainprm,
            "actuator biases": m.actuator_biasprm,
            "actuator gears": m.actuator_gear,
        }
        for what, values in numbers.items():
            if not np.all(np.isfinite(values)):
                raise ConfigurationError(f"{robot}: {what} must be finite, got {values.tolist()}")
        for what, values in (
            ("joint armature", m.dof_armature),
            ("joint damping", m.dof_damping),
            ("joint friction loss", m.dof_frictionloss),
            ("joint stiffness", m.jnt_stiffness),
        ):
            if np.any(values < 0):
                raise ConfigurationError(f"{robot}: {what} must be >= 0, got {values.tolist()}")
        ranges = m.jnt_range[m.jnt_limited.astype(bool)]
        if not np.all(np.isfinite(ranges)) or np.any(ranges[:, 0] >= ranges[:, 1]):
            raise ConfigurationError(
                f"{robot}: joint ranges must be finite with lower < upper, got "
                f"{m.jnt_range.tolist()}"
            )
        data = mujoco.MjData(m)
        mujoco.mj_forward(m, data)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, data, M)
        eigenvalues = np.linalg.eigvalsh(M)
        if not eigenvalues[0] > 1e-9 * max(1.0, eigenvalues[-1]):
            weakest = self.joint_names[int(np.argmin(np.diag(M)))]
            raise ConfigurationError(
                f"{robot}: the mass matrix is singular at the reference configuration "
                f"(eigenvalues {eigenvalues[0]:.3g} to {eigenvalues[-1]:.3g}): a joint moves no "
                f"mass (the smallest diagonal is joint {weakest!r}'s); give its link an inertia "
                "or the joint an armature"
            )
        nonlinear = [
            m.joint(j).name
            for j in range(m.njnt)
            if np.any(m.jnt_stiffnesspoly[j]) or np.any(m.dof_dampingpoly[m.jnt_dofadr[j]])
        ]
        if nonlinear:
            raise ConfigurationError(
                f"{robot}: joints {nonlinear} have nonlinear springs or dampers "
                "(stiffnesspoly / dampingpoly), which the controller does not model"
            )

    def _build_controller_model(self) -> pin.Model:
        """pinocchio's model of the robot (+ rigid tool), read from :attr:`xml`, its sites
        placed as MuJoCo's, checked to have MuJoCo's joints, with the passive properties."""
        model = self._build_pinocchio(self.xml)
        _place_sites(model, self.robot_model)
        self._check_fixed_base(model)
        # pinocchio's crba / aba / computeMinverse add model.armature to the mass matrix; set
        # it from the compiled model so the two never differ (damping and friction are kept
        # for reference: no pinocchio algorithm applies them, Robot.update does).
        model.armature = self.passive.armature.copy()
        model.damping = self.passive.damping.copy()
        model.friction = self.passive.friction_loss.copy()
        return model

    def _check_fixed_base(self, model: pin.Model) -> None:
        m = self.robot_model
        if m.nq != model.nq or m.nv != model.nv:
            raise ConfigurationError(
                f"robot {self.name!r}: MuJoCo has nq={m.nq}, pinocchio nq={model.nq}"
            )
        for j in range(m.njnt):
            joint = model.joints[model.getJointId(self.joint_names[j])]
            if joint.idx_v != m.jnt_dofadr[j] or joint.idx_q != m.jnt_qposadr[j]:
                raise ConfigurationError(
                    f"robot {self.name!r}: joint {self.joint_names[j]!r} has another index in "
                    "pinocchio than in MuJoCo"
                )

    def _read_passive(self) -> JointPassive:
        m = self.robot_model
        dofs = m.jnt_dofadr
        passive = JointPassive(
            armature=m.dof_armature[dofs].copy(),
            damping=m.dof_damping[dofs].copy(),
            friction_loss=m.dof_frictionloss[dofs].copy(),
            stiffness=m.jnt_stiffness.copy(),
            spring_ref=m.qpos_spring[m.jnt_qposadr].copy(),
        )
        return passive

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
            j = m.actuator_trnid[a, 0]
            gear = abs(m.actuator_gear[a, 0])
            if m.actuator_forcelimited[a]:
                tau_max[j] = min(tau_max[j], gear * np.max(np.abs(m.actuator_forcerange[a])))
            motor = (
                m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
                and m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
            )
            if motor and m.actuator_ctrllimited[a]:  # a servo's ctrlrange is a position
                gain = abs(m.actuator_gainprm[a, 0])
                tau_max[j] = min(tau_max[j], gear * gain * np.max(np.abs(m.actuator_ctrlrange[a])))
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
        source = self.robot_spec if self._plant_robot_spec is None else self._plant_robot_spec
        robot_copy = mujoco.MjSpec.from_string(_mujoco_call(source.to_xml, f"robot {self.name!r}"))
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

    def frames(self, q: npt.ArrayLike | None = None) -> list[FrameInfo]:
        """The frames a task can name (sites, bodies, joints), placed at ``q``.

        Args:
            q: joint positions [rad or m]; default the file's reference ``qpos0``.
        """
        model = self.pin_model
        data = model.createData()
        q = self.robot_model.qpos0.copy() if q is None else np.asarray(q, dtype=float)
        pin.framesForwardKinematics(model, data, q)
        kinds = {
            pin.FrameType.OP_FRAME: "site",
            pin.FrameType.BODY: "body",
            pin.FrameType.JOINT: "joint",
            pin.FrameType.FIXED_JOINT: "fixed joint",
        }
        return [
            FrameInfo(frame.name, kinds.get(frame.type, str(frame.type)), data.oMf[i].translation)
            for i, frame in enumerate(model.frames)
            if frame.name not in ("universe", PINOCCHIO_MOUNT)
        ]

    def scene_geoms(self) -> list[GeomInfo]:
        """The scene's geoms and sites (not the robot's or the tool's), in the world frame,
        with the robot at its reference configuration."""
        plant = self.compile_plant()
        data = mujoco.MjData(plant)
        mujoco.mj_kinematics(plant, data)
        robot_bodies = {self.robot_model.body(b).name for b in range(1, self.robot_model.nbody)}
        out = []
        kinds = (
            ("geom", mujoco.mjtObj.mjOBJ_GEOM, plant.geom_bodyid, data.geom_xpos, plant.geom_size,
             plant.geom_type),
            ("site", mujoco.mjtObj.mjOBJ_SITE, plant.site_bodyid, data.site_xpos, plant.site_size,
             plant.site_type),
        )  # fmt: skip
        for kind, obj, body_of, position, size, shape in kinds:
            for i in range(len(body_of)):
                body = plant.body(int(body_of[i])).name
                if body in robot_bodies:
                    continue
                out.append(
                    GeomInfo(
                        name=mujoco.mj_id2name(plant, obj, i) or f"#{i}",
                        kind=kind,
                        shape=mujoco.mjtGeom(int(shape[i])).name.removeprefix("mjGEOM_").lower(),
                        body=body or "world",
                        position=position[i].copy(),
                        size=size[i].copy(),
                    )
                )
        return out

    @property
    def nq(self) -> int:
        return int(self.pin_model.nq)

    def __repr__(self) -> str:
        return f"Description({self.name!r}, joints={self.joint_names})"


#: The gravity of pinocchio's models (``pinocchio.Model().gravity``) [m/s²], which the
#: controller compensates: :class:`MujocoFrames` uses it, not the file's ``<option gravity>``.
PINOCCHIO_GRAVITY = (0.0, 0.0, -9.81)


class FramesUnknown(ConfigurationError):
    """A robot whose pinocchio frames :class:`MujocoFrames` does not derive (read them from
    pinocchio's model)."""


class MujocoFrames:
    """The frames of the controller's model, read from MuJoCo's compiled robot alone.

    What ``wbcf validate`` checks a file against without importing pinocchio: the names
    pinocchio's model gives its frames (the mount, then each body depth first: its joint's
    frame or, for a welded body, ``<body>_fixed``, the body, its sites; the sites on the world
    body last, as :func:`_place_sites` adds them), their placements, the translational
    Jacobian of their origins in world axes (pinocchio's ``LOCAL_WORLD_ALIGNED``) and the
    gravity torques (with :data:`PINOCCHIO_GRAVITY`). tests/test_startup.py checks that they
    equal pinocchio's on every shipped robot and tool and the frames of every application.

    Args:
        model: :attr:`Description.robot_model` (the robot and its rigid tool).

    Raises:
        FramesUnknown: a body with more than one joint, or a body, joint or site without a
            name (pinocchio names those its own way).
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        #: name -> (kind, MuJoCo id): "mount" (0), "body", "joint", "site"
        self._frames: dict[str, tuple[str, int]] = {}
        order: list[tuple[str, str, int]] = [(PINOCCHIO_MOUNT, "mount", 0)]
        sites_of: dict[int, list[int]] = {}
        for s in range(model.nsite):
            sites_of.setdefault(int(model.site_bodyid[s]), []).append(s)
        for b in range(1, model.nbody):
            joints = [j for j in range(model.njnt) if int(model.jnt_bodyid[j]) == b]
            if len(joints) > 1:
                raise FramesUnknown(f"body {model.body(b).name!r} has {len(joints)} joints")
            body = model.body(b).name
            if joints:
                order.append((model.joint(joints[0]).name, "joint", joints[0]))
            else:
                order.append((f"{body}_fixed", "body", b))
            order.append((body, "body", b))
            order.extend((model.site(s).name, "site", s) for s in sites_of.get(b, []))
        order.extend((model.site(s).name, "site", s) for s in sites_of.get(0, []))
        if any(not name for name, _, _ in order):
            raise FramesUnknown("a body, joint or site has no name")
        #: the frames' names, in pinocchio's order
        self.names = [name for name, _, _ in order]
        for name, kind, index in order:
            self._frames.setdefault(name, (kind, index))  # pinocchio's getFrameId: the first
        self._data = mujoco.MjData(model)
        self._q: npt.NDArray[np.float64] | None = None

    def _at(self, q: npt.ArrayLike) -> mujoco.MjData:
        q = np.asarray(q, dtype=float)
        if self._q is None or not np.array_equal(q, self._q):
            self._data.qpos[:] = q
            mujoco.mj_kinematics(self.model, self._data)
            mujoco.mj_comPos(self.model, self._data)
            self._q = q.copy()
        return self._data

    def _frame(self, name: str) -> tuple[str, int]:
        found = self._frames.get(name)
        if found is None:
            raise ConfigurationError(f"no frame {name!r}; frames: {self.names}")
        return found

    def placement(
        self, name: str, q: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The frame's rotation (3, 3) and position (3,) [m] in the world frame at q."""
        data, (kind, i) = self._at(q), self._frame(name)
        if kind == "mount":
            return np.eye(3), np.zeros(3)
        if kind == "site":
            return data.site_xmat[i].reshape(3, 3).copy(), data.site_xpos[i].copy()
        b = i if kind == "body" else int(self.model.jnt_bodyid[i])
        position = data.xanchor[i] if kind == "joint" else data.xpos[b]
        return data.xmat[b].reshape(3, 3).copy(), position.copy()

    def jacobian(self, name: str, q: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """The velocity of the frame's origin in world axes per joint velocity (3, nv)."""
        data, (kind, i) = self._at(q), self._frame(name)
        jacp = np.zeros((3, self.model.nv))
        if kind == "mount":
            return jacp
        body = {"site": self.model.site_bodyid, "joint": self.model.jnt_bodyid}
        b = i if kind == "body" else int(body[kind][i])
        mujoco.mj_jac(self.model, data, jacp, None, self.placement(name, q)[1], b)
        return jacp

    def gravity(self, q: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """The joint torques that hold the robot still against gravity at q (pinocchio's
        ``computeGeneralizedGravity``) [N·m or N]."""
        data, m = self._at(q), self.model
        weight = np.asarray(PINOCCHIO_GRAVITY)
        jacp, torque = np.zeros((3, m.nv)), np.zeros(m.nv)
        for b in range(1, m.nbody):
            mujoco.mj_jacBodyCom(m, data, jacp, None, b)
            torque -= m.body_mass[b] * (jacp.T @ weight)
        return torque


__all__ = [
    "Description",
    "FrameInfo",
    "FramesUnknown",
    "GeomInfo",
    "JointLimits",
    "JointPassive",
    "MujocoFrames",
]
