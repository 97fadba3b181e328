# Parameters of canonical3d_node (overrides; defaults and descriptions live in Canonical3DConfig).
/**/canonical3d_node:
  ros__parameters:
    view: ego                   # ego | third: which committed weights to use when `weights` is ''
    weights: ""
    num_threads: 1
