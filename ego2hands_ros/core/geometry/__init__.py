"""Geometry shared by the stages: square crops and their affines, heatmap rendering and decoding."""

from .crop import CropTransform, square_crop_transform
from .heatmaps import decode_heatmaps, render_heatmaps

__all__ = ["CropTransform", "square_crop_transform", "decode_heatmaps", "render_heatmaps"]
