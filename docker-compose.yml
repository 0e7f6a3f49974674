# gcs-planner in three containers: PostgreSQL, an emulated two-UAV fleet, and the planner service.
#   GCS_API_KEYS=$(openssl rand -hex 16) docker compose up --build
# The page is then at http://localhost:8000/ (enter the key there); the fleet flies what is uploaded.
name: gcs-planner

x-image: &image
  build:
    context: .
    dockerfile: Dockerfile
  image: gcs-planner:latest

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: gcs
      POSTGRES_PASSWORD: gcs
      POSTGRES_DB: gcs
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U gcs -d gcs"]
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
    healthcheck:
      # the emulator answers a heartbeat with its own; a short pymavlink round trip proves it flies
      test:
        - CMD
        - python
        - -c
        - "from pymavlink import mavutil; m = mavutil.mavlink_connection('udpout:127.0.0.1:14550'); m.mav.heartbeat_send(type=6, autopilot=8, base_mode=0, custom_mode=0, system_status=0); assert m.wait_heartbeat(timeout=5)"
      interval: 10s
      timeout: 8s
      retries: 5

  planner:
    <<: *image
    command: ["gcs-plan", "serve", "--host", "0.0.0.0", "--port", "8000"]
    environment:
      GCS_DATABASE_URL: postgresql+psycopg://gcs:gcs@postgres:5432/gcs
      GCS_API_KEYS: ${GCS_API_KEYS:?set GCS_API_KEYS to one or more comma-separated keys}
      GCS_EXECUTOR: local
      GCS_LOG_JSON: "true"
      GCS_VEHICLES: >-
        [{"name": "uav1", "connection": "udpout:emulator:14550", "system_id": 1},
         {"name": "uav2", "connection": "udpout:emulator:14551", "system_id": 2}]
    ports:
      - "8000:8000"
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
