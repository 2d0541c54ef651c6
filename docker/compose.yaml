# docker compose -f docker/compose.yaml up --build
# api (FastAPI + scheduled ingestion of ./ingest), Dask scheduler + worker (jobs), PostgreSQL.
# Put API keys in docker/.env:  SHM_API_KEYS=change-me-admin:admin,change-me-writer:write
name: stay-cable-shm

x-app: &app
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: stay-cable-shm:latest
  environment: &app-env
    SHM_DATABASE_URL: postgresql+psycopg://shm:${POSTGRES_PASSWORD:-shm}@db:5432/shm
    SHM_DASK_ADDRESS: tcp://scheduler:8786
  restart: unless-stopped

services:
  db:
    image: postgres:16-alpine
    environment:
      POSTGRES_USER: shm
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-shm}
      POSTGRES_DB: shm
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U shm -d shm"]
      interval: 5s
      timeout: 5s
      retries: 20
    restart: unless-stopped

  scheduler:
    <<: *app
    command: ["dask", "scheduler", "--port", "8786", "--dashboard-address", ":8787"]
    healthcheck:
      test: ["CMD", "python", "-c", "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8787/health', timeout=4).status == 200 else 1)"]
      interval: 10s
      timeout: 5s
      retries: 10

  worker:
    <<: *app
    # one single-threaded worker process per container: scale with --scale worker=N
    command: ["dask", "worker", "tcp://scheduler:8786", "--nworkers", "1", "--nthreads", "1",
              "--dashboard-address", ":8788"]
    depends_on:
      scheduler: {condition: service_healthy}
      db: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8788/health', timeout=4).status == 200 else 1)"]
      interval: 10s
      timeout: 5s
      retries: 10

  api:
    <<: *app
    environment:
      <<: *app-env
      SHM_API_KEYS: ${SHM_API_KEYS:-}
      SHM_INGEST_DIR: /ingest
      SHM_INGEST_INTERVAL_S: ${SHM_INGEST_INTERVAL_S:-30}
    command: ["shm", "serve", "--host", "0.0.0.0", "--port", "8000"]
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - ./ingest:/ingest
    depends_on:
      db: {condition: service_healthy}
      scheduler: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=4).status == 200 else 1)"]
      interval: 15s
      timeout: 5s
      start_period: 30s
      retries: 3

volumes:
  pgdata:
