"""The live view: the running graph served over the Foxglove WebSocket protocol (view: the plain
part; view_node: the ROS node; client: a minimal client for checks). An optional node of the
graph, beside the recorder; docs/live_view.md.
"""
