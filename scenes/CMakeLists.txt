add_library(scanbench_scenes
  MeshShapes.cpp
  RailProfile.cpp
  RailWorld.cpp
)
target_link_libraries(scanbench_scenes PUBLIC scanbench_core)
scanbench_target_options(scanbench_scenes)
