// libFuzzer target for the disk cache's manifest reading: any bytes as the manifest.json of an
// entry, read by DiskCache::probe (what a run does before loading an entry) and DiskCache::list
// (`spillway cache list` and gc).
//
// Allowed outcomes: a manifest, or a miss with its reason. Anything else is a finding: an
// exception escaping (a corrupt manifest must be a miss, never a failed run), a sanitizer report,
// or a reason that cannot be written into the run's JSON report (it must be UTF-8: a manifest of
// random bytes once made the report fail with nlohmann-json's type_error 316).
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "fuzz_file.hpp"
#include "spillway/cache.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path dir = spillway::fuzz::input_file("cache");
  std::filesystem::create_directories(dir / "Node" / "key");
  spillway::fuzz::write_bytes(dir / "Node" / "key" / "manifest.json", data, size);
  const spillway::DiskCache cache(dir, spillway::CacheMode::ReadOnly);
  std::string why;
  const auto m = cache.probe("Node", "key", &why);
  if (!m && why.empty()) spillway::fuzz::fail("fuzz_cache_manifest", "a miss without a reason");
  (void)nlohmann::json{{"why", why}}.dump();  // throws type_error 316 on bytes that are not UTF-8
  if (m && (m->key != "key" || m->node_type != "Node"))
    spillway::fuzz::fail("fuzz_cache_manifest", "a manifest of another entry was accepted");
  for (const auto& entry : cache.list()) (void)nlohmann::json{{"node", entry.manifest.node_name}}.dump();
  return 0;
}
