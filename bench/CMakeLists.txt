add_executable(train_bench train_bench.cpp)
target_compile_options(train_bench PRIVATE ${HSURE_WARNINGS})
target_link_libraries(train_bench PRIVATE hsure_train_core hsure_malloc hsure_jemalloc CLI11::CLI11)
hsure_use_torch(train_bench)

# The inference benchmarks also time bare oneDNN primitives (preallocated
# buffers, weights reordered once): the roofline the oneDNN plan is held
# to, and each of its convolutions alone (bench/conv_probe.h).
foreach(bench infer_bench pass_profile)
  add_executable(${bench} ${bench}.cpp)
  target_compile_options(${bench} PRIVATE ${HSURE_WARNINGS})
  target_link_libraries(${bench} PRIVATE hsure_model hsure_malloc hsure_jemalloc hsure_version nlohmann_json::nlohmann_json CLI11::CLI11)
  hsure_use_torch(${bench})
  if(HSURE_HAVE_DNNL)
    target_compile_definitions(${bench} PRIVATE HSURE_HAVE_DNNL)
    target_link_libraries(${bench} PRIVATE hsure::dnnl)
  endif()
endforeach()
