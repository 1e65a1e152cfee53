"""Controllers run in-process on the project's Simulation: episodes and rewards (rollout), the
maximum stabilized initial angle by bisection (stabilized_angle). Any object with
reset()/act(z) is a controller here.
"""
