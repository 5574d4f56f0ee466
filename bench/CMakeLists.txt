add_library(scanbench_cli STATIC Commands.cpp OutputDir.cpp Scenario.cpp)
target_link_libraries(scanbench_cli
  PUBLIC scanbench_sim scanbench_scenes scanbench_core
  PRIVATE yaml-cpp nlohmann_json::nlohmann_json)
scanbench_target_options(scanbench_cli)

add_executable(scanbench main.cpp)
target_link_libraries(scanbench PRIVATE scanbench_cli CLI11::CLI11)
scanbench_target_options(scanbench)
