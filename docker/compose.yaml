# afc-rig's deployments, one profile each; results in ./out. The commands are the same
# `rig` commands the tests and CI run (tests/test_docker.py parses each with rig's own
# command line). Every service has a profile, so `docker compose up` alone starts nothing
# ("no service selected"); name one (docs/deployment.md):
#   docker compose -f docker/compose.yaml --profile bench up   # router, recorder, 1 kHz controller
#                                                              # on the emulator, dashboards
#   docker compose -f docker/compose.yaml --profile field up   # the same on the real robot
#                                                              # (CAN on the host's can0, MAVLink IMU)
#   docker compose -f docker/compose.yaml --profile hil up     # bench HIL: the emulator answering
#                                                              # CiA 402 and MAVLink, the controller
#   docker compose -f docker/compose.yaml --profile ci up      # lockstep: demo, rig check, the WMR
#                                                              # reproduction, the tests
# One image, afc-rig:local (docker/Dockerfile), built once by the `image` service (in every
# profile; it prints the rig's version and exits); every other service runs that image and
# never pulls it. The image runs as the user rig (uid 1000): create ./out first (mkdir -p
# out), writable by uid 1000. Nothing installs anything at run time.
#
# The bench's and the field's Zenoh traffic goes through one router with users and access
# control (docker/zenoh/router.json5; docs/deployment.md): each service has its own
# identity, RIG_ZENOH_USER and its password as a compose secret (RIG_ZENOH_PASSWORD_FILE),
# and joins with --zenoh-config docker/zenoh/client.json5. The secrets are files the lab
# makes outside the repository, in $RIG_SECRETS_DIR (default ../../afc-rig-secrets, a
# folder beside the checkout): zenoh-users (the router's `user:password` lines) and one
# file per service holding its password (docs/deployment.md says how to make them).
x-rig: &rig
  image: afc-rig:local
  pull_policy: never   # built here by `image`, never looked for in a registry
services:
  image:
    build: {context: .., dockerfile: docker/Dockerfile}
    image: afc-rig:local
    profiles: [bench, field, hil, ci]
    command: ["rig", "--version"]
  # The bench (and the field): a Zenoh router, a recorder, the real-time controller and the
  # dashboards, all on the host's loopback (network_mode: host), as the tests run them; one
  # telemetry namespace (RIG_NAMESPACE), so the recorder and the dashboards see the
  # controller's runs and nobody else's.
  router:
    <<: *rig
    profiles: [bench, field]
    command: ["rig", "router", "--config", "docker/zenoh/router.json5"]
    environment: [RIG_ZENOH_LISTEN=tcp/127.0.0.1:7447, RIG_ZENOH_USERS_FILE=/run/secrets/zenoh-users]
    secrets: [zenoh-users]
    network_mode: host
    healthcheck:
      test: ["CMD", "rig", "health", "--tcp", "127.0.0.1:7447"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s
  record:
    <<: *rig
    profiles: [bench, field]
    command: ["rig", "record", "--out", "out/recordings", "--zenoh-config", "docker/zenoh/client.json5"]
    environment: [RIG_NAMESPACE=bench, RIG_ZENOH_USER=recorder, RIG_ZENOH_PASSWORD_FILE=/run/secrets/recorder]
    secrets: [recorder]
    network_mode: host
    volumes: ["recordings:/rig/out/recordings"]   # the recordings outlive the container
    depends_on: {router: {condition: service_healthy}}
    stop_grace_period: 10s   # SIGTERM finishes the file
    healthcheck:   # its liveliness token is alive at the router (as the recorder)
      test: ["CMD", "rig", "health", "--zenoh-config", "docker/zenoh/client.json5", "--liveliness", "bench/@recorder/*"]
      interval: 10s
      timeout: 10s
      retries: 3
      start_period: 20s
  control:
    # 1 kHz real time against the threaded emulator, published over the router. SCHED_FIFO
    # and mlock as the non-root user are what the rtprio and memlock limits allow (without
    # them the run says so and goes on without). It starts disarmed (zero torque) until an
    # operator arms it: the dashboard's ARM, or `rig command arm --robot wmr` as an
    # operator-role user. `docker compose stop` sends SIGTERM: zero torque, exit 143.
    <<: *rig
    profiles: [bench]
    command: ["rig", "control", "robot-circle", "--clock", "realtime", "--fifo", "50", "--mlock", "--telemetry",
              "--zenoh-config", "docker/zenoh/client.json5", "--wait-subscribers", "10", "--wait-arm", "--json"]
    environment: [RIG_NAMESPACE=bench, RIG_ZENOH_USER=robot, RIG_ZENOH_PASSWORD_FILE=/run/secrets/robot]
    secrets: [robot]
    network_mode: host
    depends_on: {router: {condition: service_healthy}, record: {condition: service_healthy}}
    ulimits: {rtprio: 99, memlock: -1}
    stop_grace_period: 10s
    healthcheck:   # its run's config queryable answers (as the robot): the run publishes
      test: ["CMD", "rig", "health", "--zenoh-config", "docker/zenoh/client.json5", "--query", "bench/*/*/config"]
      interval: 10s
      timeout: 10s
      retries: 3
      start_period: 30s
  control-field:
    # the same controller on the real robot: its CiA 402 drives on the host's SocketCAN
    # interface can0 (network_mode: host) and its IMU's MAVLink stream forwarded to the
    # host's UDP 14550 (e.g. by the autopilot's companion router); disarmed until armed
    <<: *rig
    profiles: [field]
    command: ["rig", "control", "robot-circle", "--clock", "realtime", "--fifo", "50", "--mlock",
              "--hardware", "can+mavlink", "--can-interface", "socketcan", "--can-channel", "can0",
              "--mavlink", "udpin:127.0.0.1:14550", "--telemetry", "--zenoh-config", "docker/zenoh/client.json5",
              "--wait-subscribers", "10", "--wait-arm", "--json"]
    environment: [RIG_NAMESPACE=bench, RIG_ZENOH_USER=robot, RIG_ZENOH_PASSWORD_FILE=/run/secrets/robot]
    secrets: [robot]
    network_mode: host
    depends_on: {router: {condition: service_healthy}, record: {condition: service_healthy}}
    ulimits: {rtprio: 99, memlock: -1}
    stop_grace_period: 10s
    healthcheck:   # its run's config queryable answers (as the robot)
      test: ["CMD", "rig", "health", "--zenoh-config", "docker/zenoh/client.json5", "--query", "bench/*/*/config"]
      interval: 10s
      timeout: 10s
      retries: 3
      start_period: 30s
  dashboard:
    # the live web dashboard on http://127.0.0.1:8050/ (the host's loopback), as the
    # operator-role user `dashboard`
    <<: *rig
    profiles: [bench, field]
    command: ["rig", "dashboard", "--zenoh-config", "docker/zenoh/client.json5"]
    environment: [RIG_NAMESPACE=bench, RIG_ZENOH_USER=dashboard, RIG_ZENOH_PASSWORD_FILE=/run/secrets/dashboard]
    secrets: [dashboard]
    network_mode: host
    depends_on: {router: {condition: service_healthy}}
    healthcheck:
      test: ["CMD", "rig", "health", "--http", "http://127.0.0.1:8050/"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s
  foxglove:
    # the same streams for Foxglove on ws://127.0.0.1:8765 (layout: dashboards/foxglove/afc-rig-layout.json),
    # as the viewer-role user `foxglove`
    <<: *rig
    profiles: [bench, field]
    command: ["rig", "foxglove", "--zenoh-config", "docker/zenoh/client.json5"]
    environment: [RIG_NAMESPACE=bench, RIG_ZENOH_USER=foxglove, RIG_ZENOH_PASSWORD_FILE=/run/secrets/foxglove]
    secrets: [foxglove]
    network_mode: host
    depends_on: {router: {condition: service_healthy}}
    healthcheck:
      test: ["CMD", "rig", "health", "--tcp", "127.0.0.1:8765"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s
  # The bench HIL: the emulated robot answering CiA 402 over CAN (socketcand on
  # 127.0.0.1:29536) and MAVLink (UDP to 127.0.0.1:14550), and the controller against it.
  emulate:
    <<: *rig
    profiles: [hil]
    command: ["rig", "emulate", "robot-circle", "--rate", "500", "--json"]
    network_mode: host
    stop_grace_period: 10s
    healthcheck:   # its CAN server accepts a connection
      test: ["CMD", "rig", "health", "--tcp", "127.0.0.1:29536"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s
  control-hil:
    <<: *rig
    profiles: [hil]
    command: ["rig", "control", "robot-circle", "--rate", "500", "--hardware", "can+mavlink", "--can-host", "127.0.0.1",
              "--can-port", "29536", "--mavlink", "udpin:127.0.0.1:14550", "--json"]
    network_mode: host
    depends_on: {emulate: {condition: service_healthy}}
    restart: on-failure   # until the emulator listens
    stop_grace_period: 10s
    healthcheck:   # the drives it commands still answer on the emulator's CAN server
      test: ["CMD", "rig", "health", "--tcp", "127.0.0.1:29536"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s
  # CI: lockstep runs judged on their own numbers, one after another (each waits for the
  # one before it), so two cores are not shared by four jobs
  demo:
    <<: *rig
    profiles: [ci]
    command: ["rig", "demo", "--no-telemetry", "--out", "out/demo"]
    volumes: ["../out:/rig/out"]
  check:
    <<: *rig
    profiles: [ci]
    command: ["sh", "-c", "rig check rig/scenarios/*.toml rig/scenarios/checks/*.toml --junit out/check-junit.xml"]
    volumes: ["../out:/rig/out"]
    depends_on: {demo: {condition: service_completed_successfully}}
  reproduce-wmr:
    <<: *rig
    profiles: [ci]
    command: ["rig", "reproduce", "wmr", "--out", "out/reproduce-wmr"]
    volumes: ["../out:/rig/out"]
    depends_on: {check: {condition: service_completed_successfully}}
  tests:
    # the whole suite, as CI runs it (Chromium and the dev tools are in the image)
    <<: *rig
    profiles: [ci]
    command: ["sh", "tests/run"]
    depends_on: {reproduce-wmr: {condition: service_completed_successfully}}
volumes:
  recordings: {}   # rig record's MCAP files (docker run -v recordings:/data ... to copy them out)
secrets:   # made by the lab, never in the repository (docs/deployment.md)
  zenoh-users: {file: "${RIG_SECRETS_DIR:-../../afc-rig-secrets}/zenoh-users"}
  recorder: {file: "${RIG_SECRETS_DIR:-../../afc-rig-secrets}/recorder"}
  robot: {file: "${RIG_SECRETS_DIR:-../../afc-rig-secrets}/robot"}
  dashboard: {file: "${RIG_SECRETS_DIR:-../../afc-rig-secrets}/dashboard"}
  foxglove: {file: "${RIG_SECRETS_DIR:-../../afc-rig-secrets}/foxglove"}
