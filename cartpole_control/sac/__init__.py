"""SAC on the z history (paper Sec. 3.3, Appendix F): the observation (z_history, z_features),
the training env (z_history_env), the networks, resumable training with early stopping
(training, episode_log), the full-state reference (state_baseline), the paper's recipe and the
ladder of departures (protocol), and the trained policy at run time (policy).
"""
