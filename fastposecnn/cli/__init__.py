"""Command-line entry points of fastposecnn (thin wrappers around library functions)."""
