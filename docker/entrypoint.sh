#!/usr/bin/env bash
# Entrypoint of the hiergame image: ROS 2 Jazzy, then the hiergame workspace overlay, then the
# command (default: bash).  Sourced instead of executed (`source /hiergame/docker/entrypoint.sh`,
# as the Dockerfile's build checks do) it only sets up the environment.
#
# The venv /opt/venv is first on PATH through the image's ENV; the overlay puts the installed
# hiergame packages and hiergame_msgs on PYTHONPATH, LD_LIBRARY_PATH and AMENT_PREFIX_PATH.
_hiergame_setups=(/opt/ros/jazzy/setup.bash /hiergame/ros2_ws/install/setup.bash)
for _hiergame_setup in "${_hiergame_setups[@]}"; do
    if [[ ! -f "$_hiergame_setup" ]]; then
        echo "hiergame entrypoint: $_hiergame_setup is missing (was ros2_ws built?)" >&2
        if [[ "${BASH_SOURCE[0]}" == "$0" ]]; then exit 1; else return 1; fi
    fi
    # shellcheck disable=SC1090
    source "$_hiergame_setup"
done
unset _hiergame_setup _hiergame_setups

if [[ "${BASH_SOURCE[0]}" == "$0" ]]; then
    exec "${@:-bash}"
fi
