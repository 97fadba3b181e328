"""Geometry shared by the stages: square crops and their affines, heatmap rendering and decoding, the
stage-3 heatmap contract, hand frames."""

from .crop import CropTransform, square_crop_transform
from .frames import wrist_frame
from .heatmaps import decode_heatmaps, render_heatmaps

__all__ = ["CropTransform", "square_crop_transform", "decode_heatmaps", "render_heatmaps", "wrist_frame"]
