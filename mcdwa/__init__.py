"""mcdwa: the Dynamic Window Approach and MC-DWA planner core (numpy + scipy only)."""
