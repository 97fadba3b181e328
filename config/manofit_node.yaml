# Parameters of manofit_node (overrides; defaults and descriptions live in ManoFitConfig).
/**/manofit_node:
  ros__parameters:
    solver: fast                # fast (Levenberg-Marquardt) | adam (the paper's schedule, slow)
    mano_path: ""               # MANO_RIGHT.pkl or its folder; '' = the open hand model
    publish_annotated: true
    publish_markers: true
