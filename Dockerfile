# mcdwa: the 3D playground (viser, port 8080) and the REST API (uvicorn, port 8000).
#   docker build -t mcdwa . && docker run --rm -p 8080:8080 -p 8000:8000 mcdwa
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1
WORKDIR /opt/mcdwa
COPY . .
# A regular install: the maps and the landing page are package data, as .ci/wheel-check checks.
RUN pip install -q '.[serve]'
EXPOSE 8080 8000
CMD ["mcdwa", "serve", "--host", "0.0.0.0"]
