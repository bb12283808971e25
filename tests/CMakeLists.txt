include(GoogleTest)

# hsure_test(NAME [TORCH] [EXES exe...] LIBS lib...): one test file per module;
# TORCH reuses the shared precompiled header; EXES are the executables an
# end-to-end test runs, passed to it as HSURE_<NAME>_EXE paths.
function(hsure_test name)
  cmake_parse_arguments(ARG "TORCH" "" "EXES;LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_compile_options(${name} PRIVATE ${HSURE_WARNINGS})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main)
  if(ARG_TORCH)
    hsure_use_torch(${name})
  endif()
  foreach(exe ${ARG_EXES})
    string(REPLACE "hsure-" "" short ${exe})
    string(TOUPPER ${short} short)
    target_compile_definitions(${name} PRIVATE HSURE_${short}_EXE="$<TARGET_FILE:${exe}>")
    add_dependencies(${name} ${exe})
  endforeach()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

add_compile_definitions(HSURE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
hsure_test(test_pattern LIBS hsure_fpp)
hsure_test(test_design LIBS hsure_fpp hsure_data)
hsure_test(test_psp LIBS hsure_fpp)
hsure_test(test_tpu LIBS hsure_fpp)
hsure_test(test_uncertainty LIBS hsure_fpp)
hsure_test(test_ftp LIBS hsure_fpp hsure_data)
hsure_test(test_calibration LIBS hsure_fpp)
hsure_test(test_triangulation LIBS hsure_fpp)
hsure_test(test_io LIBS hsure_fpp hsure_data)
hsure_test(test_cli LIBS hsure_fpp hsure_data EXES hsure-data hsure-infer)
hsure_test(test_simulator LIBS hsure_data)
hsure_test(test_dataset LIBS hsure_data)
hsure_test(test_metrics LIBS hsure_eval)
hsure_test(test_torch_dataset TORCH LIBS hsure_data_torch)
hsure_test(test_model TORCH LIBS hsure_model)
hsure_test(test_train TORCH LIBS hsure_train)
hsure_test(test_distributed TORCH LIBS hsure_train_core)
hsure_test(test_train_cli TORCH LIBS hsure_train EXES hsure-data hsure-train)
hsure_test(test_infer TORCH LIBS hsure_infer)
hsure_test(test_infer_cli LIBS hsure_util EXES hsure-data hsure-train hsure-infer hsure-eval)
# The fault suite (docs/reliability.md): hostile inputs, same-path outputs, full disks, concurrent writers.
hsure_test(test_faults LIBS hsure_data EXES hsure-data hsure-train hsure-infer hsure-eval)

# The build uses only files from packages scripts/setup.sh installs, and the
# check catches a package dropped from its list.
add_test(NAME check_packages COMMAND ${PROJECT_SOURCE_DIR}/tests/check_packages_test.sh ${PROJECT_BINARY_DIR})

# Dependency edges: the evaluation, the data tool and the physics tests link
# no LibTorch (hsure-infer must, so that the check itself is seen to work),
# and nothing outside src/train includes a training header.
add_test(NAME edges_no_libtorch COMMAND sh -c [[
  ldd "$1" | grep -q libtorch || { echo "control: $1 should link LibTorch"; exit 1; }
  shift
  for e in "$@"; do
    if ldd "$e" | grep libtorch; then echo "$e links LibTorch"; exit 1; fi
  done
  echo "no LibTorch in: $*"]] sh $<TARGET_FILE:hsure-infer> $<TARGET_FILE:hsure-eval> $<TARGET_FILE:hsure-data>
  $<TARGET_FILE:test_psp> $<TARGET_FILE:test_faults>)
add_test(NAME edges_no_training_headers WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} COMMAND sh -c [[
  if grep -rn '#include "train/' src/util src/fpp src/data src/model src/infer src/eval; then
    echo "training headers included outside src/train"; exit 1
  fi]])
