"""Physics of the virtual Rhino XR-1: gear motors, the thesis's Lagrangian arm, contact, sensors.

- :mod:`.constants`: every physical number, with its source and the motor derivation.
- :mod:`.motor`: drive saturation, set-valued Coulomb friction, encoders, simple geared joints.
- :mod:`.arm`: inertia, Coriolis/centripetal and gravity of the shoulder-elbow-waist arm.
- :mod:`.contact`: surfaces (table, pad, frame, wall) and the crank.
- :mod:`.loadcell`: the two 3-axis gripper load cells.
- :mod:`.plant`: :class:`Plant`, the whole, stepped by the caller (DESIGN §2).
"""

from __future__ import annotations

from .plant import MAX_SUBSTEP_S, Plant

__all__ = ["MAX_SUBSTEP_S", "Plant"]
