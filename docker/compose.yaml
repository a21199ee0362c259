# The node pipeline of DESIGN.md 1, one container per node, on one DDS domain:
#
#   docker compose -f docker/compose.yaml build
#   docker compose -f docker/compose.yaml up --exit-code-from recorder    # bag: out/bag
#
# Settings (environment or docker/.env): ROS_DOMAIN_ID (42), HIERGAME_DATASET (default),
# HIERGAME_RATE (1.0 or max), HIERGAME_START / HIERGAME_END (seconds with a decimal point,
# -1.0 = whole recording), HIERGAME_CONFIG (the installed hiergame.yaml), HIERGAME_OUT (the
# host directory mounted on /out, ../out = the repository's out/; out/bag must not exist:
# a bag is never overwritten).  The recorder exits when every stream has ended.
#
# Every command is `ros2 run PKG EXE` through the image's entrypoint (ROS + workspace sourced).
# String parameters are quoted ('...') so ROS does not read 1.0 as a double.
# tests/test_docker_static.py checks the packages, executables, parameters and paths below.

# The one hiergame YAML config: hiergame_planner/params/hiergame.yaml, as installed.
x-config: &config
  "config:='${HIERGAME_CONFIG:-/hiergame/ros2_ws/install/hiergame_planner/share/hiergame_planner/config/hiergame.yaml}'"

x-node: &node
  image: hiergame:jazzy
  init: true
  stop_signal: SIGINT
  stop_grace_period: 20s
  environment:
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-42}
    # docker-init (tini) forwards SIGINT to the whole process group: `ros2 run` and its node,
    # as Ctrl-C in a terminal would.
    TINI_KILL_PROCESS_GROUP: "1"
  networks: [ros]

services:
  replay:
    <<: *node
    build:
      context: ..
      dockerfile: docker/Dockerfile
    command: [ros2, run, replay, replay_node, --ros-args,
              -p, "dataset:='${HIERGAME_DATASET:-default}'",
              -p, "rate:='${HIERGAME_RATE:-1.0}'",
              -p, "start:=${HIERGAME_START:--1.0}",
              -p, "end:=${HIERGAME_END:--1.0}",
              -p, "loop:=false",
              -p, *config]
    depends_on: [game_builder, solver, recorder]

  game_builder:
    <<: *node
    command: [ros2, run, hiergame_planner, game_builder, --ros-args,
              -p, *config,
              -p, "ego:=-1",
              -p, "use_sim_time:=true"]

  solver:
    <<: *node
    # models: not set = all 30; e.g. -p "models:=['QlkR:BR-R:MX_S(1+B)','PNE-QE_S(1)']"
    command: [ros2, run, hiergame_planner, solver, --ros-args,
              -p, *config,
              -p, "ego:=-1",
              -p, "use_sim_time:=true"]

  recorder:
    <<: *node
    command: [ros2, run, hiergame_planner, recorder, --ros-args,
              -p, *config,
              -p, "out:='/out/bag'",
              -p, "use_sim_time:=true"]
    volumes:
      - ${HIERGAME_OUT:-../out}:/out

networks:
  ros:
    driver: bridge
