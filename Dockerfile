# flatcad HTTP service: uvicorn serving service.app:app, results cached in SQLite on /data.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    FLATCAD_CACHE_PATH=/data/flatcad-cache.sqlite3

WORKDIR /app
COPY pyproject.toml README.md ./
COPY cad ./cad
COPY bezier ./bezier
COPY models ./models
COPY service ./service
RUN pip install . \
    && useradd --create-home --uid 10001 flatcad \
    && mkdir -p /data \
    && chown flatcad:flatcad /data

USER flatcad
VOLUME ["/data"]
EXPOSE 8000

CMD ["uvicorn", "service.app:app", "--http", "service.protocol:ProbeFirstProtocol", "--host", "0.0.0.0", "--port", "8000"]
