# The default node set of a run on the fake hardware. Each node: its Python module and parameter files
# (relative to the repository root). The bringup adds the run's own overrides (scenario, mode, bag path).
nodes:
  - name: fake_hardware
    module: imp_ros.nodes.fake_hardware
    params: [config/fake_hardware.yaml]
  - name: controller
    module: imp_ros.nodes.controller
    params: [config/controller.yaml]
  - name: planner
    module: imp_ros.nodes.planner
    params: [config/planner.yaml]
  - name: recorder
    module: imp_ros.nodes.recorder
    params: [config/recorder.yaml]
