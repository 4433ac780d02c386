rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 8794000000
  files:
  - duration:
      nanoseconds: 8794000000
    message_count: 3682
    path: movable_on_line.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 3682
  relative_file_paths:
  - movable_on_line.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 880
    topic_metadata:
      name: /planner/intent
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: imp_msgs/msg/MotionIntent
      type_description_hash: 
        RIHS01_33386bc503f1ec8c5f6ce8da2887c89aef9d5d40053654d1167a25fced7c138a
  - message_count: 1758
    topic_metadata:
      name: /skin/taxels
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: imp_msgs/msg/TaxelArray
      type_description_hash: 
        RIHS01_916fadbfb76b163f7852a46cdb63dc3e16ef3b9f5362aee8cf500cc9ad4878b8
  - message_count: 82
    topic_metadata:
      name: /understanding/contact_models
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: imp_msgs/msg/ContactModels
      type_description_hash: 
        RIHS01_e72bfebddb37be7666963278ab64ca30986817a81f2ffadceb6eb80282caeb49
  - message_count: 82
    topic_metadata:
      name: /understanding/objects
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: imp_msgs/msg/ObjectList
      type_description_hash: 
        RIHS01_0976b2ec36f95d8d9575e05115ef48c5f2a60fc7ec4be0e1f2317dd7bc9e2632
  - message_count: 880
    topic_metadata:
      name: /ground_truth/objects
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: imp_msgs/msg/ObjectStates
      type_description_hash: 
        RIHS01_d1d1fe326e87e54c0e7417c7892b476df0ba6cf94eda0266f200b605f08434c5
  version: 9
