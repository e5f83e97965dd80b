"""The two thin surfaces over the planner core: the REST API (``app.api``) and the viser viewer."""
