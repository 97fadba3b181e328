# Stage 2 output for one hand: 21 keypoints in the source image and the 2D heatmaps they came from.

# Side enum: UNKNOWN (0, what a zeroed message holds) is never published; readers reject it.
uint8 UNKNOWN=0
uint8 LEFT=1
uint8 RIGHT=2

# Anatomical side of the hand (LEFT or RIGHT), as in HandDetection.
uint8 side

# Hand-level confidence in [0, 1].
float32 score

# 21 x (u, v) keypoints in pixels of the source image, row-major, in the project's 21-point order.
float32[42] keypoints

# Per-keypoint confidence in [0, 1]; 0 marks a missing keypoint.
float32[21] confidence

# Side length in pixels of the square heatmaps (56), or 0 when heatmaps is empty.
uint16 heatmap_size

# 21 heatmaps of heatmap_size x heatmap_size, float32 in [0, 1], row-major (joint, row v, column u),
# sampled in the hand crop. Left hands are stored mirrored, as right hands (crop_to_image then has a
# negative determinant).
# Empty when not published (parameter publish_heatmaps false).
float32[] heatmaps

# 2x3 affine, row-major, from heatmap pixel coordinates (u, v, 1) to source image pixels
# (image_uv = A * [u, v, 1]); it includes the mirroring of left hands.
float64[6] crop_to_image

# Optional 3D landmarks passed through from the 2D backend when it regresses them (MediaPipe's "world"
# landmarks, as in HandDetection.world_landmarks): 63 values in metres, hand-centred, camera-aligned axes.
# Stage 3 may use them as its canonical source. Empty when there are none.
float32[] world_landmarks

# Optional relative depth of each keypoint passed through from the 2D backend (as in
# HandDetection.landmark_depth): 21 values in pixels of the source image's x scale, larger = farther.
# Empty when there are none.
float32[] landmark_depth
