"""The grasp: one grasp's sequence, dataset plans, running a plan, waypoints, jog commands."""
