hsure_library(hsure_eval SOURCES metrics.cpp PUBLIC hsure_fpp nlohmann_json::nlohmann_json)

# The evaluation reads prediction files through src/infer's torch-free part.
# Its metrics run side by side on std::threads.
find_package(Threads REQUIRED)
hsure_library(hsure_evaluate SOURCES evaluate.cpp PUBLIC hsure_eval hsure_measure hsure_data PRIVATE Threads::Threads)
add_executable(hsure-eval hsure_eval_main.cpp)
target_compile_options(hsure-eval PRIVATE ${HSURE_WARNINGS})
target_link_libraries(hsure-eval PRIVATE hsure_main hsure_evaluate CLI11::CLI11)
