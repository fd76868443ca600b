"""FastPoseCNN: real-time category-level 6D pose and size from one RGB image (torch)."""
