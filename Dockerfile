# The one image docker-compose.yml runs as planner and as emulator fleet.
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY gcs_planner ./gcs_planner
COPY sim ./sim
COPY mission_templates ./mission_templates
RUN pip install --no-cache-dir . \
    && useradd --system --uid 10001 --user-group --home-dir /app --no-create-home gcs \
    && chown gcs:gcs /app
# never root: a service reachable from the network runs with no more rights than it needs
USER gcs:gcs
EXPOSE 8000
CMD ["gcs-plan", "serve", "--host", "0.0.0.0"]
