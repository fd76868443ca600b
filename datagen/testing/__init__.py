"""Test fixtures shipped with the library (for tests, not for making data): a real RGB-D capture
from an installed package written as an RGB-D frame folder (real_capture)."""
