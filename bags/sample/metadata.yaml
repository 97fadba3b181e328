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
        RIHS01_5b1e264f0541fec01a6432a6aedfafe5c74f92fb8ef591ff6e7ffb6f775aca38
  - message_count: 84
    topic_metadata:
      name: /hands/gt/poses2d
      offered_qos_profiles: []
      serialization_format: cdr
      type: ego2hands_msgs/msg/HandPoses2D
      type_description_hash: 
        RIHS01_259084965865df865dc0f9c3da4482f168bff2d8d6e959f856c6a8709724f3e6
  - message_count: 84
    topic_metadata:
      name: /hands/gt/canonical3d
      offered_qos_profiles: []
      serialization_format: cdr
      type: ego2hands_msgs/msg/HandPoses3DCanonical
      type_description_hash: 
        RIHS01_ffb2dd0fa619a85f246af9d2e6c7000987beed8f65a60e83933e0a253e593ecc
  - message_count: 84
    topic_metadata:
      name: /hands/gt/tracks
      offered_qos_profiles: []
      serialization_format: cdr
      type: ego2hands_msgs/msg/HandTracks
      type_description_hash: 
        RIHS01_e445f0afa048d362274194c3794b7372d5f0012406d76a29178e1cde325cb970
  version: 9
