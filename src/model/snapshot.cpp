#include "model/snapshot.h"

#include <filesystem>

#include "util/atomic_file.h"
#include "util/error.h"

namespace fs = std::filesystem;

namespace hsure::model {

void save_archive_atomic(const std::string& path, const std::function<void(const std::string& tmp)>& write) {
  AtomicOutput out(path);
  try {
    write(out.tmp());
  } catch (const c10::Error& e) {
    throw Error("cannot write '" + path + "': " + e.what_without_backtrace() + " (is the disk full?)");
  }
  out.commit();
}

void save_snapshot(const std::string& path, model::UNet& net, const nlohmann::json& meta) {
  save_archive_atomic(path, [&](const std::string& tmp) {
    torch::serialize::OutputArchive a, m;
    net->save(m);
    a.write("model", m);
    a.write("meta", c10::IValue(meta.dump()));
    a.save_to(tmp);
  });
}

Snapshot load_snapshot(const std::string& path, torch::Device device) {
  check(fs::is_regular_file(path), "snapshot '" + path + "' does not exist");
  Snapshot s;
  try {
    torch::serialize::InputArchive a, m;
    a.load_from(path);
    c10::IValue meta;
    a.read("meta", meta);
    s.meta = nlohmann::json::parse(meta.toStringRef());
    // Not drawn: every parameter is read next (a missing one is an error).
    s.net = make_network(s.meta.at("kind"), s.meta.at("width"), s.meta.at("depth"), s.meta.at("dropout"), false);
    // load() puts the file's tensors in place of the network's without
    // comparing shapes: a file whose tensors disagree with its metadata
    // would otherwise fail only in a pass, with LibTorch's message.
    struct Expected {
      std::string key;
      std::vector<int64_t> shape;
      torch::ScalarType type;
    };
    std::vector<Expected> expected;
    for (const auto& t : s.net->named_parameters())
      expected.push_back({t.key(), t.value().sizes().vec(), t.value().scalar_type()});
    for (const auto& t : s.net->named_buffers())
      expected.push_back({t.key(), t.value().sizes().vec(), t.value().scalar_type()});
    a.read("model", m);
    s.net->load(m);
    const auto params = s.net->named_parameters();
    const auto buffers = s.net->named_buffers();
    for (const auto& e : expected) {
      const torch::Tensor* t = params.find(e.key);
      if (!t) t = buffers.find(e.key);
      check(t && t->sizes().vec() == e.shape && t->scalar_type() == e.type,
            "snapshot '" + path + "' is corrupt or not the network its metadata describe: its '" + e.key +
                "' has another shape or type than the metadata give (" + s.meta.dump() +
                "); write it again or use another snapshot");
    }
  } catch (const c10::Error& e) {
    throw Error("cannot read snapshot '" + path + "': " + e.what_without_backtrace());
  } catch (const nlohmann::json::exception& e) {
    throw Error("snapshot '" + path + "' has malformed metadata: " + e.what());
  }
  s.net->to(device);
  s.net->eval();
  return s;
}

}  // namespace hsure::model
