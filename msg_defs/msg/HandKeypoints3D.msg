# Stage 3 output for one hand: the 3D canonical pose.

uint8 LEFT=0
uint8 RIGHT=1

# Anatomical side of the hand (LEFT or RIGHT).
uint8 side

# 21 x (x, y, z) joints, row-major, in the project's 21-point order: root-relative (middle MCP, joint 9,
# at the origin) and scaled so that the key bone (wrist to middle MCP) has length 1 (unitless).
# Axes are those of the camera optical frame (x right, y down, z forward). Joints are given for the
# hand's real side (a left hand is not mirrored).
float32[63] joints

# Per-joint confidence in [0, 1], carried over from the 2D keypoints.
float32[21] confidence
