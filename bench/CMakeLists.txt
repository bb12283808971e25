add_executable(train_bench train_bench.cpp)
target_compile_options(train_bench PRIVATE ${HSURE_WARNINGS})
target_link_libraries(train_bench PRIVATE hsure_train_core CLI11::CLI11)
hsure_use_torch(train_bench)

add_executable(infer_bench infer_bench.cpp)
target_compile_options(infer_bench PRIVATE ${HSURE_WARNINGS})
target_link_libraries(infer_bench PRIVATE hsure_model nlohmann_json::nlohmann_json CLI11::CLI11)
hsure_use_torch(infer_bench)
