# Stage 4 output for one hand: the fitted MANO-compatible hand model, tracked over time.

uint8 LEFT=0
uint8 RIGHT=1

uint8 STATE_NEW=0
uint8 STATE_TRACKING=1
uint8 STATE_LOST=2
uint8 STATE_FAILED=3

# Anatomical side of the hand (LEFT or RIGHT).
uint8 side

# Track identifier, stable while the hand is tracked; a new id after the track was lost.
uint32 track_id

# STATE_NEW on the first frame of a track, STATE_TRACKING after, STATE_LOST when the hand was not
# observed (parameters of the last fit kept), STATE_FAILED when the fit of this frame was rejected.
uint8 state

# Shape coefficients (unitless), MANO's 10 betas.
float32[10] shape

# Articulation: 15 joints x axis-angle (radians) in MANO's local joint frames and native joint order
# (index, middle, pinky, ring, thumb; 3 joints each). With a MANO file, relative to its hands_mean.
float32[45] pose

# Global orientation of the hand, axis-angle (radians), in the camera optical frame.
float32[3] global_orient

# Translation of the hand model in metres, in the camera optical frame (x right, y down, z forward).
float32[3] translation

# The 21 joints in metres, camera optical frame, project's 21-point order.
geometry_msgs/Point[21] joints

# Root-mean-square 2D reprojection error in pixels, over the keypoints that were used.
float32 residual_2d_px

# Root-mean-square error of the root-relative, key-bone-normalised 3D joints against the canonical input
# (unitless, key-bone units); negative when no 3D input was used.
float32 residual_3d

# Solver iterations spent on this frame, and wall time of the fit in milliseconds.
uint32 iterations
float32 fit_time_ms
