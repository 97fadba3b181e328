# Parameters of segmentation_node (overrides; defaults and descriptions live in SegmentationConfig).
/**/segmentation_node:
  ros__parameters:
    backend: mediapipe          # mediapipe | ego2hands | icnet (the last two need `weights`)
    weights: ""                 # checkpoint path; '' = the embedded default
    energy_threshold: 0.5       # tau for boxes from the energy map (networks)
    morph_kernel: 3
    with_masks: false           # mediapipe: landmark-drawn masks (on for a 4-channel HRNet / display)
