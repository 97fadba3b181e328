# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The ``ego2hands bench`` commands: measurements of the real code on this machine.

One module per command: ``vision`` (ms per frame per stage), ``manofit`` (solver accuracy and
speed), ``metric-depth`` (camera-space error sources), ``pipeline`` (end-to-end fps, latency,
drops), ``soak`` (memory and drops over minutes), ``transport`` (cross-process message cost) and
``fuzz`` (damaged bags through every bag consumer). Each states what it idealises.
"""
