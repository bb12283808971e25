cmake_minimum_required(VERSION 3.18)
project(hsure VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(HSURE_BUILD_TESTS "Build the GoogleTest suite" ON)
# The GPU check builds only what must run on a machine that has a CUDA
# LibTorch and nothing else: the networks, the training and inference cores
# and gpu/gpu_check.cpp, with header-only nlohmann_json and CLI11 (their
# include folders may come from Debian .deb files unpacked with dpkg -x:
# pass -DHSURE_HEADERS=<folder>/usr/include). scripts/gpu_check.sh drives it.
option(HSURE_GPU_CHECK "Build only the LibTorch-only targets and the GPU check" OFF)
set(HSURE_HEADERS "" CACHE PATH "extra include folder for header-only dependencies (GPU check)")

if(HSURE_GPU_CHECK)
  find_package(nlohmann_json 3 QUIET)
  if(NOT TARGET nlohmann_json::nlohmann_json)
    add_library(nlohmann_json::nlohmann_json INTERFACE IMPORTED)
    target_include_directories(nlohmann_json::nlohmann_json INTERFACE ${HSURE_HEADERS})
  endif()
  find_package(CLI11 QUIET)
  if(NOT TARGET CLI11::CLI11)
    add_library(CLI11::CLI11 INTERFACE IMPORTED)
    target_include_directories(CLI11::CLI11 INTERFACE ${HSURE_HEADERS})
  endif()
else()
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d features2d aruco)
  # Meshes in the simulator: Embree ray casting, Assimp file formats (src/data/mesh.h).
  find_package(embree 3 REQUIRED)
  find_package(assimp REQUIRED)
  find_package(Eigen3 3.3 REQUIRED NO_MODULE)
  find_package(HDF5 REQUIRED COMPONENTS CXX)
  find_package(spdlog REQUIRED)
  find_package(yaml-cpp REQUIRED)
  find_package(CLI11 REQUIRED)
  find_package(nlohmann_json 3 REQUIRED)
endif()
# LibTorch's config is found from CMAKE_PREFIX_PATH (a CUDA wheel's
# torch.utils.cmake_prefix_path) or from Debian's libtorch-dev.
find_package(Torch REQUIRED)

set(HSURE_WARNINGS -Wall -Wextra)
option(HSURE_WERROR "treat our warnings as errors" OFF)
if(HSURE_WERROR)
  list(APPEND HSURE_WARNINGS -Werror)
endif()
# Sanitizers for every target, e.g. -DHSURE_SANITIZE=address,undefined.
# LibTorch itself is not instrumented, so scripts/sanitize.sh builds and runs
# the targets that do not link it.
set(HSURE_SANITIZE "" CACHE STRING "comma-separated -fsanitize= list (address,undefined)")
if(HSURE_SANITIZE)
  add_compile_options(-fsanitize=${HSURE_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${HSURE_SANITIZE})
endif()

# A static library of src/<folder>; torch users add hsure_use_torch(target).
function(hsure_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_compile_options(${name} PRIVATE ${HSURE_WARNINGS})
  target_link_libraries(${name} PUBLIC ${ARG_PUBLIC} PRIVATE ${ARG_PRIVATE})
endfunction()

# Each translation unit that includes <torch/torch.h> costs ~25 s; one shared
# precompiled header brings that down to a few seconds per unit.
add_library(hsure_torch_pch STATIC cmake/torch_pch.cpp)
target_link_libraries(hsure_torch_pch PUBLIC ${TORCH_LIBRARIES})
target_compile_options(hsure_torch_pch PRIVATE ${HSURE_WARNINGS} -Wno-unused-parameter)
target_precompile_headers(hsure_torch_pch PRIVATE <torch/torch.h>)
function(hsure_use_torch target)
  target_link_libraries(${target} PUBLIC ${TORCH_LIBRARIES})
  target_compile_options(${target} PRIVATE -Wno-unused-parameter)
  target_precompile_headers(${target} REUSE_FROM hsure_torch_pch)
endfunction()

# The code version and git commit (util/version.h), regenerated at every build
# so that outputs never record a stale commit.
set(HSURE_VERSION_CPP ${PROJECT_BINARY_DIR}/generated/version_info.cpp)
add_custom_target(hsure_version_info
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DVERSION=${PROJECT_VERSION}
          -DOUT=${HSURE_VERSION_CPP} -P ${PROJECT_SOURCE_DIR}/cmake/version_info.cmake
  BYPRODUCTS ${HSURE_VERSION_CPP}
  COMMENT "version and git commit")
add_library(hsure_version STATIC ${HSURE_VERSION_CPP})
target_include_directories(hsure_version PUBLIC ${PROJECT_SOURCE_DIR}/src)
add_dependencies(hsure_version hsure_version_info)

if(HSURE_GPU_CHECK)
  add_subdirectory(src/util)
  add_subdirectory(src/model)
  add_subdirectory(src/train)
  add_subdirectory(src/infer)
  add_subdirectory(gpu)
  return()
endif()

add_subdirectory(src/util)
add_subdirectory(src/fpp)
add_subdirectory(src/data)
add_subdirectory(src/calib)
add_subdirectory(src/model)
add_subdirectory(src/train)
add_subdirectory(src/infer)
add_subdirectory(src/eval)

if(HSURE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
  add_subdirectory(bench)
endif()
