# Stage 2 output for one image.

# Stamp and frame_id of the source image.
std_msgs/Header header

# Size of the source image in pixels.
uint32 image_width
uint32 image_height

# The hands: at most one LEFT and one RIGHT.
HandKeypoints2D[] hands
