"""The experiment layer: what runs, scores and reports the study on top of the three packages.

The sweep driver and its report (sweep.py, sweep_report.py), the loop benchmark (bench.py,
bench_report.py, stage_floor.py) and the perception report (perception_report.py,
perception_figures.py). This subpackage may import cartpole_sim, cartpole_perception and
cartpole_control; nothing below it imports it (cartpole_sim/layering.py, test/test_layers.py).
"""
