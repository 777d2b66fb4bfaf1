"""Lidar scans + vessel poses -> obstacle polygons (clustered, Douglas-Peucker simplified)."""
