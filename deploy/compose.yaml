# The service, a Dask scheduler and N workers, all from the one image (deploy/Containerfile), so
# every worker runs the same package version as the service (it refuses a cluster that does
# not: GET /api/v1/ready -> 503 with detail.cluster, and jobs fail with that message).
#
#   podman build -f deploy/Containerfile -t cdpr-service .        # or docker build
#   echo "a-long-random-token" > deploy/cdpr_token                   # the bearer token
#   podman-compose -f deploy/compose.yaml up -d --scale worker=4     # or docker compose
#
# Workspace jobs then fan out: every job's chunks are Dask tasks spread over the workers
# (docs/cluster.md). One worker process per container, one thread each: scale with --scale.
name: cdpr

x-image: &image
  image: localhost/cdpr-service:latest
  environment: &env
    OMP_NUM_THREADS: "1"          # one BLAS thread per worker process: the cores are the workers
    OPENBLAS_NUM_THREADS: "1"
    MKL_NUM_THREADS: "1"
    MPLBACKEND: Agg

services:
  scheduler:
    <<: *image
    entrypoint: ["dask", "scheduler", "--host", "0.0.0.0", "--port", "8786",
                 "--dashboard-address", ":8787"]
    ports: ["127.0.0.1:8787:8787"]      # the Dask dashboard, loopback only
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 8786), 2)"]
      interval: 10s
      retries: 5

  worker:
    <<: *image
    entrypoint: ["dask", "worker", "tcp://scheduler:8786", "--nworkers", "1", "--nthreads", "1",
                 "--memory-limit", "2GiB", "--no-dashboard"]
    environment:                        # quiet housekeeping: ~0.3 % of a core idle, not ~4 %
      <<: *env
      DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED: "False"
      DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL: "1s"
      DASK_DISTRIBUTED__ADMIN__SYSTEM_MONITOR__INTERVAL: "5s"
    depends_on:
      scheduler:
        condition: service_healthy
    healthcheck:
      disable: true                     # the image's check probes the service port
    deploy:
      replicas: 2                       # N workers (or --scale worker=N)
    restart: unless-stopped             # a killed worker comes back; its tasks are rescheduled

  service:
    <<: *image
    environment:
      <<: *env
      CDPR_DASK_SCHEDULER: tcp://scheduler:8786
      CDPR_TOKEN_FILE: /run/secrets/cdpr_token
      CDPR_DB_PATH: /var/lib/cdpr/cdpr.sqlite3
      CDPR_HOST: 0.0.0.0
      CDPR_MAX_GRID_POINTS: "10000000"     # positions of one job (the server holds O(positions))
      CDPR_MAX_JOB_POSES: "1000000000"     # positions × orientations of an orientation map
      CDPR_DASK_TASK_POSES: "262144"       # poses per Dask task (~0.3-1 s on one core)
      CDPR_DASK_RETRIES: "2"
    secrets: [cdpr_token]
    volumes: ["cdpr-data:/var/lib/cdpr"]
    ports: ["8000:8000"]
    depends_on:
      scheduler:
        condition: service_healthy
    restart: unless-stopped

secrets:
  cdpr_token:
    file: ./cdpr_token

volumes:
  cdpr-data:
