"""The robot as an SDFormat model, generated from :class:`RobotParams`, for Drake's ``Parser``.

Three links and two continuous-rotation joints (MODEL.md, "Mechanism and frames"); every
frame's origin is the sphere centre O at the model's origin:

* ``shell`` (S): mass ``m_S``, principal moments ``shell_inertia`` about O, a sphere
  collision geometry of radius r (the only one: the internal bodies never touch anything)
  and a translucent sphere visual with a stripe so that rolling shows;
* ``spar`` (D): joint ``alpha_D`` to the shell about the shell's x axis, damping
  ``spar_viscous`` [N·m·s/rad];
* ``pendulum`` (P): joint ``alpha_P`` to the spar about the spar's y axis, damping
  ``pendulum_viscous``; its centre of mass at ``(0, 0, −d)`` in P.

Each joint carries an actuator (Drake makes one for every revolute joint with a non-zero
``<effort>``) whose effort limit is the robot's torque limit [N·m]; Drake clamps the actuation
input to it. Coulomb joint friction has no SDFormat equivalent and is left out (a
``ValueError`` says so when it is non-zero and ``allow_coulomb`` is not set).

The collision sphere's contact properties (friction, point-contact stiffness, hydroelastic
modulus) are :class:`ContactProperties`; the contact plant passes its terrain's friction.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

from .control.actuator_loop import TorqueLimits
from .params import RobotParams
from .validation import require_positive_fields

__all__ = ["ContactProperties", "robot_sdf", "add_robot_model", "MODEL_NAME", "write_robot_sdf"]

#: Name of the model instance the SDF defines.
MODEL_NAME = "spherobot"


@dataclasses.dataclass
class ContactProperties:
    """Contact properties of the shell's collision sphere (Drake's proximity properties).

    Fields:
        friction: Coulomb friction coefficient μ (static = dynamic) [-], > 0. Drake combines
            two surfaces' coefficients as ``2 μ₁ μ₂ / (μ₁ + μ₂)``, so a ground with the same μ
            gives exactly μ.
        point_stiffness: point-contact stiffness [N/m], > 0 (static sinkage ``M g / k``).
        hydroelastic_modulus: the shell's hydroelastic modulus [Pa], > 0 (compliant
            hydroelastic sphere against a rigid ground).
        mesh_resolution_hint: edge length of the hydroelastic sphere's tetrahedral mesh [m], > 0.
        relaxation_time: SAP's dissipation time scale [s], >= 0.
        hydroelastic: give the sphere its compliant-hydroelastic properties (the modulus and
            mesh hint above). A scene with point contact only does not use them, and Drake
            builds the sphere's tetrahedral mesh for them when the geometry is registered
            and again for every context (about 25 ms each for the default robot).
    """

    friction: float = 1.0
    point_stiffness: float = 1.0e5
    hydroelastic_modulus: float = 5.0e7
    mesh_resolution_hint: float = 0.02
    relaxation_time: float = 0.01
    hydroelastic: bool = True

    def validate(self) -> ContactProperties:
        """Raise ``ValueError`` naming a bad field; return ``self``."""
        require_positive_fields(self, ("friction", "point_stiffness", "hydroelastic_modulus",
                                       "mesh_resolution_hint"))
        require_positive_fields(self, ("relaxation_time",), allow_zero=True)
        if not isinstance(self.hydroelastic, bool):
            raise ValueError(f"ContactProperties.hydroelastic = {self.hydroelastic!r} is "
                             "invalid; allowed: true or false")
        return self


def _inertia(mass: float, com: Sequence[float], moments: Sequence[float]) -> str:
    ixx, iyy, izz = moments
    x, y, z = com
    return (f"<inertial><pose>{x!r} {y!r} {z!r} 0 0 0</pose><mass>{mass!r}</mass>"
            f"<inertia><ixx>{ixx!r}</ixx><iyy>{iyy!r}</iyy><izz>{izz!r}</izz>"
            "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>")


def _visual(name: str, pose: str, geometry: str, rgba: str) -> str:
    return (f'<visual name="{name}"><pose>{pose}</pose><geometry>{geometry}</geometry>'
            f"<material><diffuse>{rgba}</diffuse></material></visual>")


def _joint(name: str, parent: str, child: str, axis: str, damping: float,
           effort: float) -> str:
    # "continuous": a revolute joint without position limits (both actuators turn freely).
    return (f'<joint name="{name}" type="continuous"><parent>{parent}</parent>'
            f"<child>{child}</child><axis><xyz>{axis}</xyz>"
            f"<dynamics><damping>{damping!r}</damping></dynamics>"
            f"<limit><effort>{effort!r}</effort>"
            "</limit></axis></joint>")


def robot_sdf(params: RobotParams, torque_limits: TorqueLimits | None = None,
              contact: ContactProperties | None = None, *,
              allow_coulomb: bool = False) -> str:
    """SDFormat 1.9 text of the robot (see the module docstring).

    Args:
        params: the robot (any valid :class:`RobotParams`).
        torque_limits: actuator effort limits [N·m] (default: the robot's motors,
            ``RobotParams.torque_limits``).
        contact: the collision sphere's contact properties (default :class:`ContactProperties`).
        allow_coulomb: accept non-zero Coulomb joint friction and leave it out of the file.

    Raises:
        ValueError: Coulomb friction that the file cannot carry, or an invalid limit.
    """
    limits = torque_limits if torque_limits is not None else TorqueLimits(*params.torque_limits)
    contact = (contact if contact is not None else ContactProperties()).validate()
    if not allow_coulomb:
        for name in ("spar_coulomb", "pendulum_coulomb"):
            if getattr(params, name) != 0.0:
                raise ValueError(f"RobotParams.{name} = {getattr(params, name)!r}: SDFormat "
                                 "has no Coulomb joint friction; allowed: 0 (or pass "
                                 "allow_coulomb=True to leave it out)")
    r, d = params.radius, params.pendulum_offset
    rod_length = d
    bob = min(0.35 * (r - d) + 0.5 * d, 0.9 * (r - d), 0.4 * d)
    hydro = (f"<drake:compliant_hydroelastic/><drake:hydroelastic_modulus>"
             f"{contact.hydroelastic_modulus!r}</drake:hydroelastic_modulus>"
             f"<drake:mesh_resolution_hint>{contact.mesh_resolution_hint!r}"
             "</drake:mesh_resolution_hint>") if contact.hydroelastic else ""
    collision = (
        f'<collision name="shell_collision"><geometry><sphere><radius>{r!r}</radius>'
        f"</sphere></geometry><drake:proximity_properties>{hydro}"
        f"<drake:point_contact_stiffness>{contact.point_stiffness!r}"
        "</drake:point_contact_stiffness>"
        f"<drake:relaxation_time>{contact.relaxation_time!r}</drake:relaxation_time>"
        f"<drake:mu_dynamic>{contact.friction!r}</drake:mu_dynamic>"
        f"<drake:mu_static>{contact.friction!r}</drake:mu_static>"
        "</drake:proximity_properties></collision>")
    shell_visuals = (
        _visual("shell_visual", "0 0 0 0 0 0", f"<sphere><radius>{r!r}</radius></sphere>",
                "0.3 0.5 0.9 0.35")
        + _visual("shell_stripe", "0 0 0 0 0 0",
                  f"<cylinder><radius>{1.002 * r!r}</radius><length>{0.08 * r!r}</length>"
                  "</cylinder>", "0.1 0.2 0.6 0.6"))
    spar_visual = _visual("spar_visual", f"0 0 0 0 {math.pi / 2!r} 0",
                          f"<cylinder><radius>{0.04 * r!r}</radius><length>{1.8 * r!r}"
                          "</length></cylinder>", "0.4 0.4 0.4 1")
    pendulum_visuals = (
        _visual("pendulum_rod", f"0 0 {-rod_length / 2!r} 0 0 0",
                f"<cylinder><radius>{0.03 * r!r}</radius><length>{rod_length!r}</length>"
                "</cylinder>", "0.3 0.3 0.3 1")
        + _visual("pendulum_bob", f"0 0 {-d!r} 0 0 0",
                  f"<sphere><radius>{bob!r}</radius></sphere>", "0.9 0.4 0.1 1"))
    links = (
        f'<link name="shell">{_inertia(params.shell_mass, (0, 0, 0), params.shell_inertia)}'
        f"{collision}{shell_visuals}</link>"
        f'<link name="spar">{_inertia(params.spar_mass, (0, 0, 0), params.spar_inertia)}'
        f"{spar_visual}</link>"
        f'<link name="pendulum">'
        f"{_inertia(params.pendulum_mass, (0.0, 0.0, -d), params.pendulum_inertia)}"
        f"{pendulum_visuals}</link>")
    joints = (_joint("alpha_D", "shell", "spar", "1 0 0", params.spar_viscous, limits.spar)
              + _joint("alpha_P", "spar", "pendulum", "0 1 0", params.pendulum_viscous,
                       limits.pendulum))
    return ('<?xml version="1.0"?>\n<sdf version="1.9" '
            'xmlns:drake="http://drake.mit.edu">\n'
            f'<model name="{MODEL_NAME}">{links}{joints}</model>\n</sdf>\n')


def write_robot_sdf(path: str, params: RobotParams, torque_limits: TorqueLimits | None = None,
                    contact: ContactProperties | None = None) -> str:
    """Write :func:`robot_sdf` to ``path``; return the text."""
    text = robot_sdf(params, torque_limits, contact)
    with open(path, "w", encoding="utf-8") as file:
        file.write(text)
    return text


def add_robot_model(plant, params: RobotParams, torque_limits: TorqueLimits | None = None,
                    contact: ContactProperties | None = None, *,
                    model_name: str = MODEL_NAME):
    """Parse :func:`robot_sdf` into ``plant`` (not finalised); return the model instance.

    ``model_name`` renames the instance so that several robots can share one plant.
    """
    from pydrake.multibody.parsing import Parser
    text = robot_sdf(params, torque_limits, contact)
    if model_name != MODEL_NAME:
        text = text.replace(f'<model name="{MODEL_NAME}">', f'<model name="{model_name}">', 1)
    (instance,) = Parser(plant).AddModelsFromString(text, "sdf")
    return instance
