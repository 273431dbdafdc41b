# noqa: A005 (omni_mm.io is a subpackage: it never shadows the standard library io)
# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Conversions at the boundary: JSON payload codecs."""
