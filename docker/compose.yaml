# graspstrat service with a named volume for its data (Kuzu database, order state,
# simulated cell state).
#
#   GRASPSTRAT_TOKEN=<secret, 8+ chars> docker compose -f docker/compose.yaml up --build
#
# Then http://127.0.0.1:8000/ (pages), /docs (API), /metrics (Prometheus).
# Mutating requests need "Authorization: Bearer $GRASPSTRAT_TOKEN".
name: graspstrat

services:
  graspstrat:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: graspstrat:latest
    environment:
      # Required: the service binds 0.0.0.0 in the container and refuses to start without it.
      GRASPSTRAT_TOKEN: ${GRASPSTRAT_TOKEN:?set GRASPSTRAT_TOKEN to a secret of at least 8 characters}
      GRASPSTRAT_SIM_SCENE: ${GRASPSTRAT_SIM_SCENE:-exp3-seed0}
      GRASPSTRAT_LOG_LEVEL: ${GRASPSTRAT_LOG_LEVEL:-info}
    ports:
      # Published on the host's loopback only; change to "8000:8000" to expose it.
      - "127.0.0.1:8000:8000"
    volumes:
      - graspstrat-data:/data
    healthcheck:
      test: ["CMD", "python", "-c", "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4).status == 200 else 1)"]
      interval: 15s
      timeout: 5s
      start_period: 60s
      retries: 3
    stop_grace_period: 20s
    restart: unless-stopped
    read_only: true
    tmpfs:
      - /tmp
    security_opt:
      - no-new-privileges:true

volumes:
  graspstrat-data:
