# Stage 3 output for one image.

# Stamp and frame_id of the source image.
std_msgs/Header header

# The hands: at most one LEFT and one RIGHT.
HandKeypoints3D[] hands
