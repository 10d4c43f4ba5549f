"""What the viewer draws, as triangle meshes in their parent's frame: the robot per link, the human per capsule.

The robot: its URDF's visual meshes through Pinocchio (`buildGeomFromUrdf`, loaded by coal) where the description
has them and the files are found (example-robot-data's panda, ur, …), else its link capsules
(`mpc_mass.model.link_capsules`). Every mesh belongs to a Pinocchio link (a BODY frame) and is expressed in that frame,
so a posture places a link with one frame placement. The human: `HumanBody`'s capsules in its body frame, coloured
by ISO/TS 15066 body region.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.human import REGIONS, HumanBody
from mpc_mass.model.link_capsules import LinkCapsules
from mpc_mass.model.robots import Robot, example_robot_data_dir

# one colour per ISO/TS 15066 body region (tab20 without its greys), RGB 0-255
_REGION_RGB = (
    (31, 119, 180), (174, 199, 232), (255, 127, 14), (255, 187, 120), (44, 160, 44), (152, 223, 138),
    (214, 39, 40), (255, 152, 150), (148, 103, 189), (197, 176, 213), (140, 86, 75), (227, 119, 194),
)
ROBOT_RGB = (235, 140, 40)
GHOST_RGB = (150, 150, 150)


def region_color(region: str) -> tuple[int, int, int]:
    """Return the RGB (0-255) of an ISO/TS 15066 body region."""
    if region not in REGIONS:
        raise ValueError(f"unknown body region {region!r}; valid: {', '.join(REGIONS)}")
    return _REGION_RGB[REGIONS.index(region) % len(_REGION_RGB)]


@dataclass(frozen=True, eq=False)
class Part:
    """A triangle mesh: vertices (V, 3) m and faces (F, 3), in its parent's frame; RGB colour 0-255."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    color: tuple[int, int, int]
    region: str = ""


def capsule_mesh(p0: np.ndarray, p1: np.ndarray, radius: float, sections: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Return (vertices, faces) of the capsule of `radius` (m) around segment p0-p1 (m), in p0's frame."""
    import trimesh  # a dependency of viser

    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    mesh = (trimesh.creation.capsule(height=length, radius=radius, count=[sections, sections]) if length > 1e-9
            else trimesh.creation.icosphere(subdivisions=2, radius=radius))
    rotation = np.eye(3)
    if length > 1e-9:  # trimesh's capsule runs along z, centred at the origin
        z = axis / length
        rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), z).matrix()
    vertices = mesh.vertices @ rotation.T + 0.5 * (p0 + p1)
    return np.asarray(vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.uint32)


def link_names(robot: Robot) -> tuple[str, ...]:
    """Return the robot's links: Pinocchio's BODY frames, in model order."""
    return tuple(f.name for f in robot.model.frames if f.type == pin.FrameType.BODY)


def link_frame_ids(robot: Robot) -> tuple[int, ...]:
    """Return the frame ids of `link_names(robot)`."""
    return tuple(i for i, f in enumerate(robot.model.frames) if f.type == pin.FrameType.BODY)


def _bvh_mesh(geometry) -> tuple[np.ndarray, np.ndarray] | None:
    """Return (vertices, faces) of a coal BVH mesh, or None for another shape."""
    if not hasattr(geometry, "tri_indices") or not geometry.num_tris:
        return None
    vertices = np.asarray(geometry.vertices(), dtype=np.float32)
    faces = np.empty((geometry.num_tris, 3), dtype=np.uint32)
    for i in range(geometry.num_tris):
        t = geometry.tri_indices(i)
        faces[i] = t[0], t[1], t[2]
    return vertices, faces


def visual_parts(robot: Robot) -> dict[str, list[Part]] | None:
    """Return the robot's URDF visual meshes per link in the link's frame (m), or None when it has none."""
    if robot.urdf_path is None or "<mesh" not in robot.urdf_path.read_text():
        return None
    erd = example_robot_data_dir()
    dirs = [str(robot.urdf_path.parent), str(erd), str(erd.parent), str(erd.parent.parent)]  # package:// roots
    try:
        geom = pin.buildGeomFromUrdf(robot.model, str(robot.urdf_path), pin.GeometryType.VISUAL, package_dirs=dirs)
    except (RuntimeError, ValueError):  # mesh files not found: fall back to capsules
        return None
    model = robot.model
    parts: dict[str, list[Part]] = {}
    for obj in geom.geometryObjects:
        mesh = _bvh_mesh(obj.geometry)
        if mesh is None:
            continue
        frame = model.frames[obj.parentFrame]
        if frame.type != pin.FrameType.BODY or frame.parentJoint != obj.parentJoint:
            continue
        f_M_g = frame.placement.inverse() * obj.placement  # the mesh in its link's frame
        vertices = (mesh[0] * obj.meshScale) @ f_M_g.rotation.T + f_M_g.translation
        rgb = tuple(int(round(255 * c)) for c in obj.meshColor[:3])
        color = ROBOT_RGB if obj.meshColor[3] == 0 else rgb
        parts.setdefault(frame.name, []).append(Part(obj.name, vertices.astype(np.float32), mesh[1], color))
    return parts or None


def capsule_parts(robot: Robot) -> dict[str, list[Part]]:
    """Return the robot's link capsules per link, in the link's frame (m)."""
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, robot.q_home)
    body_of_joint = {}
    for fid in link_frame_ids(robot):
        body_of_joint.setdefault(model.frames[fid].parentJoint, fid)
    parts: dict[str, list[Part]] = {}
    for k, seg in enumerate(LinkCapsules(robot).segments):
        fid = body_of_joint[model.frames[seg.start_frame].parentJoint]
        o_M_f = data.oMf[fid]
        p0 = o_M_f.actInv(data.oMf[seg.start_frame].translation)
        p1 = o_M_f.actInv(data.oMf[seg.end_frame].translation)
        vertices, faces = capsule_mesh(p0, p1, seg.radius)
        parts.setdefault(model.frames[fid].name, []).append(Part(f"capsule_{k}", vertices, faces, ROBOT_RGB))
    return parts


@functools.lru_cache(maxsize=8)
def _cached_parts(robot: Robot) -> tuple[dict[str, list[Part]], str]:
    visual = visual_parts(robot)
    return (visual, "meshes") if visual is not None else (capsule_parts(robot), "capsules")


def robot_parts(robot: Robot) -> tuple[dict[str, list[Part]], str]:
    """Return the robot's meshes per link (link frame, m) and what they are: "meshes" or "capsules"."""
    return _cached_parts(robot)


def human_parts(body: HumanBody) -> list[Part]:
    """Return the human's capsules as meshes in its body frame (m), named by capsule, coloured by body region."""
    return [Part(c.name, *capsule_mesh(c.p0, c.p1, c.radius), region_color(c.region), c.region)
            for c in body.capsules]


def link_placements(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Return the world placements of the links at configuration q (nq): (L, 7) as position xyz, quaternion wxyz."""
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, q)
    out = np.empty((len(link_frame_ids(robot)), 7))
    for k, fid in enumerate(link_frame_ids(robot)):
        m = data.oMf[fid]
        quat = pin.Quaternion(m.rotation)
        out[k] = (*m.translation, quat.w, quat.x, quat.y, quat.z)
    return out


def ee_positions(robot: Robot, q_rows: np.ndarray) -> np.ndarray:
    """Return the end-effector frame's world position (T, 3) m for each configuration row of q_rows (T, nq)."""
    model, data = robot.model, robot.model.createData()
    out = np.empty((len(q_rows), 3))
    for k, q in enumerate(q_rows):
        pin.framesForwardKinematics(model, data, q)
        out[k] = data.oMf[robot.ee_frame_id].translation
    return out


__all__ = ["GHOST_RGB", "Part", "ROBOT_RGB", "capsule_mesh", "capsule_parts", "ee_positions", "human_parts",
           "link_frame_ids", "link_names", "link_placements", "region_color", "robot_parts", "visual_parts"]
