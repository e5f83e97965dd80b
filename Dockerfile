# mcdwa: the 3D playground (viser, port 8080) and the REST API (uvicorn, port 8000).
#   docker build -t mcdwa . && docker run --rm -p 8080:8080 -p 8000:8000 mcdwa
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1
WORKDIR /opt/mcdwa
COPY . .
# Installed the README's way (editable, so the bundled maps/ of the checkout are found).
RUN pip install -q -e '.[serve]'
EXPOSE 8080 8000
CMD ["mcdwa", "serve", "--host", "0.0.0.0"]
