# One hand found by stage 1 (segmentation and detection), in the pixel frame of the source image
# (origin at the top-left corner of the top-left pixel, u to the right, v down).

# Side enum: UNKNOWN (0, what a zeroed message holds) is never published; readers reject it.
uint8 UNKNOWN=0
uint8 LEFT=1
uint8 RIGHT=2

# Anatomical side of the hand as it appears in the (unmirrored) camera image: LEFT or RIGHT.
uint8 side

# Detection confidence in [0, 1] (unitless).
float32 score

# Axis-aligned bounding box in pixels: [u_min, v_min, u_max, v_max].
float32[4] box

# Value of this hand's pixels in HandSegmentation.mask (1 = left, 2 = right); 0 when there is no mask.
uint8 mask_label

# Optional landmarks from detectors that find them (MediaPipe): 21 x (u, v) pixels, row-major in the
# project's 21-point order (0 wrist, 1-4 thumb, 5-8 index, 9-12 middle, 13-16 ring, 17-20 pinky).
# Empty when the backend gives none.
float32[] landmarks

# Confidence of each landmark in [0, 1]: 21 values, or empty when landmarks is empty.
float32[] landmark_confidence

# Optional 3D landmarks from detectors that regress them (MediaPipe's "world" landmarks): 21 x (x, y, z)
# in metres, row-major in the 21-point order, origin near the hand's centre (not camera space: only the
# shape and orientation are meaningful), axes as the camera optical frame. Empty when the backend gives none.
float32[] world_landmarks

# Optional relative depth of each landmark from detectors that give one (MediaPipe's image-landmark z):
# 21 values in pixels of the source image's x scale, row-major in the 21-point order, any origin
# (MediaPipe's: the wrist), larger = farther from the camera. Stage 3 may blend it into the depth of
# MediaPipe's world landmarks (Canonical3DConfig.image_depth_weight). Empty when the backend gives none.
float32[] landmark_depth
