"""The controller nodes: a base node (episode resets, measurement in, stamped force out) and one
thin node per controller (hinf, sac, lqr, zero, excitation), each over a reset()/act() object.
"""
