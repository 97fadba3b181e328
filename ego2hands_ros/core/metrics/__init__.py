# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Evaluation metrics: PCK curves and their AUC, EPE, alignment protocols."""

from .pck import auc, epe, pck_curve

__all__ = ["auc", "epe", "pck_curve"]
