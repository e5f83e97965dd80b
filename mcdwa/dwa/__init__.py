"""The DWA planner: parameters, dynamic window, score terms, evaluation, presets."""
