# The one image docker-compose.yml runs as planner and as emulator fleet.
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY gcs_planner ./gcs_planner
COPY sim ./sim
COPY mission_templates ./mission_templates
RUN pip install --no-cache-dir .
EXPOSE 8000
CMD ["gcs-plan", "serve", "--host", "0.0.0.0"]
