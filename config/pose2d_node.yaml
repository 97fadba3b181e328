# Parameters of pose2d_node (overrides; defaults and descriptions live in Pose2DConfig).
/**/pose2d_node:
  ros__parameters:
    backend: mediapipe          # mediapipe | hrnet (hrnet needs `weights`)
    weights: ""
    publish_heatmaps: false     # 21x56x56 float32 per hand in hands/poses2d (debug; 264 KB/hand)
