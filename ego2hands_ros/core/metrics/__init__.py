"""Evaluation metrics: PCK curves and their AUC, EPE, alignment protocols."""

from .pck import auc, epe, pck_curve

__all__ = ["auc", "epe", "pck_curve"]
