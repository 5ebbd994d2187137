# Bench deployment: the real-time controller, lockstep checks, reproductions and the demo;
# results in ./out. The commands are the same `rig` commands the tests and CI run.
#
# The bench's Zenoh traffic goes through one router with users and access control
# (docker/zenoh/router.json5; docs/deployment.md): each service has its own identity,
# RIG_ZENOH_USER and its password as a compose secret (RIG_ZENOH_PASSWORD_FILE), and
# joins with --zenoh-config docker/zenoh/client.json5. The secrets are files the lab
# makes outside the repository, in $RIG_SECRETS_DIR (default ../../afc-rig-secrets, a
# folder beside the checkout): zenoh-users (the router's `user:password` lines) and one
# file per service holding its password (docs/deployment.md says how to make them).
services:
  demo:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "demo", "--no-telemetry", "--out", "out/demo"]
    volumes: ["../out:/rig/out"]
  # The bench: a Zenoh router, a recorder and the real-time controller, all on the host's
  # loopback (network_mode: host), as the tests run them; one telemetry namespace for the
  # bench (RIG_NAMESPACE), so the recorder and the dashboards see the controller's runs
  # and nobody else's.
  router:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "router", "--config", "docker/zenoh/router.json5"]
    environment: [RIG_ZENOH_LISTEN=tcp/127.0.0.1:7447, RIG_ZENOH_USERS_FILE=/run/secrets/zenoh-users]
    secrets: [zenoh-users]
    network_mode: host
    healthcheck:
      test: ["CMD", "python3", "-m", "uv", "run", "rig", "health", "--tcp", "127.0.0.1:7447"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s
  record:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "record", "--out", "out/recordings",
              "--zenoh-config", "docker/zenoh/client.json5"]
    environment: [RIG_NAMESPACE=bench, RIG_ZENOH_USER=recorder, RIG_ZENOH_PASSWORD_FILE=/run/secrets/recorder]
    secrets: [recorder]
    network_mode: host
    volumes: ["recordings:/rig/out/recordings"]   # the recordings outlive the container
    depends_on: {router: {condition: service_healthy}}
    stop_grace_period: 10s   # SIGTERM finishes the file
    healthcheck:   # its liveliness token is alive at the router (as the recorder)
      test: ["CMD", "python3", "-m", "uv", "run", "rig", "health", "--zenoh-config", "docker/zenoh/client.json5",
             "--liveliness", "bench/@recorder/*"]
      interval: 10s
      timeout: 10s
      retries: 3
      start_period: 20s
  control:
    # 1 kHz real time against the threaded emulator, published over the router; SCHED_FIFO
    # and mlock need these capabilities (without them the run says so and goes on
    # without). It starts disarmed (zero torque) until an operator arms it: the
    # dashboard's ARM, or `rig command arm --robot wmr` as an operator-role user.
    # `docker compose stop` sends SIGTERM: zero torque, exit 143.
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "control", "robot-circle", "--clock", "realtime",
              "--fifo", "50", "--mlock", "--telemetry", "--zenoh-config", "docker/zenoh/client.json5",
              "--wait-subscribers", "10", "--wait-arm", "--json"]
    environment: [RIG_NAMESPACE=bench, RIG_ZENOH_USER=robot, RIG_ZENOH_PASSWORD_FILE=/run/secrets/robot]
    secrets: [robot]
    network_mode: host
    depends_on: {router: {condition: service_healthy}, record: {condition: service_healthy}}
    cap_add: [SYS_NICE, IPC_LOCK]
    ulimits: {rtprio: 99, memlock: -1}
    stop_grace_period: 10s
    healthcheck:   # its run's config queryable answers (as the robot): the run publishes
      test: ["CMD", "python3", "-m", "uv", "run", "rig", "health", "--zenoh-config", "docker/zenoh/client.json5",
             "--query", "bench/*/*/config"]
      interval: 10s
      timeout: 10s
      retries: 3
      start_period: 30s
  dashboard:
    # the live web dashboard on http://127.0.0.1:8050/ (the host's loopback), as the
    # operator-role user `dashboard`
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "dashboard", "--zenoh-config", "docker/zenoh/client.json5"]
    environment: [RIG_NAMESPACE=bench, RIG_ZENOH_USER=dashboard, RIG_ZENOH_PASSWORD_FILE=/run/secrets/dashboard]
    secrets: [dashboard]
    network_mode: host
    depends_on: {router: {condition: service_healthy}}
    healthcheck:
      test: ["CMD", "python3", "-m", "uv", "run", "rig", "health", "--http", "http://127.0.0.1:8050/"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s
  foxglove:
    # the same streams for Foxglove on ws://127.0.0.1:8765 (layout: dashboards/foxglove/afc-rig-layout.json),
    # as the viewer-role user `foxglove`
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "foxglove", "--zenoh-config", "docker/zenoh/client.json5"]
    environment: [RIG_NAMESPACE=bench, RIG_ZENOH_USER=foxglove, RIG_ZENOH_PASSWORD_FILE=/run/secrets/foxglove]
    secrets: [foxglove]
    network_mode: host
    depends_on: {router: {condition: service_healthy}}
    healthcheck:
      test: ["CMD", "python3", "-m", "uv", "run", "rig", "health", "--tcp", "127.0.0.1:8765"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s
  # The bench HIL: the emulated robot answering CiA 402 over CAN (socketcand on
  # 127.0.0.1:29536) and MAVLink (UDP to 127.0.0.1:14550), and the controller against it.
  emulate:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "emulate", "robot-circle", "--rate", "500", "--json"]
    network_mode: host
    stop_grace_period: 10s
    healthcheck:   # its CAN server accepts a connection
      test: ["CMD", "python3", "-m", "uv", "run", "rig", "health", "--tcp", "127.0.0.1:29536"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s
  control-hil:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "control", "robot-circle", "--rate", "500",
              "--hardware", "can+mavlink", "--can-host", "127.0.0.1", "--can-port", "29536",
              "--mavlink", "udpin:127.0.0.1:14550", "--json"]
    network_mode: host
    depends_on: {emulate: {condition: service_healthy}}
    restart: on-failure   # until the emulator listens
    stop_grace_period: 10s
    healthcheck:   # the drives it commands still answer on the emulator's CAN server
      test: ["CMD", "python3", "-m", "uv", "run", "rig", "health", "--tcp", "127.0.0.1:29536"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s
  check:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["sh", "-c", "python3 -m uv run rig check rig/scenarios/*.toml rig/scenarios/checks/*.toml --junit out/check-junit.xml"]
    volumes: ["../out:/rig/out"]
  reproduce-wmr:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "reproduce", "wmr", "--out", "out/reproduce-wmr"]
    volumes: ["../out:/rig/out"]
  tests:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["sh", "-c", "sh tests/dashboards/install-chromium.sh && python3 -m uv run sh tests/run"]
volumes:
  recordings: {}   # rig record's MCAP files (docker run -v recordings:/data ... to copy them out)
secrets:   # made by the lab, never in the repository (docs/deployment.md)
  zenoh-users: {file: "${RIG_SECRETS_DIR:-../../afc-rig-secrets}/zenoh-users"}
  recorder: {file: "${RIG_SECRETS_DIR:-../../afc-rig-secrets}/recorder"}
  robot: {file: "${RIG_SECRETS_DIR:-../../afc-rig-secrets}/robot"}
  dashboard: {file: "${RIG_SECRETS_DIR:-../../afc-rig-secrets}/dashboard"}
  foxglove: {file: "${RIG_SECRETS_DIR:-../../afc-rig-secrets}/foxglove"}
