# Bench deployment: lockstep reproductions and the demo, results in ./out.
services:
  demo:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "demo", "--out", "out/demo"]
    volumes: ["../out:/rig/out"]
  reproduce-wmr:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "rig", "reproduce", "wmr", "--out", "out/reproduce-wmr"]
    volumes: ["../out:/rig/out"]
  tests:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["python3", "-m", "uv", "run", "pytest", "-q"]
