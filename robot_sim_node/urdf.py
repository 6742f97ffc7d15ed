"""URDF of the 3-DOF arm, generated from its robot file. Pure Python (no ROS, no numpy).

The URDF carries the same inertial parameters as :class:`dynamics.Buap3Dof` (lc2 and lc3
derived from the gravity coefficients by :meth:`dynamics.Buap3DofParams.from_gravity`,
never retyped), so that RViz/Foxglove show the emulated arm and Pinocchio built from
the URDF reproduces M(q), C(q, q̇) q̇ and g(q) (``test/test_dynamics.py``).

Regenerate the committed file with::

    python -m robot_sim_node.urdf > description/buap_3dof.urdf

A test checks that the committed file equals :func:`urdf_from_robot` of
``config/robots/buap_3dof.yaml``, so the description cannot drift from the config.
"""

from __future__ import annotations

import math

from .dynamics import Buap3DofParams

#: Joint speed limit written into every ``<limit velocity=...>`` [rad/s]. ASSUMED: the
#: robot file gives none and no Dynaserv datasheet figure was found; 1 rev/s. It is
#: informative only (URDF requires the attribute); nothing in the emulator enforces it.
VELOCITY_LIMIT_RAD_PER_S = 2.0 * math.pi

#: Mass of link 1 [kg]. It sits on the shoulder point (the origin, fixed in space), so it
#: has no effect on the dynamics; it is small and positive only so that tools which
#: reject massless moving links accept the file.
LINK1_MASS_KG = 1e-3

#: Visual radii of the links [m] (RViz only).
_RADIUS_M = {"link1": 0.08, "link2": 0.04, "link3": 0.025}


def _f(x: float) -> str:
    """A float as the shortest text that reads back to the same double."""
    x = float(x)
    if x == 0.0:
        return "0"
    return repr(x)


def _xyz(x, y, z) -> str:
    return f"{_f(x)} {_f(y)} {_f(z)}"


def _inertial(indent: str, mass_kg, com_z_m, ixx, iyy, izz) -> list:
    return [
        f"{indent}<inertial>",
        f'{indent}  <origin xyz="{_xyz(0, 0, com_z_m)}" rpy="0 0 0"/>',
        f'{indent}  <mass value="{_f(mass_kg)}"/>',
        f'{indent}  <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/>',
        f"{indent}</inertial>",
    ]


def _cylinder_visual(indent: str, z_from_m, z_to_m, radius_m, material: str) -> list:
    length = abs(z_to_m - z_from_m)
    return [
        f"{indent}<visual>",
        f'{indent}  <origin xyz="{_xyz(0, 0, 0.5 * (z_from_m + z_to_m))}" rpy="0 0 0"/>',
        f'{indent}  <geometry><cylinder radius="{_f(radius_m)}" length="{_f(length)}"/></geometry>',
        f'{indent}  <material name="{material}"/>',
        f"{indent}</visual>",
    ]


def urdf_from_robot(robot: dict, velocity_limit_rad_per_s: float = VELOCITY_LIMIT_RAD_PER_S) -> str:
    """URDF (XML text) of the BUAP 3-DOF direct-drive arm described by a robot file.

    Kinematics (docs/model.md §1), z up, home q = 0 with the arm hanging straight down:

    ===========  ===========  ========================  ==========================================
    joint        axis         origin in parent          child link: CoM, inertia about the CoM
    ===========  ===========  ========================  ==========================================
    1 base       z (yaw)      (0, 0, 0), ``base_link``  ``link1``: on the axis, izz = I1
    2 shoulder   y (pitch)    (0, 0, 0), ``link1``      ``link2``: (0, 0, −lc2), diag(I2x, I2y, I2z)
    3 elbow      y (pitch)    (0, 0, −l2), ``link2``    ``link3``: (0, 0, −lc3), diag(I3x, I3y, I3z)
    ===========  ===========  ========================  ==========================================

    The shoulder axis meets the base axis at the origin. lc2 < 0 for the nominal set (the
    centre of mass is above the shoulder: a counterweight). A fixed joint ``tool`` puts
    frame ``tool0`` at the tip, (0, 0, −l3) in ``link3``. Link inertia axes: x, y = pitch
    axis, z = along the link. With gravity (0, 0, −g0) this arm has exactly the M(q),
    C(q, q̇) and g(q) of :class:`robot_sim_node.dynamics.Buap3Dof`.

    Parameters
    ----------
    robot : dict
        A ``buap_3dof`` robot file as :func:`rig.base.robots.load_robot` returns it: uses
        ``joint_names`` (3), ``torque_limit_nm`` (3) [N·m] as each joint's ``effort``,
        ``position_min_deg``/``position_max_deg`` (3) [deg] as ``lower``/``upper`` (written
        in rad), ``nominal_gravity_nm`` (2) [N·m] and ``physical`` (l2, l3 [m], m2, m3 [kg],
        I1 [kg·m²], I2, I3 (3 each) [kg·m²], g0 [m/s²]).
    velocity_limit_rad_per_s : float, optional
        ``<limit velocity=...>`` of every joint [rad/s] (the robot file gives none;
        default :data:`VELOCITY_LIMIT_RAD_PER_S`).

    Returns
    -------
    str
        The URDF document, newline-terminated. Numbers are written with ``repr`` so that
        they read back to the same doubles.

    Raises
    ------
    ValueError
        If ``robot`` is not a ``buap_3dof`` robot file.

    Notes
    -----
    The rotor inertias are lumped into I1, I2y and I3y (docs/model.md §1), so the link
    inertias of the nominal set break the triangle inequality Ix + Iz ≥ Iy of a single
    rigid body; Pinocchio and RViz accept that, a physics engine may not.
    """
    if robot.get("model") != "buap_3dof":
        raise ValueError(f"urdf_from_robot builds the buap_3dof arm, got model {robot.get('model')!r}")
    p = Buap3DofParams.from_gravity(robot["nominal_gravity_nm"], robot["physical"])
    names = list(robot["joint_names"])
    if len(names) != 3:
        raise ValueError(f"buap_3dof has 3 joints, got {len(names)} names")
    effort = [float(v) for v in robot["torque_limit_nm"]]
    lower = [math.radians(float(v)) for v in robot["position_min_deg"]]
    upper = [math.radians(float(v)) for v in robot["position_max_deg"]]
    I2x, I2y, I2z = p.I2_kgm2
    I3x, I3y, I3z = p.I3_kgm2

    def joint(i, parent, child, origin_z, axis):
        return [
            f'  <joint name="{names[i]}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{child}"/>',
            f'    <origin xyz="{_xyz(0, 0, origin_z)}" rpy="0 0 0"/>',
            f'    <axis xyz="{axis}"/>',
            f'    <limit lower="{_f(lower[i])}" upper="{_f(upper[i])}" effort="{_f(effort[i])}"'
            f' velocity="{_f(velocity_limit_rad_per_s)}"/>',
            "  </joint>",
        ]

    r1, r2, r3 = _RADIUS_M["link1"], _RADIUS_M["link2"], _RADIUS_M["link3"]
    out = [
        '<?xml version="1.0"?>',
        "<!-- GENERATED by `python -m robot_sim_node.urdf` from config/robots/buap_3dof.yaml:",
        "     do not edit; regenerate (test/test_dynamics.py checks the two agree). -->",
        "<!-- The 3-DOF direct-drive arm of BUAP (MODEL.md section 1). z up; home q = 0: arm",
        "     hanging straight down. Inertial parameters = robot_sim_node/dynamics.py:",
        f"     lc2 = {_f(p.lc2_m)} m, lc3 = {_f(p.lc3_m)} m derived from nominal_gravity_nm",
        "     (lc2 < 0: counterweight). Rotor inertias are lumped into I1, I2y, I3y. -->",
        f'<robot name="{robot.get("name", "buap_3dof")}">',
        '  <material name="frame"><color rgba="0.3 0.3 0.35 1"/></material>',
        '  <material name="link"><color rgba="0.8 0.5 0.1 1"/></material>',
        "",
        '  <link name="base_link">',
        *_cylinder_visual("    ", 0.0, 0.05, 0.12, "frame"),
        "  </link>",
        "",
        *joint(0, "base_link", "link1", 0.0, "0 0 1"),
        '  <link name="link1">',
        *_inertial("    ", LINK1_MASS_KG, 0.0, p.I1_kgm2, p.I1_kgm2, p.I1_kgm2),
        *_cylinder_visual("    ", -r1, r1, r1, "frame"),
        "  </link>",
        "",
        *joint(1, "link1", "link2", 0.0, "0 1 0"),
        '  <link name="link2">',
        *_inertial("    ", p.m2_kg, -p.lc2_m, I2x, I2y, I2z),
        *_cylinder_visual("    ", max(-p.lc2_m, 0.0) + r2, -p.l2_m, r2, "link"),
        "  </link>",
        "",
        *joint(2, "link2", "link3", -p.l2_m, "0 1 0"),
        '  <link name="link3">',
        *_inertial("    ", p.m3_kg, -p.lc3_m, I3x, I3y, I3z),
        *_cylinder_visual("    ", 0.0, -p.l3_m, r3, "link"),
        "  </link>",
        "",
        '  <joint name="tool" type="fixed">',
        '    <parent link="link3"/>',
        '    <child link="tool0"/>',
        f'    <origin xyz="{_xyz(0, 0, -p.l3_m)}" rpy="0 0 0"/>',
        "  </joint>",
        '  <link name="tool0"/>',
        "</robot>",
    ]
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    """Print the URDF of ``config/robots/buap_3dof.yaml`` (or of the robot file given)."""
    import sys

    from rig.base.robots import load_robot

    args = sys.argv[1:] if argv is None else list(argv)
    robot = load_robot(args[0] if args else "buap_3dof")
    sys.stdout.write(urdf_from_robot(robot))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
