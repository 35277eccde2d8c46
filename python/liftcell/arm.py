"""An industrial arm from its URDF: ``Arm(urdf, tool_link="tool0")`` reads the serial chain
from the URDF's root to the tool link, as the cell does (``liftcell_core::arm``).

* ``arm.joint_names``: the joints, base outward;
* ``arm.forward(q)``: the tool link's pose at joint angles ``q`` (rad) in the arm's base frame,
  as ``(x, y, z, qx, qy, qz, qw)``;
* ``arm.inverse(pose, seed)``: joint angles that reach ``pose`` from ``seed`` (damped least
  squares within the joint limits); ``ValueError`` says how far it stayed when it cannot.
"""

from ._liftcell import Arm

__all__ = ["Arm"]
