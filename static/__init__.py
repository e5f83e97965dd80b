"""The API's landing page as package data: installed as ``app.static`` (pyproject.toml)."""
