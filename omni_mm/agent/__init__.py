# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
