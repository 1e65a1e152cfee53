"""The plant without ROS: the cartpole's equations and linearization (model), its URDF and PyBullet
world (urdf, physics), the head-on camera (camera), the episode rules of Sec. 3.1 (episode), the
fixation depth (fixation), all of them in one object (simulation) and as a Gymnasium env (env).
The bottom room of the project: it imports nothing of it.
"""
