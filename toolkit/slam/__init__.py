"""Nav-SLAM: RGB-D visual SLAM with ORB features, a GTSAM back end and an OctoMap navigation map.

``NavSLAM.track(rgb, depth, t)`` is the online API; ``safenav slam SEQUENCE_DIR`` runs it on a TUM
RGB-D folder. See docs/slam.md.
"""
