# Environment every project script, test and benchmark runs in. Source it; do not execute it.
# Keeps all DDS traffic on this machine and makes the ament index find the wheels and our packages
# (../shared/platform-notes.md: nothing sets AMENT_PREFIX_PATH for pip-installed ROS).
PROJECT_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PROJECT_ROOT
export VENV="${VENV:-$PROJECT_ROOT/.venv}"
export PATH="$VENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
# Default discovery multicasts on every interface: never let a DDS packet leave the machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
# Faster DDS discovery (config/dds/fastdds_discovery.xml says why), unless the user has a profile.
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$PROJECT_ROOT/config/dds/fastdds_discovery.xml}"
export ROS_LOG_DIR="${ROS_LOG_DIR:-$PROJECT_ROOT/log/ros}"
export HOME="${HOME:-$PROJECT_ROOT/log/home}"   # rclpy logging needs a HOME
export PYTHONDONTWRITEBYTECODE=1
mkdir -p "$ROS_LOG_DIR" "$HOME"
