"""Kinect v1: the camera model, percept frames, sources (live, fakenect, simulator)."""
