"""Test fixtures shipped with the library (for tests and benchmarks, not for making data): RGB-D
frames of known geometry rendered as a sensor would see them (sensor_frames), and a real RGB-D
capture from an installed package written as an RGB-D frame folder (real_capture)."""
