"""The URDF text PyBullet loads for a hand: the boxes and joints of a hand file's
:class:`~geocage.hands.spec.HandSpec` at a finger length in metres, or a URDF hand's
own model (:func:`geocage.hands.urdf.model_urdf`)."""

from __future__ import annotations

import numpy as np

from geocage.hands.spec import HandSpec, box_inertia, cylinder_inertia, link_xml, vec_text
from geocage.hands.urdf import model_urdf


def hand_urdf(spec: HandSpec, finger_length: float, *, total_mass: float = 1.0,
              effort: float = 1000.0, velocity: float = 10.0) -> str:
    """URDF text of a hand scaled to ``finger_length`` metres.

    Parameters
    ----------
    spec : HandSpec
    finger_length : float
        F_l in metres; every length of the hand file is multiplied by it.
    total_mass : float
        Mass of the whole hand, kg, spread over the links in proportion to their
        volume (uniform density); inertias are those of the boxes / cylinder.
    effort, velocity : float
        The URDF joint limits' effort (N m) and velocity (rad/s); PyBullet uses them
        only as defaults, the hand builder sets its own motor forces.

    A hand from a URDF is written by geocage.hands.urdf.model_urdf (its convex parts go to
    the hand cache).

    The base link is ``palm``; each segment is a link ``<joint>_link``. Coupled
    joints carry a ``<mimic>`` tag for other tools (PyBullet ignores it).
    """
    if finger_length <= 0:
        raise ValueError(f"finger_length must be > 0, got {finger_length}")
    if total_mass <= 0:
        raise ValueError(f"total_mass must be > 0, got {total_mass}")
    if spec.model is not None:

        return model_urdf(spec, finger_length, total_mass)
    scale = float(finger_length)
    palm = spec.palm
    thickness = palm.thickness * scale
    if palm.shape == "cylinder":
        radius = palm.radius * scale
        palm_volume = np.pi * radius * radius * thickness
        palm_geometry = f'<cylinder radius="{radius:.10g}" length="{thickness:.10g}"/>'
    else:
        size = np.array([palm.length, palm.width, palm.thickness]) * scale
        palm_volume = float(np.prod(size))
        palm_geometry = f'<box size="{vec_text(size)}"/>'
    sizes = [np.array([j.length, j.width, j.thickness]) * scale for j in spec.joints]
    volumes = np.array([palm_volume] + [float(np.prod(size)) for size in sizes])
    masses = total_mass * volumes / volumes.sum()

    if palm.shape == "cylinder":
        palm_inertia = cylinder_inertia(masses[0], palm.radius * scale, thickness)
    else:
        palm_inertia = box_inertia(masses[0], np.array([palm.length, palm.width,
                                                         palm.thickness]) * scale)
    parts = [f'<?xml version="1.0"?>\n<robot name="{spec.name}">',
             link_xml("palm", palm_geometry, np.array([0.0, 0.0, -0.5 * thickness]),
                      masses[0], palm_inertia, palm.colour or (0.35, 0.35, 0.4, 1.0))]
    for joint, size, mass in zip(spec.joints, sizes, masses[1:]):
        link = joint.link
        parts.append(link_xml(link, f'<box size="{vec_text(size)}"/>',
                              np.array([0.5 * size[0], 0.0, 0.0]), mass,
                              box_inertia(mass, size), joint.colour))
        limit = ""
        axis = ""
        mimic = ""
        if joint.kind == "revolute":
            axis = f'\n    <axis xyz="{vec_text(joint.axis)}"/>'
            limit = (f'\n    <limit lower="{joint.lower:.10g}" upper="{joint.upper:.10g}" '
                     f'effort="{effort:.10g}" velocity="{velocity:.10g}"/>')
            if joint.name in spec.couplings:
                leader, multiplier = spec.couplings[joint.name]
                mimic = f'\n    <mimic joint="{leader}" multiplier="{multiplier:.10g}" offset="0"/>'
        parts.append(f"""  <joint name="{joint.name}" type="{joint.kind}">
    <parent link="{joint.parent}"/><child link="{link}"/>
    <origin xyz="{vec_text(joint.origin_xyz * scale)}" rpy="{vec_text(joint.origin_rpy)}"/>{axis}{limit}{mimic}
  </joint>""")
    parts.append("</robot>\n")
    return "\n".join(parts)
