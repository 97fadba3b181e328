"""pose2d."""
