hsure_library(hsure_infer
  SOURCES reconstruct.cpp
  PUBLIC hsure_fpp hsure_data)

add_executable(hsure-infer hsure_infer_main.cpp)
target_compile_options(hsure-infer PRIVATE ${HSURE_WARNINGS})
target_link_libraries(hsure-infer PRIVATE hsure_infer CLI11::CLI11)
