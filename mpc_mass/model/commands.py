"""`mpc-mass robots`: the shipped robots and their reflected-mass range at home."""

from __future__ import annotations

import argparse

from mpc_mass.shipped.arguments import robot_name
from mpc_mass.tables import format_table


def robots_table(names: list[str] | None = None, n_directions: int = 360) -> list[dict]:
    """Return one row per robot: DoF, EE frame, moving mass (kg), m_u range at home over horizontal u (kg) of the
    robot as loaded (its file's `[rotor] include`) and, for Khatib's m_u, with the file's rotor inertia on and
    without any."""
    from mpc_mass.model.reflected_mass import horizontal_directions, reflected_mass_directions
    from mpc_mass.model.robots import load_robot, registry

    U = horizontal_directions(n_directions)
    rows = []
    for name in names or sorted(registry()):
        robot = load_robot(name)
        kh = reflected_mass_directions(robot, robot.q_home, U, definition="khatib")
        sd = reflected_mass_directions(robot, robot.q_home, U, definition="projected")
        rotor = load_robot(name, rotor_inertia=True)
        kr = reflected_mass_directions(rotor, rotor.q_home, U, definition="khatib")
        rigid = load_robot(name, rotor_inertia=False)
        k0 = reflected_mass_directions(rigid, rigid.q_home, U, definition="khatib")
        rows.append({
            "name": name, "dof": robot.nv, "ee_frame": robot.ee_frame, "moving_mass_kg": robot.moving_mass,
            "m_u_khatib_min": float(kh.min()), "m_u_khatib_max": float(kh.max()),
            "m_u_khatib_rotor_min": float(kr.min()), "m_u_khatib_rotor_max": float(kr.max()),
            "m_u_khatib_rigid_min": float(k0.min()), "m_u_khatib_rigid_max": float(k0.max()),
            "m_u_projected_min": float(sd.min()), "m_u_projected_max": float(sd.max()),
        })
    return rows


def _cmd_robots(args: argparse.Namespace) -> int:
    rows = robots_table(args.names or None)
    print(format_table(rows, [
        ("name", "robot", "s"), ("dof", "DoF", "d"), ("ee_frame", "end-effector", "s"),
        ("moving_mass_kg", "moving mass [kg]", ".2f"),
        ("m_u_khatib_min", "m_u khatib min [kg]", ".2f"), ("m_u_khatib_max", "max [kg]", ".2f"),
        ("m_u_khatib_rotor_min", "with rotor: min [kg]", ".2f"), ("m_u_khatib_rotor_max", "max [kg]", ".2f"),
        ("m_u_khatib_rigid_min", "without: min [kg]", ".2f"), ("m_u_khatib_rigid_max", "max [kg]", ".2f"),
        ("m_u_projected_min", "m_u projected min [kg]", ".2f"), ("m_u_projected_max", "max [kg]", ".2f"),
    ]))
    print("\nm_u: reflected mass at the end-effector, home posture, min/max over 360 horizontal directions u, of the "
          "robot as loaded\n(its file's [rotor] include: on in every shipped file but jaco2's); 'with rotor': "
          "Khatib's m_u with the file's [rotor] armature on; 'without': with none.")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add `robots` to the command line's subparsers."""
    p = sub.add_parser("robots", help="list the shipped robots and their reflected-mass range at home")
    p.add_argument("names", nargs="*", type=robot_name, metavar="NAME",
                   help="robot names, robot TOML or URDF files (default: every shipped robot)")
    p.set_defaults(func=_cmd_robots)
