# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Robot models: planar arm, omnidirectional base (ROMNI), mobile manipulator (pure numpy).

- :mod:`omni_mm.models.arm`: :class:`PlanarArm` (2 or 3 links), :class:`UnreachableError`
- :mod:`omni_mm.models.omni_base`: :class:`OmniBase`, the three-axle platform
- :mod:`omni_mm.models.mobile_manipulator`: :class:`MobileManipulator`, the whole body
- :mod:`omni_mm.models.integrator`: :func:`step` (RK4, semi-implicit Euler)
- :mod:`omni_mm.models.params`: :class:`RobotParams` and :func:`load_robot_params`
"""
