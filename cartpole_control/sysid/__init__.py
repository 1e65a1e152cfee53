"""System identification from recorded trajectories (paper Sec. 3.2 and Appendix B).

- ``trajectories``: episodes from bags as (state, z, u) arrays, and sample budgets.
- ``fullstate``: least squares for (A, B) from full states, with C = [1, 0, l0, 0].
- ``arxhk``: an ARX model of order p by least squares, then Ho-Kalman to order n.
- ``n4sid``: subspace identification with CVA weighting (Van Overschee and De Moor 1994).
- ``linear_model``: the identified (A, B, C) with its provenance, saved as JSON.
"""
