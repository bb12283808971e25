hsure_library(hsure_util
  SOURCES atomic_file.cpp config.cpp
  PUBLIC hsure_version yaml-cpp spdlog::spdlog nlohmann_json::nlohmann_json)
