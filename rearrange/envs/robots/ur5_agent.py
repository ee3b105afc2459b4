"""ManiSkill agent ``ur5``: example-robot-data's UR5 with our parallel-jaw gripper on its flange.

Importing this module registers the agent. Its URDF is generated once into the cache directory
(``$REARRANGE_CACHE/robots``, default ``~/.cache/rearrange/robots``): the package's
``ur5_robot.urdf`` with its ``package://`` mesh URIs resolved to the installed package, its ROS-only
parts (Gazebo, transmissions, the zero-mass helper frames) dropped, and the gripper (``ur5.GRIPPER``)
appended at the flange.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import xml.etree.ElementTree as ET
from copy import deepcopy
from pathlib import Path

import numpy as np
import sapien
from mani_skill.agents.base_agent import BaseAgent, Keyframe
from mani_skill.agents.controllers import (
    PDEEPoseControllerConfig,
    PDJointPosControllerConfig,
    PDJointPosMimicControllerConfig,
)
from mani_skill.agents.registration import register_agent
from mani_skill.utils import sapien_utils

from ..cache import cache_dir, write_once
from .ur5 import ARM_JOINTS, GRIPPER, UR5

DISTRIBUTION = "example-robot-data"
DESCRIPTION_DIR = "cmeel.prefix/share/example-robot-data/robots/ur_description"
PACKAGE_URI = "package://example-robot-data/robots/ur_description/"
DROPPED_LINKS = {"world", "base", "ee_link", "tool0"}  # ROS frames; zero mass upsets PhysX
FLANGE_JOINT = "wrist_3_link-tool0_fixed_joint"  # where the package puts tool0; the palm goes there
TCP_LINK = "gripper_tcp"
FINGER_JOINTS = ("left_finger_joint", "right_finger_joint")
FINGER_LINKS = ("left_finger", "right_finger")

# Drives. The arm's force limits are the UR5's rated joint torques (150 Nm base/shoulder/elbow,
# 28 Nm wrists); ManiSkill cancels gravity on the robot's links, so stiffness only has to track.
ARM_STIFFNESS = 4e3
ARM_DAMPING = 4e2
ARM_FORCE_LIMIT = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
# A gentle squeeze, 2-5 N per finger (25 times what friction needs to hold a 60 g object): rigid
# box pads squeezing harder sink into the object, and PhysX's penetration correction then spun it
# by up to 14 degrees when the fingers let go. Proportional, not force-limited, so that the two
# fingers push equally and centre the object between them.
GRIPPER_STIFFNESS = 100.0
GRIPPER_DAMPING = 6.0  # overdamped: closes in ~0.15 s without bouncing
GRIPPER_FORCE_LIMIT = 10.0
GRIPPER_SQUEEZE = -0.01  # closed target 1 cm past the joint limit, so thin objects are squeezed too


def description_dir() -> Path:
    """The installed example-robot-data UR description (urdf/, meshes/)."""
    try:
        distribution = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError as error:
        raise ModuleNotFoundError(
            f"robot='ur5' needs the {DISTRIBUTION} package (the UR5's URDF and "
            f"meshes): pip install {DISTRIBUTION}==6.0.0"
        ) from error
    return Path(distribution.locate_file(DESCRIPTION_DIR))


def _box_inertia(mass: float, half: tuple[float, float, float]) -> dict[str, str]:
    x, y, z = (2 * h for h in half)
    return dict(
        ixx=f"{mass * (y * y + z * z) / 12:.8f}",
        iyy=f"{mass * (x * x + z * z) / 12:.8f}",
        izz=f"{mass * (x * x + y * y) / 12:.8f}",
        ixy="0",
        ixz="0",
        iyz="0",
    )


def _xyz(v) -> str:
    return " ".join(f"{float(c):.6f}" for c in v)


def _box_link(robot: ET.Element, name: str, centre, half, mass: float, rgba: str):
    link = ET.SubElement(robot, "link", name=name)
    for tag in ("visual", "collision"):
        element = ET.SubElement(link, tag)
        ET.SubElement(element, "origin", xyz=_xyz(centre), rpy="0 0 0")
        ET.SubElement(ET.SubElement(element, "geometry"), "box", size=_xyz(2 * np.asarray(half)))
        if tag == "visual":
            ET.SubElement(ET.SubElement(element, "material", name=f"{name}_colour"), "color", rgba=rgba)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=_xyz(centre), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{mass}")
    ET.SubElement(inertial, "inertia", **_box_inertia(mass, half))


def _joint(robot: ET.Element, name: str, kind: str, parent: str, child: str, xyz, rpy="0 0 0"):
    joint = ET.SubElement(robot, "joint", name=name, type=kind)
    ET.SubElement(joint, "origin", xyz=_xyz(xyz), rpy=rpy)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    return joint


def _add_gripper(robot: ET.Element, flange: ET.Element):
    """Palm on the flange, two fingers sliding along the flange's y axis, a TCP link between them.
    ``flange`` is the package's ``tool0`` joint origin (z out of the flange); the palm hangs off
    wrist 3 there directly, so the two touching bodies are parent and child and never collide."""
    g = GRIPPER
    _box_link(robot, "gripper_palm", (0, 0, g.palm_half_size[2]), g.palm_half_size, g.palm_mass, "0.15 0.15 0.15 1")
    palm = _joint(robot, "palm_joint", "fixed", "wrist_3_link", "gripper_palm", (0, 0, 0))
    palm.find("origin").attrib.update(flange.attrib)
    fh = g.finger_half_size
    for link, joint, side in zip(FINGER_LINKS, FINGER_JOINTS, (1, -1)):
        # joint value = the finger's inner face distance from the centre line (0 closed, travel open)
        _box_link(robot, link, (0, side * fh[1], fh[2]), fh, g.finger_mass, "0.75 0.75 0.75 1")
        j = _joint(robot, joint, "prismatic", "gripper_palm", link, (0, 0, g.finger_base))
        ET.SubElement(j, "axis", xyz=f"0 {side} 0")
        ET.SubElement(j, "limit", lower="0", upper=f"{g.finger_travel}", effort="100", velocity="0.2")
    ET.SubElement(robot, "link", name=TCP_LINK)
    _joint(robot, "tcp_joint", "fixed", "gripper_palm", TCP_LINK, (0, 0, g.tcp_offset))


def ur5_urdf_text() -> str:
    """The merged UR5 + gripper URDF, mesh paths absolute."""
    root = description_dir()
    robot = ET.parse(root / "urdf" / "ur5_robot.urdf").getroot()
    flange = robot.find(f"joint[@name='{FLANGE_JOINT}']/origin")
    for element in list(robot):
        dropped_link = element.tag == "link" and element.get("name") in DROPPED_LINKS
        dropped_joint = element.tag == "joint" and DROPPED_LINKS & {
            element.find("parent").get("link"),
            element.find("child").get("link"),
        }
        if element.tag in ("gazebo", "transmission") or dropped_link or dropped_joint:
            robot.remove(element)
    for mesh in robot.iter("mesh"):
        mesh.set("filename", str(root / mesh.get("filename").removeprefix(PACKAGE_URI)))
    _add_gripper(robot, flange)
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode")


@functools.cache
def ur5_urdf_path() -> str:
    """Write the merged URDF (once per content: the name is its hash) and return its path."""
    text = ur5_urdf_text()
    return str(
        write_once(cache_dir("robots") / f"ur5_gripper_{hashlib.sha1(text.encode()).hexdigest()[:12]}.urdf", text)
    )


@register_agent()
class UR5Gripper(BaseAgent):
    uid = UR5.agent_uid
    urdf_config = dict(  # high-friction fingers
        _materials=dict(
            gripper=dict(static_friction=GRIPPER.pad_friction, dynamic_friction=GRIPPER.pad_friction, restitution=0.0)
        ),
        link={name: dict(material="gripper") for name in FINGER_LINKS},
    )
    # The arm moves top-down above the table and never folds into itself; its stock collision meshes
    # overlap at the joints, so self-collision would only add spurious contacts.
    disable_self_collisions = True
    keyframes = dict(rest=Keyframe(qpos=np.asarray(UR5.rest_qpos), pose=sapien.Pose()))
    arm_joint_names = list(ARM_JOINTS)
    gripper_joint_names = list(FINGER_JOINTS)
    ee_link_name = TCP_LINK

    @property
    def urdf_path(self) -> str:
        return ur5_urdf_path()

    @property
    def _controller_configs(self):
        arm_joint_pos = PDJointPosControllerConfig(
            self.arm_joint_names,
            lower=None,
            upper=None,
            stiffness=ARM_STIFFNESS,
            damping=ARM_DAMPING,
            force_limit=ARM_FORCE_LIMIT,
            normalize_action=False,
        )
        # absolute TCP pose in the base frame, as the primitives command it
        arm_ee_pose = PDEEPoseControllerConfig(
            self.arm_joint_names,
            pos_lower=-2.0,
            pos_upper=2.0,
            stiffness=ARM_STIFFNESS,
            damping=ARM_DAMPING,
            force_limit=ARM_FORCE_LIMIT,
            ee_link=TCP_LINK,
            urdf_path=self.urdf_path,
            use_delta=False,
            normalize_action=False,
            frame="root_translation:root_aligned_body_rotation",
        )
        # one normalised command in [-1, 1] for both fingers
        gripper = PDJointPosMimicControllerConfig(
            self.gripper_joint_names,
            lower=GRIPPER_SQUEEZE,
            upper=GRIPPER.finger_travel,
            stiffness=GRIPPER_STIFFNESS,
            damping=GRIPPER_DAMPING,
            force_limit=GRIPPER_FORCE_LIMIT,
            mimic={FINGER_JOINTS[1]: {"joint": FINGER_JOINTS[0]}},
        )
        return deepcopy(
            dict(
                pd_ee_pose=dict(arm=arm_ee_pose, gripper=gripper), pd_joint_pos=dict(arm=arm_joint_pos, gripper=gripper)
            )
        )

    def _after_init(self):
        self.tcp = sapien_utils.get_obj_by_name(self.robot.get_links(), TCP_LINK)
        self.finger1_link, self.finger2_link = (
            sapien_utils.get_obj_by_name(self.robot.get_links(), name) for name in FINGER_LINKS
        )
