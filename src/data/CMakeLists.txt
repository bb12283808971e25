hsure_library(hsure_data
  SOURCES rig.cpp board.cpp mesh.cpp pattern_export.cpp h5_io.cpp h5_maps.cpp scene.cpp render.cpp labels.cpp dataset.cpp simulate.cpp merge.cpp manifest.cpp import.cpp inspect.cpp
  PUBLIC hsure_fpp hsure_util ${HDF5_CXX_LIBRARIES}
  PRIVATE CLI11::CLI11 embree assimp::assimp)
target_include_directories(hsure_data SYSTEM PUBLIC ${HDF5_INCLUDE_DIRS})
target_compile_definitions(hsure_data PUBLIC ${HDF5_CXX_DEFINITIONS})

add_executable(hsure-data hsure_data_main.cpp)
target_compile_options(hsure-data PRIVATE ${HSURE_WARNINGS})
target_link_libraries(hsure-data PRIVATE hsure_main hsure_data CLI11::CLI11)

# The LibTorch adapter is a target of its own so that hsure-data and the
# torch-free users of hsure_data do not link LibTorch.
hsure_library(hsure_data_torch SOURCES torch_dataset.cpp PUBLIC hsure_data)
hsure_use_torch(hsure_data_torch)
