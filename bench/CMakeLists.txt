add_executable(train_bench train_bench.cpp)
target_compile_options(train_bench PRIVATE ${HSURE_WARNINGS})
target_link_libraries(train_bench PRIVATE hsure_train_core CLI11::CLI11)
hsure_use_torch(train_bench)

add_executable(infer_bench infer_bench.cpp)
target_compile_options(infer_bench PRIVATE ${HSURE_WARNINGS})
target_link_libraries(infer_bench PRIVATE hsure_model nlohmann_json::nlohmann_json CLI11::CLI11)
hsure_use_torch(infer_bench)
# The roofline is also measured on a bare oneDNN primitive (preallocated
# buffers, weights reordered once), the bar the oneDNN plan is held to.
if(HSURE_HAVE_DNNL)
  find_package(dnnl CONFIG REQUIRED)
  target_compile_definitions(infer_bench PRIVATE HSURE_HAVE_DNNL)
  target_link_libraries(infer_bench PRIVATE DNNL::dnnl)
endif()
