# stay-cable-shm: API, scheduled ingestion and Dask workers from one image.
# Build from the repository root:  docker build -f docker/Dockerfile -t stay-cable-shm .
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# an unprivileged user owns only the data and ingest folders
RUN groupadd --system shm && useradd --system --gid shm --home-dir /app --no-create-home \
        --shell /usr/sbin/nologin shm

WORKDIR /app
COPY pyproject.toml README.md ./
COPY model ./model
COPY service ./service
COPY migrations ./migrations
# editable install: the migrations/ folder next to service/ is where `shm db upgrade` finds it
RUN pip install -e . \
    && mkdir -p /data /ingest \
    && chown shm:shm /data /ingest

USER shm
ENV SHM_DATABASE_URL=sqlite:////data/shm.db
VOLUME ["/data", "/ingest"]
EXPOSE 8000

HEALTHCHECK --interval=15s --timeout=5s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=4).status == 200 else 1)"]

# migrates the database, then serves (uvicorn) on all interfaces of the container
CMD ["shm", "serve", "--host", "0.0.0.0", "--port", "8000"]
