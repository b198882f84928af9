// Verification stamps of cache entries (core/src/cache_stamp.hpp): the real program, real YAML
// graphs and real HDF5 entries, damaged on disk the ways a user's or a tool's write would.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <chrono>
#include <fstream>
#include <nlohmann/json.hpp>
#include <span>
#include <thread>

#include "spillway/hash.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace spillway::testing;

namespace {

// `noise` is cached; `total` is not, so every run loads noise's entry (and checks its checksum).
const char* kGraph = R"(spillway: 1
nodes:
  noise:
    type: test.Noise
    params: {count: 50000, seed: 7}
  total:
    type: test.Sum
    inputs: {in: noise.out}
    cache: memory
outputs: [total]
)";

class CacheStamp : public ::testing::Test {
 protected:
  void SetUp() override { write_text(dir_ / "graph.yaml", kGraph); }

  // Runs the graph; returns the report (the exit status must be 0).
  json run(std::vector<std::string> extra = {}) {
    std::vector<std::string> args = {"run", "graph.yaml", "--report", "report.json", "--quiet"};
    args.insert(args.end(), extra.begin(), extra.end());
    fs::remove(dir_ / "report.json");
    ProcessResult r = run_spillway(args, dir_.path());
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return json::parse(read_text(dir_ / "report.json"));
  }

  static int ran(const json& report, const std::string& name) {
    for (const auto& n : report.at("nodes"))
      if (n.at("name") == name) return n.at("ran").get<int>();
    throw std::runtime_error("no node " + name + " in report");
  }

  static bool warned(const json& report, const std::string& text) {
    for (const auto& w : report.at("warnings"))
      if (w.get<std::string>().find(text) != std::string::npos) return true;
    return false;
  }

  fs::path entry() {
    for (const auto& e : fs::directory_iterator(dir_ / ".spillway/cache/test.Noise"))
      if (!e.path().filename().string().starts_with(".")) return e.path();
    throw std::runtime_error("no test.Noise entry");
  }
  fs::path data() { return entry() / "data.h5"; }
  fs::path stamp() { return entry() / "data.h5.verified"; }

  // The entry computed, then loaded once by a run that stamps it. A stamp vouches only for a file
  // last changed clearly before it was taken (a clock tick, "racy git"): hence the wait.
  void stamped() {
    ASSERT_EQ(ran(run(), "noise"), 1);
    std::this_thread::sleep_for(std::chrono::milliseconds(120));
    ASSERT_EQ(ran(run(), "noise"), 0);
    ASSERT_TRUE(fs::exists(stamp()));
  }

  // Writes 4 bytes in the middle of data.h5: same size, so only its content tells.
  void damage() {
    std::fstream f(data(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(fs::file_size(data()) / 2));
    f.write("\xde\xad\xbe\xef", 4);
  }

  // The manifest's checksum replaced by `sum` (the data file untouched); returns the old one.
  std::string set_manifest_checksum(const std::string& sum) {
    json m = json::parse(read_text(entry() / "manifest.json"));
    std::string old = m.at("checksum");
    m["checksum"] = sum;
    write_text(entry() / "manifest.json", m.dump(2));
    return old;
  }

  // The stamp, rewritten to vouch for checksum `sum` (its own check recomputed, as the program's).
  std::string stamp_for(const std::string& sum) {
    std::string text = read_text(stamp());
    text.pop_back();                                      // the newline
    std::string body = text.substr(0, text.rfind(' '));   // without the check
    body = body.substr(0, body.rfind(' ')) + " " + sum;   // the checksum replaced
    return body + " " + spillway::checksum64(std::as_bytes(std::span<const char>(body.data(), body.size()))) + "\n";
  }

  TempDir dir_;
};

TEST_F(CacheStamp, AStampThatVouchesIsTrustedAndCacheVerifyReadsTheFileAnyway) {
  stamped();
  // A manifest and a stamp that agree on a wrong checksum: a load that trusts the stamp does not read
  // the file, so it cannot tell (a stamp is trusted as the manifest is); `cache verify` reads it.
  set_manifest_checksum("0123456789abcdef");
  write_text(stamp(), stamp_for("0123456789abcdef"));
  EXPECT_EQ(ran(run(), "noise"), 0);
  ProcessResult v = run_spillway({"cache", "verify", "graph.yaml"}, dir_.path());
  EXPECT_EQ(v.exit_code, 1) << v.out << v.err;
  EXPECT_NE(v.out.find("damaged: test.Noise/"), std::string::npos) << v.out;
  EXPECT_NE(v.out.find("checksum mismatch"), std::string::npos) << v.out;
  EXPECT_NE(v.out.find("1 damaged"), std::string::npos) << v.out;
}

TEST_F(CacheStamp, DamageAfterStampingIsDetected) {
  stamped();
  damage();
  const json r = run();
  EXPECT_EQ(ran(r, "noise"), 1);
  EXPECT_TRUE(warned(r, "checksum mismatch")) << r.at("warnings").dump();
}

TEST_F(CacheStamp, DamageWithItsTimesPutBackIsDetected) {
  stamped();
  struct stat before {};
  ASSERT_EQ(::stat(data().c_str(), &before), 0);
  damage();
  // The modification time put back as it was (as `touch -r` or a careless copy would): the change
  // time, which no one can set, still tells.
  const struct timespec times[2] = {before.st_atim, before.st_mtim};
  ASSERT_EQ(::utimensat(AT_FDCWD, data().c_str(), times, 0), 0);
  const json r = run();
  EXPECT_EQ(ran(r, "noise"), 1);
  EXPECT_TRUE(warned(r, "checksum mismatch")) << r.at("warnings").dump();
}

TEST_F(CacheStamp, ATouchedFileIsReadAgainAndStampedAgain) {
  stamped();
  const std::string old_stamp = read_text(stamp());
  // A touch changes nothing in the file but its times: it is read whole again, found good, and
  // stamped with its new times.
  fs::last_write_time(data(), fs::last_write_time(data()) - std::chrono::hours(1));
  std::this_thread::sleep_for(std::chrono::milliseconds(120));
  EXPECT_EQ(ran(run(), "noise"), 0);
  const std::string new_stamp = read_text(stamp());
  EXPECT_NE(new_stamp, old_stamp);
  struct stat st {};
  ASSERT_EQ(::stat(data().c_str(), &st), 0);
  const std::int64_t mtime_ns = static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1'000'000'000 + st.st_mtim.tv_nsec;
  EXPECT_NE(new_stamp.find(" " + std::to_string(mtime_ns) + " "), std::string::npos) << new_stamp;
}

TEST_F(CacheStamp, ATornOrEditedStampIsIgnored) {
  stamped();
  set_manifest_checksum("0123456789abcdef");
  const std::string vouching = stamp_for("0123456789abcdef");
  // Torn (a crash or a full disk in the middle of its write), or with its check not matching: either
  // is no stamp, so the file is read and found not to match the manifest.
  for (const std::string& bad : {vouching.substr(0, vouching.size() / 2), vouching.substr(0, vouching.size() - 2) + "0\n",
                                 std::string("garbage\n")}) {
    write_text(stamp(), bad);
    const json r = run();
    EXPECT_EQ(ran(r, "noise"), 1) << bad;
    EXPECT_TRUE(warned(r, "checksum mismatch")) << bad;
    // The recomputed entry replaced the damaged one; make it vouch-able again for the next case.
    std::this_thread::sleep_for(std::chrono::milliseconds(120));
    run();
    set_manifest_checksum("0123456789abcdef");
  }
}

TEST_F(CacheStamp, AStampThatIsAFifoOrALinkIsIgnored) {
  stamped();
  set_manifest_checksum("0123456789abcdef");
  const std::string vouching = stamp_for("0123456789abcdef");
  // A FIFO in its place is not waited on; a link to a stamp that would vouch is not followed.
  fs::remove(stamp());
  ASSERT_EQ(::mkfifo(stamp().c_str(), 0644), 0);
  json r = run({"--cache", "read-only"});
  EXPECT_EQ(ran(r, "noise"), 1);
  EXPECT_TRUE(warned(r, "checksum mismatch")) << r.at("warnings").dump();
  fs::remove(stamp());
  write_text(dir_ / "elsewhere", vouching);
  fs::create_symlink(dir_ / "elsewhere", stamp());
  r = run({"--cache", "read-only"});
  EXPECT_EQ(ran(r, "noise"), 1);
  EXPECT_TRUE(warned(r, "checksum mismatch")) << r.at("warnings").dump();
  // The same stamp as a file of its own is trusted (so the two above were refused for what they are).
  fs::remove(stamp());
  write_text(stamp(), vouching);
  EXPECT_EQ(ran(run({"--cache", "read-only"}), "noise"), 0);
}

TEST_F(CacheStamp, ReadOnlyRunsUseAStampButNeverWriteOne) {
  ASSERT_EQ(ran(run(), "noise"), 1);
  fs::remove(stamp());
  std::this_thread::sleep_for(std::chrono::milliseconds(120));
  EXPECT_EQ(ran(run({"--cache", "read-only"}), "noise"), 0);
  EXPECT_FALSE(fs::exists(stamp()));
  // A stamp written by a run that writes is used by a read-only run (it vouches for the wrong
  // checksum here, so only a run that trusted it would take the entry).
  EXPECT_EQ(ran(run(), "noise"), 0);
  ASSERT_TRUE(fs::exists(stamp()));
  set_manifest_checksum("0123456789abcdef");
  write_text(stamp(), stamp_for("0123456789abcdef"));
  EXPECT_EQ(ran(run({"--cache", "read-only"}), "noise"), 0);
}

TEST_F(CacheStamp, CacheVerifyStampsGoodEntries) {
  ASSERT_EQ(ran(run(), "noise"), 1);
  fs::remove(stamp());
  std::this_thread::sleep_for(std::chrono::milliseconds(120));
  ProcessResult v = run_spillway({"cache", "verify", "graph.yaml"}, dir_.path());
  EXPECT_EQ(v.exit_code, 0) << v.out << v.err;
  EXPECT_NE(v.out.find("1 entries verified, 0 damaged"), std::string::npos) << v.out;
  EXPECT_TRUE(fs::exists(stamp()));
}

}  // namespace
