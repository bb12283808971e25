# The physics core: no LibTorch, so the simulator, evaluation and users'
# own tools can use it without the network stack.
hsure_library(hsure_fpp
  SOURCES pattern.cpp design.cpp psp.cpp tpu.cpp ftp.cpp uncertainty.cpp
          calibration.cpp triangulation.cpp ply.cpp image_io.cpp
  PUBLIC hsure_util ${OpenCV_LIBS} Eigen3::Eigen)
