# Today's behaviour, kept for Table II: no re-planning, no recoveries; the episode's own
# end conditions (goal within the run's goal tolerance, stuck after 0.5 m in 10 s).
name: none
description: "no navigator: the local planner alone, on one global path (Table II)"
planner_frequency: 0.0
replan_on_blocked: false
goal: {}
progress: {}
recoveries: []
