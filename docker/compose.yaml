# Bench deployment: the real-time controller, lockstep checks, reproductions and the demo;
# results in ./out. The commands are the same `rig` commands the tests and CI run.
services:
  demo:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "demo", "--out", "out/demo"]
    volumes: ["../out:/rig/out"]
  control:
    # 1 kHz real time against the threaded emulator; SCHED_FIFO and mlock need these
    # capabilities (without them the run says so and goes on without). `docker compose
    # stop` sends SIGTERM: the controller writes zero torque and exits 143.
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "control", "robot-circle", "--clock", "realtime",
              "--fifo", "50", "--mlock", "--json"]
    cap_add: [SYS_NICE, IPC_LOCK]
    ulimits: {rtprio: 99, memlock: -1}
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
    command: ["python3", "-m", "uv", "run", "pytest", "-q"]
