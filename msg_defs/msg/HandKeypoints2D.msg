# Stage 2 output for one hand: 21 keypoints in the source image and the 2D heatmaps they came from.

uint8 LEFT=0
uint8 RIGHT=1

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
# sampled in the hand crop. Left hands are stored mirrored, as right hands (see mirrored).
# Empty when not published (parameter publish_heatmaps false).
float32[] heatmaps

# 2x3 affine, row-major, from heatmap pixel coordinates (u, v, 1) to source image pixels
# (image_uv = A * [u, v, 1]); it includes the mirroring of left hands.
float64[6] crop_to_image

# True when the heatmaps are mirrored horizontally (left hands processed as right hands).
bool mirrored
