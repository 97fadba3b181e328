# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The annotation tool of the paper as a local web page (``ego2hands annotate DIR_OR_BAG``).

:mod:`.session` holds the data and the hand-model actions (forward, supervised fit, estimate,
save); :mod:`.app` serves them as a JSON API with Flask, and ``static/`` holds the page (plain
HTML, JS and CSS, shipped with the package: nothing to build). See docs/annotate.md.
"""

from __future__ import annotations

from .session import Session, open_session

__all__ = ["Session", "open_session"]
