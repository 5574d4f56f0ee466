add_library(scanbench_sim
  CartSensors.cpp
  KinectV2Model.cpp
  ValueNoise.cpp
  MujocoModel.cpp
  RailCart.cpp
  RailRig.cpp
  WorldWindow.cpp
  RayCaster.cpp
  RoadRig.cpp
  RoadTrailer.cpp
  RunSimulator.cpp
  TimeOfFlight.cpp
  TopView.cpp
  Vehicle.cpp
)
target_link_libraries(scanbench_sim
  PUBLIC scanbench_scenes scanbench_core
  PRIVATE embree mujoco::mujoco TBB::tbb nlohmann_json::nlohmann_json)
scanbench_target_options(scanbench_sim)
