#include "util/main_guard.h"

#include "util/malloc_tuning.h"

#include <H5Cpp.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <cstdlib>
#include <new>
#include <stdexcept>

namespace hsure {

std::string without_backtrace(const std::string& message) {
  std::string s = message;
  for (const char* marker : {"\nException raised from ", "Exception raised from "}) {
    const auto at = s.find(marker);
    if (at != std::string::npos) s.erase(at);
  }
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

int guarded_main(const std::function<int()>& body) {
  configure_allocator();
  H5::Exception::dontPrint();
  try {
    return body();
  } catch (const std::bad_alloc&) {
    spdlog::error("out of memory: use smaller inputs, a smaller batch or fewer threads");
  } catch (const H5::Exception& e) {
    spdlog::error("HDF5: {} ({}): is the file complete, an HDF5 file of ours, and is the disk not full?",
                  e.getDetailMsg(), e.getFuncName());
  } catch (const std::exception& e) {
    spdlog::error("{}", without_backtrace(e.what()));
  } catch (...) {
    spdlog::error("an unexpected error of unknown type; please report it with the command that gave it");
  }
  // A failed run ends here, without the libraries' exit-time clean-up: the
  // temporary files are gone (removed while the stack unwound), and HDF5's
  // C++ library would otherwise close, and crash on, a file whose writes
  // failed on a full disk.
  spdlog::shutdown();
  std::fflush(nullptr);
  std::_Exit(1);
}

}  // namespace hsure
