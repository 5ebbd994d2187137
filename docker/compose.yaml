# Bench deployment: the real-time controller, lockstep checks, reproductions and the demo;
# results in ./out. The commands are the same `rig` commands the tests and CI run.
services:
  demo:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "demo", "--out", "out/demo"]
    volumes: ["../out:/rig/out"]
  # The bench: a Zenoh router, a recorder and the real-time controller, all on the host's
  # loopback (network_mode: host), as the tests run them; one telemetry namespace for the
  # bench (RIG_NAMESPACE), so the recorder and the dashboards see the controller's runs
  # and nobody else's.
  router:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "router", "--listen", "tcp/127.0.0.1:7447"]
    network_mode: host
  record:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "record", "--out", "out/recordings",
              "--connect", "tcp/127.0.0.1:7447"]
    environment: [RIG_NAMESPACE=bench]
    network_mode: host
    volumes: ["../out:/rig/out"]
    depends_on: [router]
    stop_grace_period: 10s   # SIGTERM finishes the file
  control:
    # 1 kHz real time against the threaded emulator, published over the router; SCHED_FIFO
    # and mlock need these capabilities (without them the run says so and goes on
    # without). `docker compose stop` sends SIGTERM: zero torque, exit 143.
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "control", "robot-circle", "--clock", "realtime",
              "--fifo", "50", "--mlock", "--telemetry", "--connect", "tcp/127.0.0.1:7447",
              "--wait-subscribers", "10", "--json"]
    environment: [RIG_NAMESPACE=bench]
    network_mode: host
    depends_on: [router, record]
    cap_add: [SYS_NICE, IPC_LOCK]
    ulimits: {rtprio: 99, memlock: -1}
    stop_grace_period: 10s
  dashboard:
    # the live web dashboard on http://127.0.0.1:8050/ (the host's loopback)
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "dashboard", "--connect", "tcp/127.0.0.1:7447"]
    environment: [RIG_NAMESPACE=bench]
    network_mode: host
    depends_on: [router]
  foxglove:
    # the same streams for Foxglove on ws://127.0.0.1:8765 (layout: dashboards/foxglove/afc-rig-layout.json)
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "foxglove", "--connect", "tcp/127.0.0.1:7447"]
    environment: [RIG_NAMESPACE=bench]
    network_mode: host
    depends_on: [router]
  # The bench HIL: the emulated robot answering CiA 402 over CAN (socketcand on
  # 127.0.0.1:29536) and MAVLink (UDP to 127.0.0.1:14550), and the controller against it.
  emulate:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "emulate", "robot-circle", "--rate", "500", "--json"]
    network_mode: host
    stop_grace_period: 10s
  control-hil:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "control", "robot-circle", "--rate", "500",
              "--hardware", "can+mavlink", "--can-host", "127.0.0.1", "--can-port", "29536",
              "--mavlink", "udpin:127.0.0.1:14550", "--json"]
    network_mode: host
    depends_on: [emulate]
    restart: on-failure   # until the emulator listens
    stop_grace_period: 10s
  check:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["sh", "-c", "python3 -m uv run rig check scenarios/*.toml scenarios/checks/*.toml --junit out/check-junit.xml"]
    volumes: ["../out:/rig/out"]
  reproduce-wmr:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "reproduce", "wmr", "--out", "out/reproduce-wmr"]
    volumes: ["../out:/rig/out"]
  tests:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["sh", "-c", "sh tests/dashboards/install-chromium.sh && python3 -m uv run sh tests/run"]
