"""manofit."""
