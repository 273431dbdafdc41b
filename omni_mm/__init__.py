# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""omni_mm: cooperative omnidirectional mobile manipulators (Djebrani 2013, in ROS 2)."""

__version__ = '0.1.0'
