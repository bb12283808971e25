# Networks: LibTorch only (no OpenCV, no HDF5) so that the GPU check builds
# against a CUDA LibTorch with nothing else.
hsure_library(hsure_model SOURCES unet.cpp inference_unet.cpp)
hsure_use_torch(hsure_model)
