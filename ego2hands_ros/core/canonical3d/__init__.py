"""canonical3d."""
