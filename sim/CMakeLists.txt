add_library(scanbench_sim
  CartSensors.cpp
  KinectV2Model.cpp
  RailCart.cpp
  RailRig.cpp
  RailWorldWindow.cpp
  RayCaster.cpp
  RunSimulator.cpp
  TimeOfFlight.cpp
  TopView.cpp
)
target_link_libraries(scanbench_sim
  PUBLIC scanbench_scenes scanbench_core
  PRIVATE embree mujoco::mujoco TBB::tbb nlohmann_json::nlohmann_json)
scanbench_target_options(scanbench_sim)
