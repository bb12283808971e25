# Networks: LibTorch only (no OpenCV, no HDF5) so that the GPU check builds
# against a CUDA LibTorch with nothing else.
# A run directory's layout and its run.json: torch-free, so that hsure-eval
# (which reads a run's recalibration) links no LibTorch.
hsure_library(hsure_run SOURCES run_info.cpp run_directory.cpp PUBLIC hsure_files nlohmann_json::nlohmann_json)
hsure_library(hsure_model SOURCES unet.cpp inference_unet.cpp dnnl_unet.cpp precision.cpp snapshot.cpp
  PUBLIC hsure_run hsure_files nlohmann_json::nlohmann_json)
hsure_use_torch(hsure_model)

# Debian's LibTorch runs its CPU convolutions on the system oneDNN
# (libdnnl.so.2). With that library's headers (libdnnl-dev) the bf16
# inference network runs as one plan of that library's primitives
# (model::DnnlUNet). Builds whose LibTorch carries a private oneDNN (pip wheels)
# leave this off rather than load a second copy.
set(HSURE_TORCH_SHARES_DNNL OFF)
if(TARGET torch_cpu)
  get_target_property(_configs torch_cpu IMPORTED_CONFIGURATIONS)
  foreach(_config IN LISTS _configs)
    get_target_property(_deps torch_cpu IMPORTED_LINK_DEPENDENT_LIBRARIES_${_config})
    if(_deps MATCHES "dnnl")
      set(HSURE_TORCH_SHARES_DNNL ON)
    endif()
  endforeach()
endif()
if(HSURE_TORCH_SHARES_DNNL AND NOT HSURE_GPU_CHECK)
  include(${PROJECT_SOURCE_DIR}/cmake/system_dnnl.cmake)
endif()
if(hsure_dnnl_FOUND)
  target_compile_definitions(hsure_model PRIVATE HSURE_HAVE_DNNL)
  # The system libgomp that LibTorch and oneDNN run on: per-thread thread
  # counts for networks running side by side (forward_concurrently). Linked
  # only: -fopenmp on the sources would void the precompiled torch header.
  find_package(OpenMP REQUIRED)
  target_link_libraries(hsure_model PRIVATE hsure::dnnl ${OpenMP_CXX_LIBRARIES})
  set(HSURE_HAVE_DNNL ON PARENT_SCOPE)
  message(STATUS "bf16 inference: one oneDNN plan per network (libdnnl ${hsure_dnnl_VERSION})")
else()
  message(STATUS "bf16 inference: ATen convolutions (no shared system oneDNN with headers)")
endif()
