# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Source this file (`. scripts/activate.sh`) to use omni_mm from the checkout's virtual
# environment: activates .venv and puts it on AMENT_PREFIX_PATH so that the ament index
# (and `ros2 run`, where ros2cli is installed) finds the package.
_omni_mm_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
. "$_omni_mm_root/.venv/bin/activate"
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$VIRTUAL_ENV:"*) ;;
  *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
unset _omni_mm_root
