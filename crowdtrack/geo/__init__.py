"""Geometry: the camera model, ground coordinates and WGS84."""
