# gcs-planner in three containers: PostgreSQL, an emulated two-UAV fleet, and the planner service.
#   GCS_API_KEYS=$(openssl rand -hex 16) GCS_DB_PASSWORD=$(openssl rand -hex 16) docker compose up --build
# The page is then at http://localhost:8000/ (enter the key there); the fleet flies what is uploaded.
# The port is published on 127.0.0.1 only; GCS_PUBLISH_ADDRESS=0.0.0.0 publishes it on every
# interface (then put TLS in front). The database password is hex so it can stand in the URL as is.
name: gcs-planner

x-image: &image
  build:
    context: .
    dockerfile: Dockerfile
  image: gcs-planner:latest
  restart: unless-stopped

services:
  postgres:
    image: postgres:16
    restart: unless-stopped
    environment:
      POSTGRES_USER: ${GCS_DB_USER:-gcs}
      POSTGRES_PASSWORD: ${GCS_DB_PASSWORD:?set GCS_DB_PASSWORD (e.g. openssl rand -hex 16)}
      POSTGRES_DB: ${GCS_DB_NAME:-gcs}
    volumes:
      - pgdata:/var/lib/postgresql/data
    deploy:
      resources:
        limits: {cpus: "1.0", memory: 512M}
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U \"$$POSTGRES_USER\" -d \"$$POSTGRES_DB\""]
      interval: 5s
      timeout: 3s
      retries: 10

  emulator:
    <<: *image
    # One vehicle per UAV of the template, on ports 14550, 14551 …; dead reckoning in the template's wind.
    command:
      - gcs-plan
      - emulate
      - paper-two-uav-12-sites
      - --listen
      - udp:0.0.0.0:14550
      - --speedup
      - "5"
      - --navigation
      - dead-reckoning
      - --seed
      - "1"
    expose:
      - "14550/udp"
      - "14551/udp"
    deploy:
      resources:
        limits: {cpus: "0.5", memory: 512M}
    healthcheck:
      # every vehicle answers a heartbeat with its own, from its own system id: a short pymavlink
      # round trip per port proves each of them flies (one port up says nothing of the others)
      test:
        - CMD
        - python
        - -c
        - "from pymavlink import mavutil\nfor sysid, port in ((1, 14550), (2, 14551)):\n    m = mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}')\n    m.mav.heartbeat_send(type=6, autopilot=8, base_mode=0, custom_mode=0, system_status=0)\n    hb = m.recv_match(type='HEARTBEAT', blocking=True, timeout=4)\n    assert hb is not None and hb.get_srcSystem() == sysid, port\n    m.close()"
      interval: 10s
      timeout: 9s
      retries: 5

  planner:
    <<: *image
    command: ["gcs-plan", "serve", "--host", "0.0.0.0", "--port", "8000"]
    environment:
      GCS_DATABASE_URL: postgresql+psycopg://${GCS_DB_USER:-gcs}:${GCS_DB_PASSWORD:?set GCS_DB_PASSWORD}@postgres:5432/${GCS_DB_NAME:-gcs}
      GCS_API_KEYS: ${GCS_API_KEYS:?set GCS_API_KEYS to one or more comma-separated keys}
      GCS_EXECUTOR: local
      GCS_LOG_JSON: "true"
      GCS_VEHICLES: >-
        [{"name": "uav1", "connection": "udpout:emulator:14550", "system_id": 1},
         {"name": "uav2", "connection": "udpout:emulator:14551", "system_id": 2}]
    ports:
      - "${GCS_PUBLISH_ADDRESS:-127.0.0.1}:8000:8000"
    deploy:
      resources:
        # the planner's solver workers (one process pool per running job) are most of this
        limits: {cpus: "2.0", memory: 3G}
    depends_on:
      postgres:
        condition: service_healthy
      emulator:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=3)"]
      interval: 10s
      timeout: 5s
      retries: 6

volumes:
  pgdata:
