# afc-rig: the same set-up and commands as the README and CI.
#   docker build -f docker/Dockerfile -t afc-rig .
#   docker run --rm -v "$PWD/out:/rig/out" afc-rig                 # rig demo
#   docker run --rm afc-rig sh -c 'sh tests/dashboards/install-chromium.sh && python3 -m uv run sh tests/run'  # tests
#   docker run --rm --network host afc-rig python3 -m uv run rig dashboard        # http://127.0.0.1:8050/
#   docker run --rm -v "$PWD/out:/rig/out" afc-rig python3 -m uv run rig reproduce wmr
#   docker run --rm --cap-add SYS_NICE --ulimit rtprio=99 afc-rig \
#       python3 -m uv run rig control robot-circle --clock realtime --fifo 50   # 1 kHz real time
#   docker run --rm afc-rig sh -c 'python3 -m uv run rig check rig/scenarios/*.toml rig/scenarios/checks/*.toml'
FROM python:3.11-slim
WORKDIR /rig
COPY pyproject.toml uv.lock README.md ./
RUN python3 -m pip install --no-cache-dir uv==0.13.15 \
 && python3 -m uv sync --frozen --no-install-project
COPY . .
RUN python3 -m uv sync --frozen --compile-bytecode
CMD ["python3", "-m", "uv", "run", "rig", "demo"]
