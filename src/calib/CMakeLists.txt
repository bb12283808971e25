# Camera-projector calibration from board captures: OpenCV (calib3d,
# features2d for the circle grids' blob detector), no LibTorch.
hsure_library(hsure_calib SOURCES calibrate.cpp PUBLIC hsure_data hsure_fpp hsure_util ${OpenCV_LIBS})
add_executable(hsure-calib hsure_calib_main.cpp)
target_compile_options(hsure-calib PRIVATE ${HSURE_WARNINGS})
target_link_libraries(hsure-calib PRIVATE hsure_main hsure_calib CLI11::CLI11)
