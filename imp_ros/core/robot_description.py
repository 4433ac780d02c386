"""The robot as both simulators and the controller see it: the UR5 of example-robot-data plus a probe tool.

The UR5 URDF has no tool. The e-skin task needs one that can touch objects a few centimetres
above the table, so a cylindrical probe (``tool`` link) is appended to ``tool0`` along its z axis;
its tip is the frame ``tool_tip``. PyBullet and Pinocchio load the same generated text, so their
models cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass
import re
from pathlib import Path

from imp_ros import paths

_MASSLESS = '<inertial><mass value="1e-9"/><inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/></inertial>'
_LINK = re.compile(r'<link name="([^"]+)"\s*(/>|>(.*?)</link>)', re.S)

TOOL_TIP_FRAME = "tool_tip"
JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)


@dataclass(frozen=True)
class ToolSpec:
    """Probe tool: a solid cylinder on the flange.

    length: m, from the flange (tool0) to the tip, along tool0's z axis.
    radius: m.
    mass: kg.
    """

    length: float = 0.12
    radius: float = 0.02
    mass: float = 0.2


def _tool_links(tool: ToolSpec) -> str:
    """URDF text of the probe link, its fixed joint to tool0 and the tip frame."""
    half = tool.length / 2.0
    ixx = tool.mass * (3.0 * tool.radius**2 + tool.length**2) / 12.0
    izz = tool.mass * tool.radius**2 / 2.0
    cylinder = f'<cylinder radius="{tool.radius}" length="{tool.length}"/>'
    return f"""
  <link name="tool">
    <inertial>
      <mass value="{tool.mass}"/>
      <origin xyz="0 0 {half}" rpy="0 0 0"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{ixx}" iyz="0" izz="{izz}"/>
    </inertial>
    <visual><origin xyz="0 0 {half}" rpy="0 0 0"/><geometry>{cylinder}</geometry></visual>
    <collision><origin xyz="0 0 {half}" rpy="0 0 0"/><geometry>{cylinder}</geometry></collision>
  </link>
  <joint name="tool0-tool_fixed_joint" type="fixed">
    <parent link="tool0"/><child link="tool"/><origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="{TOOL_TIP_FRAME}"/>
  <joint name="tool-tool_tip_fixed_joint" type="fixed">
    <parent link="tool"/><child link="{TOOL_TIP_FRAME}"/><origin xyz="0 0 {tool.length}" rpy="0 0 0"/>
  </joint>
"""


def _with_explicit_inertia(match: re.Match[str]) -> str:
    """A link without <inertial> gets a negligible one: PyBullet would give it 1 kg, Pinocchio 0."""
    name, body = match.group(1), match.group(3) or ""
    if "<inertial>" in body:
        return match.group(0)
    return f'<link name="{name}">{body}{_MASSLESS}</link>'


def robot_urdf_text(tool: ToolSpec) -> str:
    """The UR5 URDF with mesh paths made absolute, explicit inertia everywhere and the probe tool appended."""
    source = paths.ur5_urdf_path().read_text()
    share = paths.robot_package_dirs()[0]
    text = source.replace("package://", f"{share}/")
    closing = text.rindex("</robot>")
    text = text[:closing] + _tool_links(tool) + text[closing:]
    return _LINK.sub(_with_explicit_inertia, text)


def write_robot_urdf(tool: ToolSpec, folder: Path) -> Path:
    """Write the generated URDF into ``folder`` (for loaders that want a file) and return its path."""
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / "ur5_probe.urdf"
    target.write_text(robot_urdf_text(tool))
    return target
