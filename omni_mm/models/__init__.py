# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Robot models: planar arm, omnidirectional base (ROMNI), mobile manipulator (pure numpy)."""
