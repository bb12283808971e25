# The network side of inference: LibTorch and header-only libraries only.
hsure_library(hsure_infer_core SOURCES ensemble.cpp PUBLIC hsure_model)
hsure_use_torch(hsure_infer_core)

if(HSURE_GPU_CHECK)
  return()
endif()
# The physics after the networks, reconstruction and the prediction files:
# OpenCV and HDF5, no LibTorch, so that hsure-eval and the tests of this
# chain build and run without it.
hsure_library(hsure_measure SOURCES reconstruct.cpp measure.cpp prediction.cpp recalibration.cpp PUBLIC hsure_fpp hsure_data hsure_run)
# The measurement driver: the networks (LibTorch) feeding that chain.
hsure_library(hsure_infer SOURCES run_measure.cpp PUBLIC hsure_measure hsure_infer_core)
hsure_use_torch(hsure_infer)

add_executable(hsure-infer hsure_infer_main.cpp)
target_compile_options(hsure-infer PRIVATE ${HSURE_WARNINGS})
target_link_libraries(hsure-infer PRIVATE hsure_main hsure_jemalloc hsure_infer CLI11::CLI11)
hsure_use_torch(hsure-infer)
