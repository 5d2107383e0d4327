"""Where a recording logs what: the Rerun entity paths, shared by the logging
(collect/recording.py) and the viewer's default layout (collect/blueprint.py).

Entity tree (timelines `step`, a sequence, and `sim_time`, a duration in seconds):

    world                     right-handed, z up (static)
    world/camera              Transform3D: head camera pose, camera -> world
    world/camera/image        Pinhole (OpenGL axes: RUB), so the 3-D view draws the frustum
    world/camera/image/rgb    EncodedImage: JPEG of the stored noise-free render (a view only)
    world/camera/image/depth  EncodedDepthImage: the stored noise-free 16-bit PNG, millimetres
    world/camera/image/tags   LineStrips2D: detected tag outlines
    world/robot/base          Boxes3D + world/robot/heading Arrows3D
    world/robot/hands         Points3D (left, right)
    world/robot/wrist_force   Arrows3D: observed wrist forces at the wrist sites
    world/object              Boxes3D: the cube
    wrench/{left,right}/{force,torque}   Scalars (x, y, z): every sample on `sim_time` only;
                              on `step` one sample per action (>= 0), the one of largest norm
    log/actions               TextLog: action, rho, aspect_before -> aspect_after
    log/transition            TextDocument: the latest transition
    log/aspect                TextDocument: the current aspect's out-edges (n, mean, value)
    atg                       GraphNodes (laid out around the cube) + GraphEdges, every step
    atg_drawn/{nodes,edges,loops}   the same graph as Points2D, Arrows2D and LineStrips2D:
                              width from the count, colour from the value (GraphEdges have neither)
    values/q                  EncodedImage: f(s, a, s') as in the paper's Fig. 2, every step
"""

from __future__ import annotations

WORLD = "world"
CAMERA = "world/camera"
IMAGE = "world/camera/image"
RGB = "world/camera/image/rgb"
DEPTH = "world/camera/image/depth"
TAGS = "world/camera/image/tags"
BASE = "world/robot/base"
HEADING = "world/robot/heading"
HANDS = "world/robot/hands"
WRIST_FORCE = "world/robot/wrist_force"
OBJECT = "world/object"
WRENCH = "wrench"
ACTION_LOG = "log/actions"
TRANSITION = "log/transition"
ASPECT = "log/aspect"
ATG = "atg"
ATG_DRAWN = "atg_drawn"
Q_VALUES = "values/q"
HANDS_ORDER = ("left", "right")
WRENCH_KINDS = (("force", ("fx", "fy", "fz"), "N"), ("torque", ("tx", "ty", "tz"), "N·m"))
