hsure_library(hsure_eval SOURCES metrics.cpp PUBLIC nlohmann_json::nlohmann_json)

# The evaluation reads prediction files through src/infer (and so links LibTorch).
hsure_library(hsure_evaluate SOURCES evaluate.cpp PUBLIC hsure_eval hsure_infer hsure_data)
hsure_use_torch(hsure_evaluate)
add_executable(hsure-eval hsure_eval_main.cpp)
target_compile_options(hsure-eval PRIVATE ${HSURE_WARNINGS})
target_link_libraries(hsure-eval PRIVATE hsure_evaluate CLI11::CLI11)
hsure_use_torch(hsure-eval)
