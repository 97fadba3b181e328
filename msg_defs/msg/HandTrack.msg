# Stage 4 output for one hand: the fitted MANO-compatible hand model, tracked over time.

# Side enum: UNKNOWN (0, what a zeroed message holds) is never published; readers reject it.
uint8 UNKNOWN=0
uint8 LEFT=1
uint8 RIGHT=2

uint8 STATE_NEW=0
uint8 STATE_TRACKING=1
uint8 STATE_LOST=2
uint8 STATE_FAILED=3
uint8 STATE_PREDICTED=4

# Anatomical side of the hand (LEFT or RIGHT).
uint8 side

# Confidence in [0, 1] that `side` is correct, from the evidence accumulated over the track's frames.
float32 side_confidence

# Track identifier, stable while the hand is tracked; a new id after the track was lost.
uint32 track_id

# STATE_NEW on the first frame of a track, STATE_TRACKING after (measured this frame), STATE_PREDICTED
# when the hand was not measured this frame and the joints are a prediction from the track's motion,
# STATE_LOST when the track ended, STATE_FAILED when the fit of this frame was rejected.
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

# The wrist frame in the camera optical frame (position in metres): origin at the wrist joint, x towards
# the middle MCP, z the palm normal pointing out of the palm (right-handed for both sides), y = z cross x.
geometry_msgs/Pose wrist_pose

# Hand size relative to the hand model's default (unitless; 1 = the model's key bone, wrist to middle MCP,
# of 10 cm for the open model). From one camera, distance scales with it.
float32 hand_scale

# Root-mean-square 2D reprojection error in pixels, over the keypoints that were used.
float32 residual_2d_px

# Root-mean-square error of the root-relative, key-bone-normalised 3D joints against the canonical input
# (unitless, key-bone units); negative when no 3D input was used.
float32 residual_3d

# Solver iterations spent on this frame, and wall time of the fit in milliseconds.
uint32 iterations
float32 fit_time_ms
