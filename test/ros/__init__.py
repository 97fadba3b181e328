# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0
