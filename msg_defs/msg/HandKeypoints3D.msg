# Stage 3 output for one hand: the 3D canonical pose.

# Side enum: UNKNOWN (0, what a zeroed message holds) is never published; readers reject it.
uint8 UNKNOWN=0
uint8 LEFT=1
uint8 RIGHT=2

# Anatomical side of the hand (LEFT or RIGHT).
uint8 side

# 21 x (x, y, z) joints, row-major, in the project's 21-point order: root-relative (middle MCP, joint 9,
# at the origin) and scaled so that the key bone (wrist to middle MCP) has length 1 (unitless).
# Axes are those of the camera optical frame (x right, y down, z forward). Joints are given for the
# hand's real side (a left hand is not mirrored).
float32[63] joints

# Per-joint confidence in [0, 1], carried over from the 2D keypoints.
float32[21] confidence

# Which estimate produced the joints: "network" (the paper's heatmap-to-3D network), "mediapipe"
# (MediaPipe's world landmarks, normalised) or "fused" (both combined).
string source
