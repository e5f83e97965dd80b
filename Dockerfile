# mcdwa: the 3D playground (viser, port 8080) and the REST API (uvicorn, port 8000).
#   docker build -t mcdwa . && docker run --rm -p 8080:8080 -p 8000:8000 mcdwa
#
# Inside the container both servers bind 0.0.0.0 (all interfaces), so `-p` can publish
# them; `docker run -p 127.0.0.1:8000:8000 ...` keeps them on the host's loopback. The
# API answers only requests whose Host header is in MCDWA_ALLOWED_HOSTS (a DNS-rebinding
# guard; default the loopback names a browser on the host uses). Serving it to a network
# under a name: docker run -e MCDWA_ALLOWED_HOSTS=planner.example.org,localhost ...
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 \
    MCDWA_ALLOWED_HOSTS=localhost,127.0.0.1,[::1]
WORKDIR /opt/mcdwa
COPY . .
# A regular install: the maps and the landing page are package data, as .ci/wheel-check checks.
RUN pip install -q '.[serve]'
EXPOSE 8080 8000
# Shell form, so that the variable is read when the container starts.
CMD mcdwa serve --host 0.0.0.0 --allowed-hosts "$MCDWA_ALLOWED_HOSTS"
