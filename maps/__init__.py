"""The bundled map suite as package data: installed as ``mcdwa.bundled_maps`` (pyproject.toml)."""
