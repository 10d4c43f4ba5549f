"""Random URDF trees for the tests: every joint type a fixed-base arm's URDF produces, and branches."""

from __future__ import annotations

import numpy as np

JOINT_KINDS = ("revolute", "continuous", "prismatic", "fixed")


def _axis(rng: np.random.Generator, aligned: bool) -> np.ndarray:
    if aligned:
        a = np.zeros(3)
        a[rng.integers(3)] = rng.choice([-1.0, 1.0])
        return a
    a = rng.normal(size=3)
    return a / np.linalg.norm(a)


def _inertia(rng: np.random.Generator) -> tuple[float, np.ndarray]:
    """A valid rigid-body inertia: a random box's principal moments, randomly rotated."""
    mass = rng.uniform(0.2, 3.0)
    dims = rng.uniform(0.03, 0.3, size=3)
    principal = (
        mass / 12 * np.array([dims[1] ** 2 + dims[2] ** 2, dims[0] ** 2 + dims[2] ** 2, dims[0] ** 2 + dims[1] ** 2])
    )
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return mass, Q @ np.diag(principal) @ Q.T


def random_urdf(seed: int, n_links: int = 7, branching: bool = True, kinds=JOINT_KINDS) -> str:
    """Return the text of a random URDF tree: random parents (branches when asked), axes and inertias."""
    rng = np.random.default_rng(seed)
    lines = [f'<robot name="random_{seed}">', '  <link name="base"/>']
    links = ["base"]
    for k in range(1, n_links + 1):
        parent = links[rng.integers(len(links))] if branching else links[-1]
        kind = kinds[k % len(kinds)] if k <= len(kinds) else kinds[rng.integers(len(kinds))]
        mass, inertia = _inertia(rng)
        com = rng.uniform(-0.1, 0.1, size=3)
        xyz = rng.uniform(-0.2, 0.3, size=3)
        rpy = rng.uniform(-np.pi, np.pi, size=3)
        axis = _axis(rng, aligned=bool(rng.integers(2)))
        name = f"l{k}"
        lines += [
            f'  <link name="{name}"><inertial><origin xyz="{com[0]} {com[1]} {com[2]}" rpy="0 0 0"/>'
            f'<mass value="{mass}"/><inertia ixx="{inertia[0, 0]}" ixy="{inertia[0, 1]}" ixz="{inertia[0, 2]}" '
            f'iyy="{inertia[1, 1]}" iyz="{inertia[1, 2]}" izz="{inertia[2, 2]}"/>'
            "</inertial></link>",
            f'  <joint name="j{k}" type="{kind}"><parent link="{parent}"/><child link="{name}"/>'
            f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>'
            f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>'
            + (
                '<limit lower="-2.5" upper="2.5" effort="50" velocity="3"/>'
                if kind in ("revolute", "prismatic")
                else ""
            )
            + "</joint>",
        ]
        links.append(name)
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def two_arm_torso_urdf() -> str:
    """Return a torso joint carrying two 3-DoF arms (a kinematic tree, not a chain)."""

    def link(name, m=1.0):
        return (
            f'<link name="{name}"><inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="{m}"/>'
            f'<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial></link>'
        )

    def joint(name, parent, child, xyz, axis, kind="revolute"):
        return (
            f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>'
            '<limit lower="-2" upper="2" effort="50" velocity="3"/></joint>'
        )

    parts = [
        '<robot name="torso">',
        '<link name="base"/>',
        link("torso", 5.0),
        joint("torso_yaw", "base", "torso", "0 0 0.8", "0 0 1"),
    ]
    for side, y in (("left", 0.2), ("right", -0.2)):
        prev = "torso"
        for k, axis in enumerate(("0 1 0", "1 0 0", "0 1 0")):
            name = f"{side}_l{k}"
            parts += [
                link(name),
                joint(f"{side}_j{k}", prev, name, f"0 {y if k == 0 else 0} {0.3 if k == 0 else 0.25}", axis),
            ]
            prev = name
        parts += [link(f"{side}_hand", 0.3), joint(f"{side}_wrist", prev, f"{side}_hand", "0 0 0.25", "0 0 1", "fixed")]
    parts.append("</robot>")
    return "\n".join(parts) + "\n"
