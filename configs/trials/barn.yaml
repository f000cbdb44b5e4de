# The BARN challenge protocol (the-barn-challenge run.py). Start, goal (10 m ahead), the 1 m success radius
# and the 100 s simulated-time limit come with each BARN world; this preset adds that the first collision ends
# the trial and that the clock of the time to goal starts once the robot has moved 0.1 m.
# The BARN score (OT / clip(AT, 2 OT, 8 OT), OT = reference path / 2 m/s) is in every trial's metrics.json.
#   simnav trial --world barn:N --config configs/trials/barn.yaml
trial:
  end_on_collision: true
  motion_start_m: 0.1
  # BARN has no "stuck" outcome: a robot that makes no 0.25 m of progress for 30 s would time out anyway;
  # ending it early is reported as `stuck` and scores 0 like a timeout.
  stuck_time_s: 30.0
