# The training core: LibTorch and header-only libraries only (no OpenCV,
# HDF5 or yaml-cpp), so it builds against a CUDA LibTorch alone.
hsure_library(hsure_train_core SOURCES loss.cpp scheduler.cpp amp.cpp adamw.cpp distributed.cpp trainer.cpp
  PUBLIC hsure_model hsure_version hsure_files nlohmann_json::nlohmann_json)
hsure_use_torch(hsure_train_core)

# c10d backends: LibTorch ships the process groups, but their headers need the
# backend's own (Debian: libgloo-dev; CUDA wheels: NCCL_INCLUDE_DIR pointing at
# the nvidia-nccl package). Without them training runs single-process only.
find_path(HSURE_GLOO_INCLUDE_DIR gloo/config.h HINTS ${TORCH_INCLUDE_DIRS})
if(HSURE_GLOO_INCLUDE_DIR)
  target_include_directories(hsure_train_core SYSTEM PRIVATE ${HSURE_GLOO_INCLUDE_DIR})
else()
  message(WARNING "gloo/config.h not found (Debian: libgloo-dev): no multi-process training on CPU")
endif()
find_path(HSURE_NCCL_INCLUDE_DIR nccl.h HINTS ENV NCCL_INCLUDE_DIR ${TORCH_INCLUDE_DIRS})
if(HSURE_NCCL_INCLUDE_DIR)
  target_include_directories(hsure_train_core SYSTEM PRIVATE ${HSURE_NCCL_INCLUDE_DIR})
endif()

if(HSURE_GPU_CHECK)
  return()
endif()
# Configuration reading (yaml-cpp) and the executable (spdlog, the HDF5 data).
hsure_library(hsure_train SOURCES train_config.cpp PUBLIC hsure_train_core hsure_util)
hsure_use_torch(hsure_train)
add_executable(hsure-train hsure_train_main.cpp)
target_compile_options(hsure-train PRIVATE ${HSURE_WARNINGS})
target_link_libraries(hsure-train PRIVATE hsure_main hsure_jemalloc hsure_train hsure_data_torch CLI11::CLI11)
hsure_use_torch(hsure-train)
