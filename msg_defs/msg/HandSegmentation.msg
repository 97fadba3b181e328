# Stage 1 output for one image: both hands' masks, energies and detections.

# Stamp and frame_id of the source image.
std_msgs/Header header

# Label image of the source image's size, encoding mono8: 0 background, 1 left hand, 2 right hand.
# Empty (width = height = 0) when the backend gives no mask.
sensor_msgs/Image mask

# Per-hand energy (the paper's energy head), encoding 8UC2 of the source image's size: channel 0 left,
# channel 1 right, value = round(255 * energy), energy in [0, 1]. Empty when the backend gives none.
sensor_msgs/Image energy

# The detected hands: at most one LEFT and one RIGHT.
HandDetection[] hands
