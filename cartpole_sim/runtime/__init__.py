"""The graph runtime: the wire protocol (topics, QoS, episode events), which run a message
belongs to, the sim loop's parts without ROS (handshake, stepping, watchdog, recorder flow,
counters), how node processes start and stop, ROS domains, and the launcher of a whole graph
(graph.run_graph).
"""
