# Stage 4 output for one image: both hands' tracks.

# Stamp and frame_id of the source image (the camera optical frame).
std_msgs/Header header

# Which hand model produced the parameters: "open" (the built-in licence-free model) or "mano".
string model

# The hands: at most one LEFT and one RIGHT.
HandTrack[] hands
