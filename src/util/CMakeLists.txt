hsure_library(hsure_util
  SOURCES atomic_file.cpp config.cpp progress.cpp
  PUBLIC yaml-cpp spdlog::spdlog nlohmann_json::nlohmann_json)
