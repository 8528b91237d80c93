rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 20000000000
  files:
  - duration:
      nanoseconds: 20000000000
    message_count: 7007
    path: indoor.db3
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
  message_count: 7007
  relative_file_paths:
  - indoor.db3
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  storage_identifier: sqlite3
  topics_with_message_count:
  - message_count: 1
    topic_metadata:
      name: /tf_static
      offered_qos_profiles: ''
      serialization_format: cdr
      type: tf2_msgs/msg/TFMessage
      type_description_hash: 
        RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087
  - message_count: 1001
    topic_metadata:
      name: /odom
      offered_qos_profiles: ''
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 1001
    topic_metadata:
      name: /tf
      offered_qos_profiles: ''
      serialization_format: cdr
      type: tf2_msgs/msg/TFMessage
      type_description_hash: 
        RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087
  - message_count: 201
    topic_metadata:
      name: /lidar_front/scan
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/LaserScan
      type_description_hash: 
        RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828
  - message_count: 201
    topic_metadata:
      name: /ultrasonic/front_left_corner/echoes
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/MultiEchoRange
      type_description_hash: 
        RIHS01_a94c96721f7899006c82ebf6148eeb4de5b4f653e5b25a7aa020eb6d1cad6821
  - message_count: 201
    topic_metadata:
      name: /ultrasonic/front_left_corner/range
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Range
      type_description_hash: 
        RIHS01_9430b1915b94d4268ff903679e8ecd09b6a67d331bd028738ec1eeb592891ebd
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/front_left/echoes
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/MultiEchoRange
      type_description_hash: 
        RIHS01_a94c96721f7899006c82ebf6148eeb4de5b4f653e5b25a7aa020eb6d1cad6821
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/front_left/range
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Range
      type_description_hash: 
        RIHS01_9430b1915b94d4268ff903679e8ecd09b6a67d331bd028738ec1eeb592891ebd
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/front_right/echoes
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/MultiEchoRange
      type_description_hash: 
        RIHS01_a94c96721f7899006c82ebf6148eeb4de5b4f653e5b25a7aa020eb6d1cad6821
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/front_right/range
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Range
      type_description_hash: 
        RIHS01_9430b1915b94d4268ff903679e8ecd09b6a67d331bd028738ec1eeb592891ebd
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/front_right_corner/echoes
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/MultiEchoRange
      type_description_hash: 
        RIHS01_a94c96721f7899006c82ebf6148eeb4de5b4f653e5b25a7aa020eb6d1cad6821
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/front_right_corner/range
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Range
      type_description_hash: 
        RIHS01_9430b1915b94d4268ff903679e8ecd09b6a67d331bd028738ec1eeb592891ebd
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/rear_left_corner/echoes
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/MultiEchoRange
      type_description_hash: 
        RIHS01_a94c96721f7899006c82ebf6148eeb4de5b4f653e5b25a7aa020eb6d1cad6821
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/rear_left_corner/range
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Range
      type_description_hash: 
        RIHS01_9430b1915b94d4268ff903679e8ecd09b6a67d331bd028738ec1eeb592891ebd
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/rear_left/echoes
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/MultiEchoRange
      type_description_hash: 
        RIHS01_a94c96721f7899006c82ebf6148eeb4de5b4f653e5b25a7aa020eb6d1cad6821
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/rear_left/range
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Range
      type_description_hash: 
        RIHS01_9430b1915b94d4268ff903679e8ecd09b6a67d331bd028738ec1eeb592891ebd
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/rear_right/echoes
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/MultiEchoRange
      type_description_hash: 
        RIHS01_a94c96721f7899006c82ebf6148eeb4de5b4f653e5b25a7aa020eb6d1cad6821
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/rear_right/range
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Range
      type_description_hash: 
        RIHS01_9430b1915b94d4268ff903679e8ecd09b6a67d331bd028738ec1eeb592891ebd
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/rear_right_corner/echoes
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/MultiEchoRange
      type_description_hash: 
        RIHS01_a94c96721f7899006c82ebf6148eeb4de5b4f653e5b25a7aa020eb6d1cad6821
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/rear_right_corner/range
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Range
      type_description_hash: 
        RIHS01_9430b1915b94d4268ff903679e8ecd09b6a67d331bd028738ec1eeb592891ebd
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/left_front/echoes
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/MultiEchoRange
      type_description_hash: 
        RIHS01_a94c96721f7899006c82ebf6148eeb4de5b4f653e5b25a7aa020eb6d1cad6821
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/left_front/range
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Range
      type_description_hash: 
        RIHS01_9430b1915b94d4268ff903679e8ecd09b6a67d331bd028738ec1eeb592891ebd
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/left_rear/echoes
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/MultiEchoRange
      type_description_hash: 
        RIHS01_a94c96721f7899006c82ebf6148eeb4de5b4f653e5b25a7aa020eb6d1cad6821
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/left_rear/range
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Range
      type_description_hash: 
        RIHS01_9430b1915b94d4268ff903679e8ecd09b6a67d331bd028738ec1eeb592891ebd
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/right_front/echoes
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/MultiEchoRange
      type_description_hash: 
        RIHS01_a94c96721f7899006c82ebf6148eeb4de5b4f653e5b25a7aa020eb6d1cad6821
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/right_front/range
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Range
      type_description_hash: 
        RIHS01_9430b1915b94d4268ff903679e8ecd09b6a67d331bd028738ec1eeb592891ebd
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/right_rear/echoes
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/MultiEchoRange
      type_description_hash: 
        RIHS01_a94c96721f7899006c82ebf6148eeb4de5b4f653e5b25a7aa020eb6d1cad6821
  - message_count: 200
    topic_metadata:
      name: /ultrasonic/right_rear/range
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Range
      type_description_hash: 
        RIHS01_9430b1915b94d4268ff903679e8ecd09b6a67d331bd028738ec1eeb592891ebd
  - message_count: 1
    topic_metadata:
      name: /ground_truth
      offered_qos_profiles: ''
      serialization_format: cdr
      type: fencesctl_msgs/msg/GroundTruth
      type_description_hash: 
        RIHS01_22f25cd9a4621b1b8f05b8c2884c915e17dab2f36d3ed7264ba13084cd0ded80
  version: 8
