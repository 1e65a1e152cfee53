"""Model-based control: Theorem 1's bound (limits), H-infinity synthesis (hinf_synthesis) with
its weights (weight_selection), from data to a checked controller (design), shipped files
(shipping), the controller at run time (hinf), the LQR oracle (lqr) and the zero controller.
"""
