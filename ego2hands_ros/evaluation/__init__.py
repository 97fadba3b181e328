# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Offline evaluation of bags against their ground truth (``ego2hands eval bag``).

``bag_eval`` reads and matches, ``offline`` runs the pipeline in-process on a bag's images,
``report`` writes the Markdown/JSON report and the PCK curve PNGs. Metric functions live in
:mod:`ego2hands_ros.core.metrics.pose_eval`.
"""
