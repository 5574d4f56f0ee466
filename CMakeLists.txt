cmake_minimum_required(VERSION 3.22)
project(scanbench VERSION 0.1 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# No -march=native: Debian's PCL is built for baseline x86-64 and Eigen alignment must match
# across that boundary (shared/NOTES.md).

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(ScanbenchOptions)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d)
find_package(TBB REQUIRED)
find_package(OpenEXR 3 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(nanoflann REQUIRED)
find_package(embree 3 REQUIRED)
find_package(mujoco REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(Ceres 2.1 REQUIRED)
find_package(CLI11 REQUIRED)
# Debian's VTK config (pulled in by PCL) names MPI::MPI_C; provide it when MPI is absent.
find_package(MPI QUIET COMPONENTS C)
if(NOT TARGET MPI::MPI_C)
  add_library(MPI::MPI_C INTERFACE IMPORTED)
endif()
find_package(PCL 1.13 REQUIRED COMPONENTS common octree kdtree search filters registration)

enable_testing()
add_subdirectory(core)
add_subdirectory(scenes)
add_subdirectory(sim)
add_subdirectory(bench)
add_subdirectory(tests)
