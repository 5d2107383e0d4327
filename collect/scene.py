"""The MJCF scene: a simplified uBot-6 and one catalogue object, tags generated at build time.

The object is an `atglab.objects.ObjectSpec` (a box with tags on some faces); the default, the
ARcube, has tag `k` on face `k`: 0 +x, 1 +y, 2 -x, 3 -y, 4 top, 5 bottom (object frame). The body
keeps the name `cube` whatever the object, so the world and the logs address it the same way.
"""

from __future__ import annotations

import math

import cv2
import mujoco
import numpy as np

from atglab.objects import DEFAULT_OBJECT, ObjectSpec, get_object
from collect.config import WorldConfig

# The ARcube's layout, tag id -> face normal (tests and the perception benchmark build on it).
TAG_FACES: dict[int, tuple[float, float, float]] = get_object(DEFAULT_OBJECT).tag_normals()
TAG_DICTIONARY = cv2.aruco.DICT_APRILTAG_36h11
TAG_TEXTURE_PX = 256

# Robot geometry (base frame: x forward, y left, z up). Shared with the controllers.
BASE_RADIUS = 0.20
SHOULDER_OFFSET = (0.05, 0.22, 0.50)  # left shoulder; the right one mirrors y
UPPER_ARM = 0.36
FOREARM = 0.36
HAND_RADIUS = 0.04
HEAD_OFFSET_X = 0.05
ARM_JOINTS = ("shoulder_yaw", "shoulder_pitch", "elbow")
HANDS = ("left", "right")


def _tag_axes(normal: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Quad x (right) and y (up) axes so a viewer facing the face sees the tag upright."""
    n = np.asarray(normal)
    if abs(n[2]) > 0.5:
        y = np.array([1.0, 0.0, 0.0])
        return np.cross(y, n), y
    z = np.array([0.0, 0.0, 1.0])
    return np.cross(-n, z), z


def tag_image(tag_id: int, pixels: int = TAG_TEXTURE_PX) -> np.ndarray:
    """The black-bordered 36h11 marker `tag_id` as an RGB image, generated (never committed)."""
    dictionary = cv2.aruco.getPredefinedDictionary(TAG_DICTIONARY)
    cells = dictionary.markerSize + 2
    marker = cv2.aruco.generateImageMarker(dictionary, tag_id, cells, borderBits=1)
    marker = cv2.resize(marker, (pixels, pixels), interpolation=cv2.INTER_NEAREST)
    return np.repeat(marker[:, :, None], 3, axis=2)


def _arm_xml(side: str, sign: int) -> str:
    sx, sy, sz = SHOULDER_OFFSET
    return f"""
      <body name="{side}_shoulder" pos="{sx} {sign * sy} {sz}" gravcomp="1">
        <joint name="{side}_shoulder_yaw" type="hinge" axis="0 0 1" range="-1.4 1.4" damping="2"/>
        <geom type="sphere" size="0.05" rgba=".3 .3 .35 1" contype="0" conaffinity="0" mass="0.3"/>
        <body name="{side}_upper" gravcomp="1">
          <joint name="{side}_shoulder_pitch" type="hinge" axis="0 1 0" range="-1.7 1.7"
                 damping="2"/>
          <geom type="capsule" fromto="0 0 0 {UPPER_ARM} 0 0" size="0.03" rgba=".75 .75 .8 1"
                contype="0" conaffinity="0" mass="0.5"/>
          <body name="{side}_fore" pos="{UPPER_ARM} 0 0" gravcomp="1">
            <joint name="{side}_elbow" type="hinge" axis="0 1 0" range="-2.6 0.2" damping="2"/>
            <geom type="capsule" fromto="0 0 0 {FOREARM} 0 0" size="0.025" rgba=".75 .75 .8 1"
                  contype="0" conaffinity="0" mass="0.4"/>
            <body name="{side}_hand" pos="{FOREARM} 0 0" gravcomp="1">
              <geom name="{side}_hand" type="sphere" size="{HAND_RADIUS}" rgba=".9 .5 .2 1"
                    contype="2" conaffinity="2" friction="1.5 0.02 0.001" mass="0.1"
                    condim="4"/>
              <site name="{side}_wrist" size="0.01"/>
            </body>
          </body>
        </body>
      </body>"""


def scene_xml(cfg: WorldConfig, obj: ObjectSpec) -> str:
    cam = cfg.camera
    half = cfg.cube.size / 2  # the robot's prior: its initial camera tilt
    hz = obj.half[2]
    tag_half = cfg.cube.tag_size / 2
    shadows = "true" if cam.shadows else "false"
    head_z = cam.height_m
    arms = _arm_xml("left", 1) + _arm_xml("right", -1)
    tilt = math.atan2(head_z - half, cfg.control.orbit_radius)
    return f"""
<mujoco model="atg_world">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{cfg.control.timestep}" integrator="implicitfast" cone="elliptic"/>
  <visual>
    <global offwidth="{cam.width}" offheight="{cam.height}"/>
    <headlight ambient=".45 .45 .45" diffuse=".45 .45 .45" specular="0 0 0"/>
    <quality shadowsize="{2048 if cam.shadows else 0}"/>
  </visual>
  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1=".55 .57 .6" rgb2=".45 .47 .5"
             width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="8 8"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1=".75 .8 .9" rgb2=".35 .4 .5"
             width="64" height="64"/>
    <mesh name="tag_quad" vertex="-1 -1 0  1 -1 0  1 1 0  -1 1 0" face="0 1 2  0 2 3"
          texcoord="0 1  1 1  1 0  0 0" scale="{tag_half} {tag_half} 1" inertia="shell"/>
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 4" dir="-0.3 -0.2 -1" castshadow="{shadows}"
           diffuse=".5 .5 .5"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor" contype="1"
          conaffinity="1"/>
    <camera name="overview" pos="0.2 -1.9 2.4" mode="targetbody" target="cube" fovy="50"/>
    <body name="base">
      <joint name="base_x" type="slide" axis="1 0 0" damping="5"/>
      <joint name="base_y" type="slide" axis="0 1 0" damping="5"/>
      <joint name="base_yaw" type="hinge" axis="0 0 1" damping="2"/>
      <geom name="chassis" type="cylinder" size="{BASE_RADIUS} 0.08" pos="0 0 0.1"
            rgba=".2 .25 .3 1" contype="2" conaffinity="2" mass="15"/>
      <geom name="torso" type="box" size="0.07 0.13 0.31" pos="0 0 0.5" rgba=".8 .8 .85 1"
            contype="0" conaffinity="0" mass="3"/>
      <body name="head" pos="{HEAD_OFFSET_X} 0 {head_z}" gravcomp="1">
        <joint name="head_pitch" type="hinge" axis="0 1 0" range="-0.3 1.4" damping="1"/>
        <geom type="box" size="0.04 0.09 0.03" rgba=".15 .15 .15 1" contype="0" conaffinity="0"
              mass="0.3"/>
        <camera name="head" pos="0.045 0 0" xyaxes="0 -1 0 0 0 1" fovy="{cam.fovy_deg}"/>
      </body>{arms}
    </body>
    {_object_xml(cfg, obj)}
  </worldbody>
  <actuator>
    <velocity name="base_x" joint="base_x" kv="400" forcerange="-2000 2000"/>
    <velocity name="base_y" joint="base_y" kv="400" forcerange="-2000 2000"/>
    <velocity name="base_yaw" joint="base_yaw" kv="60" forcerange="-500 500"/>
    <position name="head_pitch" joint="head_pitch" kp="40" kv="2" ctrlrange="-0.3 1.4"/>
    {_arm_actuators()}
  </actuator>
  <sensor>
    <force name="left_force" site="left_wrist"/>
    <torque name="left_torque" site="left_wrist"/>
    <force name="right_force" site="right_wrist"/>
    <torque name="right_torque" site="right_wrist"/>
  </sensor>
  <keyframe>
    <key name="home" qpos="{_home_qpos(cfg, tilt, hz)}"/>
  </keyframe>
</mujoco>
"""


def _object_xml(cfg: WorldConfig, obj: ObjectSpec) -> str:
    """The object's free body: its box, and a flat tag on each tagged face."""
    hx, hy, hz = obj.half
    tags = []
    for tag_id, normal in obj.tag_normals().items():
        x_axis, y_axis = _tag_axes(normal)
        pos = np.asarray(normal) * (np.asarray(obj.half) + 0.0005)
        tags.append(
            f'<geom name="tag{tag_id}" type="mesh" mesh="tag_quad" material="tag{tag_id}" '
            f'pos="{pos[0]:g} {pos[1]:g} {pos[2]:g}" '
            f'xyaxes="{x_axis[0]:g} {x_axis[1]:g} {x_axis[2]:g} {y_axis[0]:g} {y_axis[1]:g} '
            f'{y_axis[2]:g}" contype="0" conaffinity="0" mass="0" group="1"/>'
        )
    return f"""<body name="cube" pos="{cfg.cube.distance} 0 {hz}">
      <freejoint name="cube"/>
      <geom name="cube" type="box" size="{hx} {hy} {hz}" rgba=".97 .97 .97 1"
            mass="{obj.mass}" friction="{obj.friction} 0.02 0.001" contype="3"
            conaffinity="3" condim="4"/>
      {" ".join(tags)}
    </body>"""


# Tucked arm pose: upper arm down and out, forearm forward, clear of the cube while orbiting.
ARM_HOME = (0.25, 1.35, -1.45)


def _arm_actuators() -> str:
    lines = []
    for side in HANDS:
        for joint in ARM_JOINTS:
            lines.append(
                f'<position name="{side}_{joint}" joint="{side}_{joint}" kp="400" kv="20" '
                f'forcerange="-60 60"/>'
            )
    return "\n    ".join(lines)


def _home_qpos(cfg: WorldConfig, tilt: float, half: float) -> str:
    left = ARM_HOME
    right = (-ARM_HOME[0], ARM_HOME[1], ARM_HOME[2])
    values = [0.0, 0.0, 0.0, tilt, *left, *right, cfg.cube.distance, 0.0, half, 1.0, 0.0, 0.0, 0.0]
    return " ".join(f"{v:.9g}" for v in values)


def build_model(cfg: WorldConfig, obj: ObjectSpec) -> mujoco.MjModel:
    """Compile the scene around `obj`, attaching the generated tag textures through MjSpec."""
    spec = mujoco.MjSpec.from_string(scene_xml(cfg, obj))
    for tag_id in obj.tag_normals():
        image = tag_image(tag_id)
        texture = spec.add_texture(
            name=f"tag{tag_id}",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            width=image.shape[1],
            height=image.shape[0],
            nchannel=3,
        )
        texture.data = image.tobytes()
        material = spec.add_material(name=f"tag{tag_id}")
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"tag{tag_id}"
    return spec.compile()
