# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The project's typed errors: :class:`Ego2HandsError` and one subclass per kind of failure.

The kinds: bad input (InputError, and CalibrationError for camera intrinsics), weights that do not
load (ModelLoadError), bags that cannot be read or written (BagError), and fits that cannot be
performed (FitError).

Every error a user can cause derives from :class:`Ego2HandsError`; the CLI prints its message as
one ``error: ...`` line and exits non-zero, and nodes log it as a warning and drop the offending
message. Messages name the bad value and, where there is one, the fix.
"""

from __future__ import annotations


class Ego2HandsError(Exception):
    """Base class of all errors raised on purpose by ego2hands_ros."""


class InputError(Ego2HandsError, ValueError):
    """Bad input data: wrong shape, NaN/inf values, empty image, unknown encoding, ..."""


class CalibrationError(InputError):
    """Bad camera intrinsics: singular or non-finite K, focal length <= 0, missing CameraInfo."""


class ModelLoadError(Ego2HandsError):
    """A weights/model file is missing, unreadable, or does not match the expected layout."""


class BagError(Ego2HandsError):
    """A bag cannot be read or written: missing metadata, truncated file, unknown type, ..."""


class FitError(Ego2HandsError):
    """A fit could not be performed (not enough valid joints, degenerate input)."""
