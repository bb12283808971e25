hsure_library(hsure_eval SOURCES metrics.cpp PUBLIC nlohmann_json::nlohmann_json)
