# afc-rig: one image for every service of docker/compose.yaml (built once, as afc-rig:local),
# the same set-up and commands as the README and CI. Everything is installed here, at build
# time: Debian's Chromium (the dashboard's browser tests and benches), uv, the locked
# environment (uv sync --frozen, the dev group too: the tests service runs tests/run) and
# uv's cache (so uv build and uv sync --offline work in the image, as tests/test_wheel.py
# does). Nothing runs apt, pip or a resolver at run time: the commands call the
# environment's `rig` (on PATH) directly, never `uv run`. It runs as the user rig (uid
# 1000), which owns /rig; a bind-mounted ./out must be writable by uid 1000.
#   docker build -f docker/Dockerfile -t afc-rig:local .
#   docker run --rm -v "$PWD/out:/rig/out" afc-rig:local                 # rig demo
#   docker run --rm afc-rig:local sh tests/run                           # the tests, as CI
#   docker run --rm --network host afc-rig:local rig dashboard           # http://127.0.0.1:8050/
#   docker run --rm -v "$PWD/out:/rig/out" afc-rig:local rig reproduce wmr
#   docker run --rm --ulimit rtprio=99 --ulimit memlock=-1 afc-rig:local \
#       rig control robot-circle --clock realtime --fifo 50 --mlock   # 1 kHz real time
#   docker run --rm afc-rig:local sh -c 'rig check rig/scenarios/*.toml rig/scenarios/checks/*.toml'
FROM python:3.11-slim
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends chromium \
 && rm -rf /var/lib/apt/lists/* \
 && python3 -m pip install --no-cache-dir uv==0.13.15 \
 && useradd --create-home --uid 1000 --user-group rig \
 && mkdir /rig && chown rig:rig /rig
USER rig
WORKDIR /rig
# the environment's rig first on PATH; uv's cache in the image, hard-linked into .venv
ENV PATH=/rig/.venv/bin:$PATH UV_CACHE_DIR=/home/rig/.cache/uv UV_LINK_MODE=hardlink
COPY --chown=rig:rig pyproject.toml uv.lock README.md ./
RUN python3 -m uv sync --frozen --no-install-project
COPY --chown=rig:rig . .
# out/recordings: the compose file's named volume starts as this folder, owned by rig
RUN python3 -m uv sync --frozen --compile-bytecode && mkdir -p out/recordings && rig --version
CMD ["rig", "demo"]
