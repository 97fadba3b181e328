rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 2766666667
  files:
  - duration:
      nanoseconds: 2766666667
    message_count: 504
    path: sample.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
  message_count: 504
  relative_file_paths:
  - sample.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 84
    topic_metadata:
      name: /camera/image_raw
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: 
        RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  - message_count: 84
    topic_metadata:
      name: /camera/camera_info
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/CameraInfo
      type_description_hash: 
        RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275
  - message_count: 84
    topic_metadata:
      name: /hands/gt/segmentation
      offered_qos_profiles: []
      serialization_format: cdr
      type: ego2hands_msgs/msg/HandSegmentation
      type_description_hash: 
        RIHS01_b0e46a0e1b2855cef8c8f447ad8ecdc7c0f65e87d0ad502a1abe97d054917bad
  - message_count: 84
    topic_metadata:
      name: /hands/gt/poses2d
      offered_qos_profiles: []
      serialization_format: cdr
      type: ego2hands_msgs/msg/HandPoses2D
      type_description_hash: 
        RIHS01_edc2eb508750bdfbcbd8b73c1621a9fb3e45364013e7dbb94da642994aad7b2c
  - message_count: 84
    topic_metadata:
      name: /hands/gt/canonical3d
      offered_qos_profiles: []
      serialization_format: cdr
      type: ego2hands_msgs/msg/HandPoses3DCanonical
      type_description_hash: 
        RIHS01_b61e4e49276d05ebe86a4dbf1bb03f06f3a372885360c1c905f0e53b792e5db1
  - message_count: 84
    topic_metadata:
      name: /hands/gt/tracks
      offered_qos_profiles: []
      serialization_format: cdr
      type: ego2hands_msgs/msg/HandTracks
      type_description_hash: 
        RIHS01_f509205f245ebf133b850531584e460dd0ff50f1255b140f5b03cbe92d957005
  version: 9
