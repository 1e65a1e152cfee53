"""The control report and the studies behind it (Tab. 2, Fig. 4, the identification check, the
noise studies, the ARXHK study, the SAC report), their cache, and the shipped controller of a
cell as the studies load it.
"""
