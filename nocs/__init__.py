"""The NOCS conventions every other package shares: categories, cameras, pose helpers, file formats."""

__version__ = "0.1.0"
