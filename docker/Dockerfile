# graspstrat service image: the HTTP API with the simulated backend and the embedded
# Kuzu database under /data.
#
#   docker build -f docker/Dockerfile -t graspstrat .
#   docker run -p 8000:8000 -e GRASPSTRAT_TOKEN=<secret, 8+ chars> -v graspstrat-data:/data graspstrat
#
# The service listens on 0.0.0.0 inside the container, so a token is required:
# without GRASPSTRAT_TOKEN it refuses to start (exit 2).
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# libgomp1: OpenMP runtime used by the numerical wheels; nothing else is needed for
# opencv-python-headless.
RUN apt-get update \
    && apt-get install -y --no-install-recommends libgomp1 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY pyproject.toml README.md ./
COPY service ./service
COPY hardware_adapters ./hardware_adapters
COPY graph_schema ./graph_schema
COPY queries ./queries
RUN pip install . && rm -rf /app/build

RUN groupadd --system --gid 10001 graspstrat \
    && useradd --system --uid 10001 --gid graspstrat --home-dir /home/graspstrat --create-home graspstrat \
    && mkdir -p /data \
    && chown -R graspstrat:graspstrat /data /home/graspstrat

ENV GRASPSTRAT_DATA_DIR=/data \
    GRASPSTRAT_CACHE_DIR=/data/cache \
    MPLCONFIGDIR=/tmp/matplotlib \
    GRASPSTRAT_HOST=0.0.0.0 \
    GRASPSTRAT_PORT=8000

USER graspstrat
VOLUME ["/data"]
EXPOSE 8000

HEALTHCHECK --interval=15s --timeout=5s --start-period=60s --retries=3 \
    CMD python -c "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4).status == 200 else 1)"

CMD ["graspstrat", "serve", "--host", "0.0.0.0", "--port", "8000", "--data-dir", "/data"]
