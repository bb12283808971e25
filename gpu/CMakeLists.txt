add_executable(gpu_check gpu_check.cpp)
target_compile_options(gpu_check PRIVATE ${HSURE_WARNINGS})
target_link_libraries(gpu_check PRIVATE hsure_infer_core hsure_train_core hsure_malloc hsure_jemalloc CLI11::CLI11)
hsure_use_torch(gpu_check)
