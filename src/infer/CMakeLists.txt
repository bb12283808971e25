# The network side of inference: LibTorch and header-only libraries only.
hsure_library(hsure_infer_core SOURCES ensemble.cpp PUBLIC hsure_train_core)
hsure_use_torch(hsure_infer_core)

if(HSURE_GPU_CHECK)
  return()
endif()
# Measurement, reconstruction and prediction files (OpenCV, HDF5).
hsure_library(hsure_infer SOURCES reconstruct.cpp measure.cpp prediction.cpp run_measure.cpp
  PUBLIC hsure_fpp hsure_data hsure_infer_core)
hsure_use_torch(hsure_infer)

add_executable(hsure-infer hsure_infer_main.cpp)
target_compile_options(hsure-infer PRIVATE ${HSURE_WARNINGS})
target_link_libraries(hsure-infer PRIVATE hsure_infer CLI11::CLI11)
hsure_use_torch(hsure-infer)
