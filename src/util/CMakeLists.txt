# Atomic outputs: the standard library only, so that the training core, which
# must build against a CUDA LibTorch alone (HSURE_GPU_CHECK), can use it.
hsure_library(hsure_files SOURCES atomic_file.cpp)
# glibc's malloc kept from returning freed memory (util/malloc_tuning.h):
# the C library only, for every executable, the GPU check's included.
hsure_library(hsure_malloc SOURCES malloc_tuning.cpp)
if(HSURE_GPU_CHECK)
  return()
endif()
hsure_library(hsure_util
  SOURCES config.cpp
  PUBLIC hsure_files hsure_version yaml-cpp spdlog::spdlog nlohmann_json::nlohmann_json)
# What every executable's main() shares: one guard that turns any failure
# (ours, HDF5's, LibTorch's, the allocator's) into one line and exit code 1.
hsure_library(hsure_main SOURCES main_guard.cpp PUBLIC spdlog::spdlog PRIVATE hsure_malloc ${HDF5_CXX_LIBRARIES})
target_include_directories(hsure_main SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(hsure_main PRIVATE ${HDF5_CXX_DEFINITIONS})
