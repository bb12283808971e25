# Atomic outputs: the standard library only, so that the training core, which
# must build against a CUDA LibTorch alone (HSURE_GPU_CHECK), can use it.
hsure_library(hsure_files SOURCES atomic_file.cpp)
# The allocator of every executable, the GPU check's included
# (util/malloc_tuning.h): glibc's malloc told to keep freed memory, and for
# the executables that train and run networks (hsure_use_jemalloc) jemalloc
# (Debian's libjemalloc-dev) where found, except in sanitizer builds, whose
# runtime brings its own allocator.
hsure_library(hsure_malloc SOURCES malloc_tuning.cpp PUBLIC ${CMAKE_DL_LIBS})
find_path(HSURE_JEMALLOC_INCLUDE_DIR jemalloc/jemalloc.h)
find_library(HSURE_JEMALLOC_LIBRARY NAMES jemalloc)
option(HSURE_JEMALLOC "link jemalloc into the executables that train and run networks" ON)
if(HSURE_JEMALLOC AND HSURE_JEMALLOC_INCLUDE_DIR AND HSURE_JEMALLOC_LIBRARY AND NOT HSURE_SANITIZE)
  # An object library: its objects (malloc_conf) go into every executable that links it.
  add_library(hsure_jemalloc OBJECT jemalloc_conf.cpp)
  target_include_directories(hsure_jemalloc SYSTEM PRIVATE ${HSURE_JEMALLOC_INCLUDE_DIR})
  target_link_libraries(hsure_jemalloc INTERFACE ${HSURE_JEMALLOC_LIBRARY})
  message(STATUS "HSURE: jemalloc ${HSURE_JEMALLOC_LIBRARY}")
else()
  add_library(hsure_jemalloc INTERFACE)
  message(STATUS "HSURE: glibc malloc only (no jemalloc found, HSURE_JEMALLOC off, or a sanitizer build)")
endif()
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
