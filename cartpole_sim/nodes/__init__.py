"""The sim node: cartpole_sim.plant.simulation.Simulation wired to topics and parameters over the
runtime's plain parts. (The perception and controller nodes live in their own packages.)
"""
