"""handmodel."""
