// End-to-end bad-input tests of build/bin/lts-sim (robustness harness, issue 6; table in
// docs/BAD_INPUTS.md): every bad scene or mesh exits with status 2 and one line on stderr naming
// the input (file:line where there is one), and leaves the --out folder as it was. Interrupted
// runs, concurrent writers and full disks: test_output_sets.cpp.
#include <doctest/doctest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace fs = std::filesystem;

namespace {

// A fresh folder under the build tree, removed with everything in it.
struct TempDir {
  fs::path path;
  TempDir() {
    std::string tmpl = std::string(LTS_BINARY_DIR) + "/test_bad_inputs_XXXXXX";
    REQUIRE(::mkdtemp(tmpl.data()) != nullptr);
    path = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
};

void write_file(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << text;
  REQUIRE(out.good());
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Run {
  int status = -1;  // exit status; -1 when killed by a signal
  int signal = 0;   // the signal that ended it, else 0
  std::string out, err;
  double seconds = 0;
};

struct Child {
  pid_t pid = -1;
  fs::path out_path, err_path;
  std::chrono::steady_clock::time_point t0;
};

// Starts build/bin/lts-sim with args, stdout and stderr to files in dir.
Child start_sim(const std::vector<std::string>& args, const fs::path& dir) {
  Child c;
  c.out_path = dir / "stdout.txt";
  c.err_path = dir / "stderr.txt";
  const std::string bin = std::string(LTS_BINARY_DIR) + "/bin/lts-sim";
  std::vector<std::string> argv_s{bin};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  c.t0 = std::chrono::steady_clock::now();
  c.pid = ::fork();
  REQUIRE(c.pid >= 0);
  if (c.pid == 0) {
    const int o = ::open(c.out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int e = ::open(c.err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (o < 0 || e < 0) ::_exit(120);
    ::dup2(o, STDOUT_FILENO);
    ::dup2(e, STDERR_FILENO);
    std::vector<char*> argv;
    for (auto& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(bin.c_str(), argv.data());
    ::_exit(121);
  }
  return c;
}

Run wait_sim(const Child& c) {
  int st = 0;
  REQUIRE(::waitpid(c.pid, &st, 0) == c.pid);
  Run r;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - c.t0).count();
  if (WIFEXITED(st)) r.status = WEXITSTATUS(st);
  if (WIFSIGNALED(st)) r.signal = WTERMSIG(st);
  r.out = read_file(c.out_path);
  r.err = read_file(c.err_path);
  return r;
}

Run lts_sim(const std::vector<std::string>& args, const fs::path& dir) { return wait_sim(start_sim(args, dir)); }

int count_lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

// Every file in dir (recursively) with its content.
std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> files;
  if (!fs::exists(dir)) return files;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (!e.is_directory()) files[fs::relative(e.path(), dir).string()] = e.is_regular_file() ? read_file(e.path()) : "";
  return files;
}

// A small, quick scene: the example plate under one catalogue camera. `replace` swaps whole lines
// (key = the line's start, e.g. "fan_deg"); `extra` lines go at the end.
struct SceneText {
  std::vector<std::string> lines;
  explicit SceneText(const std::string& mesh) {
    lines = {"[part]",
             "mesh = \"" + mesh + "\"",
             "[[laser]]",
             "origin_mm = [0, 0, 400]",
             "fan_deg = 30",
             "samples = 128",
             "[[camera]]",
             "camera = \"basler-aca1300-200um\"",
             "lens = \"computar-m1614-mp2\"",
             "standoff_mm = 320",
             "tilt_deg = 30",
             "side = \"-y\"",
             "target_mm = [0, 0, 10]",
             "[motion]",
             "speed_mm_s = 40",
             "frame_rate_hz = 50",
             "[coverage]",
             "target = [\"top\"]",
             "[housing]",
             "size_mm = [80, 80, 120]",
             "clearance_mm = 20"};
  }
  // Replaces the line starting with `key`; returns its 1-based line number.
  int replace(const std::string& key, const std::string& line) {
    for (std::size_t i = 0; i < lines.size(); ++i)
      if (lines[i].rfind(key, 0) == 0) {
        lines[i] = line;
        return static_cast<int>(i + 1);
      }
    FAIL("no line starts with ", key);
    return 0;
  }
  int add(const std::string& line) {
    lines.push_back(line);
    return static_cast<int>(lines.size());
  }
  std::string text() const {
    std::string t;
    for (const auto& l : lines) t += l + "\n";
    return t;
  }
};

const std::string kPlate = std::string(LTS_SOURCE_DIR) + "/examples/plate.obj";
const std::set<std::string> kOutputs = {"points.ply", "sensor.json", "coverage.ply", "metrics.json", "manifest.json"};

// Runs the scene into dir/out (holding one file from before) and checks the bad-input contract:
// status 2, one line on stderr starting "lts-sim: " and holding every needle, nothing new in out.
void check_bad_scene(const TempDir& dir, const std::string& scene_text, std::initializer_list<std::string> needles) {
  const fs::path scene = dir.path / "scene.toml";
  const fs::path out = dir.path / "out";
  write_file(scene, scene_text);
  fs::create_directories(out);
  write_file(out / "keep.txt", "from before\n");
  const auto before = snapshot(out);
  const Run r = lts_sim({scene.string(), "--out", out.string(), "-q"}, dir.path);
  CAPTURE(scene_text);
  CAPTURE(r.err);
  CHECK(r.status == 2);
  CHECK(r.signal == 0);
  CHECK(count_lines(r.err) == 1);
  CHECK(r.err.rfind("lts-sim: ", 0) == 0);
  for (const auto& n : needles) CHECK_MESSAGE(r.err.find(n) != std::string::npos, "missing: ", n);
  CHECK(snapshot(out) == before);
}

// The bytes of one vertex record of a binary PLY, from its header's property lines.
std::size_t ply_record_bytes(const std::string& header) {
  static const std::map<std::string, std::size_t> sizes = {
      {"char", 1}, {"uchar", 1}, {"int8", 1}, {"uint8", 1}, {"short", 2}, {"ushort", 2}, {"int16", 2},
      {"uint16", 2}, {"int", 4}, {"uint", 4}, {"int32", 4}, {"uint32", 4}, {"float", 4}, {"float32", 4},
      {"double", 8}, {"float64", 8}};
  std::istringstream in(header.substr(header.find("element vertex")));
  std::string line;
  std::getline(in, line);
  std::size_t bytes = 0;
  while (std::getline(in, line) && line.rfind("property ", 0) == 0) {
    const std::string type = line.substr(9, line.find(' ', 9) - 9);
    REQUIRE_MESSAGE(sizes.count(type), "PLY property type ", type);
    bytes += sizes.at(type);
  }
  return bytes;
}

// points.ply and coverage.ply hold exactly the vertices their headers announce; the JSON parses.
void check_outputs_whole(const fs::path& out) {
  for (const char* name : {"points.ply", "coverage.ply"}) {
    CAPTURE(name);
    const std::string ply = read_file(out / name);
    const auto end = ply.find("end_header\n");
    REQUIRE(end != std::string::npos);
    const auto at = ply.find("element vertex ");
    REQUIRE(at != std::string::npos);
    const std::size_t n = std::stoull(ply.substr(at + 15));
    CHECK(n > 0);
    CHECK(ply.size() == end + 11 + n * ply_record_bytes(ply.substr(0, end)));
  }
  for (const char* name : {"sensor.json", "metrics.json"}) {
    CAPTURE(name);
    CHECK(nlohmann::json::accept(read_file(out / name)));
  }
}

std::set<std::string> names_in(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

}  // namespace

TEST_CASE("lts-sim: a good scene writes the whole output set (baseline for the bad-input tests)") {
  TempDir dir;
  const fs::path scene = dir.path / "scene.toml";
  write_file(scene, SceneText(kPlate).text());
  const Run r = lts_sim({scene.string(), "--out", (dir.path / "out").string(), "-q"}, dir.path);
  CAPTURE(r.err);
  REQUIRE(r.status == 0);
  CHECK(names_in(dir.path / "out") == kOutputs);
  check_outputs_whole(dir.path / "out");
}

TEST_CASE("lts-sim --report that cannot be written: status 2 before the scan, naming the option") {
  TempDir dir;
  const fs::path scene = dir.path / "scene.toml";
  write_file(scene, SceneText(kPlate).text());
  const Run r = lts_sim({scene.string(), "--report", (scene / "r.html").string(), "-q"}, dir.path);
  CHECK(r.status == 2);
  CHECK(r.err.find("lts-sim: --report: " + (scene / "r.html").string() + ": ") == 0);
  CHECK(r.err.find("is not a folder") != std::string::npos);
  CHECK(r.out.empty());  // refused before the scan printed anything
  const Run f = lts_sim({scene.string(), "--report", dir.path.string(), "-q"}, dir.path);
  CHECK(f.status == 2);
  CHECK(f.err.find("--report: " + dir.path.string() + " is a folder") != std::string::npos);
}

TEST_CASE("lts-sim --peaks with --mc: status 2 before the scan, naming both options") {
  TempDir dir;
  const fs::path scene = dir.path / "scene.toml";
  write_file(scene, SceneText(kPlate).text());
  const fs::path out = dir.path / "out";
  const Run r = lts_sim({scene.string(), "--peaks", "cog", "--mc", "20", "--out", out.string(), "-q"}, dir.path);
  CHECK(r.status == 2);
  CHECK(r.err.rfind("lts-sim: --peaks and --mc together are not supported", 0) == 0);
  CHECK(r.out.empty());  // refused before the scan printed anything
  CHECK(!fs::exists(out));
}

TEST_CASE("lts-sim bad meshes: status 2, one line naming the mesh file, --out untouched") {
  TempDir dir;
  SUBCASE("missing mesh") {
    check_bad_scene(dir, SceneText((dir.path / "nowhere.obj").string()).text(), {"nowhere.obj", "cannot open"});
  }
  SUBCASE("unreadable mesh (not a mesh format)") {
    const fs::path m = dir.path / "junk.obj";
    write_file(m, std::string("\x7f\x45\x4c\x46\x02\x01\x01\0\0\0 binary junk \xff\xfe\n", 27));
    check_bad_scene(dir, SceneText(m.string()).text(), {"junk.obj"});
  }
  SUBCASE("an extension no reader has (.wrl: VRML, not in assimp 5.2): says so, not another format's complaint") {
    // Before: assimp's last reader tried spoke ("BLEND: BLENDER magic bytes are missing" for
    // assimp-testmodels' Wuson.wrl, "No suitable reader found ..." here).
    const fs::path m = dir.path / "part.wrl";
    write_file(m, "#VRML V2.0 utf8\nShape { geometry Box { size 1 1 1 } }\n");
    check_bad_scene(dir, SceneText(m.string()).text(), {"part.wrl", "no reader for '.wrl' files", "export the part as STEP"});
  }
  SUBCASE("PLY header without end_header (assimp 5.2 would never return)") {
    const fs::path m = dir.path / "cut.ply";
    write_file(m, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n");
    check_bad_scene(dir, SceneText(m.string()).text(), {"cut.ply", "end_header"});
  }
  SUBCASE("face index out of range") {
    const fs::path m = dir.path / "index.obj";
    write_file(m, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n");
    check_bad_scene(dir, SceneText(m.string()).text(), {"index.obj", "out of range"});
  }
  SUBCASE("empty mesh file") {
    const fs::path m = dir.path / "empty.obj";
    write_file(m, "");
    check_bad_scene(dir, SceneText(m.string()).text(), {"empty.obj"});
  }
  SUBCASE("mesh with vertices and no faces") {
    const fs::path m = dir.path / "nofaces.obj";
    write_file(m, "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
    check_bad_scene(dir, SceneText(m.string()).text(), {"nofaces.obj"});
  }
  SUBCASE("NaN vertex") {
    const fs::path m = dir.path / "nan.ply";
    write_file(m, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                  "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                  "0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n");
    check_bad_scene(dir, SceneText(m.string()).text(), {"nan.ply", "not finite"});
  }
  SUBCASE("infinite vertex") {
    const fs::path m = dir.path / "inf.obj";
    write_file(m, "v 0 0 0\nv 1e999 0 0\nv 0 1 0\nf 1 2 3\n");
    check_bad_scene(dir, SceneText(m.string()).text(), {"inf.obj", "not finite"});
  }
  SUBCASE("only zero-area triangles (one zero-area triangle among others is dropped and counted)") {
    const fs::path m = dir.path / "flat.obj";
    write_file(m, "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 3 2\n");
    check_bad_scene(dir, SceneText(m.string()).text(), {"flat.obj", "no triangles of non-zero area"});
  }
  SUBCASE("bad fixture mesh") {
    SceneText s(kPlate);
    s.add("[[fixture]]");
    s.add("mesh = \"" + (dir.path / "no_fixture.obj").string() + "\"");
    check_bad_scene(dir, s.text(), {"no_fixture.obj", "cannot open"});
  }
}

TEST_CASE("lts-sim bad scenes: status 2, one line naming scene.toml:line, --out untouched") {
  TempDir dir;
  const std::string file = (dir.path / "scene.toml").string();
  auto at = [&](int line) { return file + ":" + std::to_string(line) + ":"; };
  SUBCASE("unknown key") {
    SceneText s(kPlate);
    const int line = s.replace("fan_deg", "fan_angle = 30");
    check_bad_scene(dir, s.text(), {at(line), "fan_angle"});
  }
  SUBCASE("two unknown keys: the first in the file is named (lts::TomlTable's order, not the table's alphabetical one)") {
    SceneText s(kPlate);
    const int line = s.replace("fan_deg", "zeta = 30");
    s.replace("samples", "alpha = 128");
    check_bad_scene(dir, s.text(), {at(line) + " [laser] unknown key 'zeta'"});
  }
  SUBCASE("unknown section") {
    SceneText s(kPlate);
    const int line = s.add("[lights]");
    check_bad_scene(dir, s.text(), {at(line), "lights"});
  }
  SUBCASE("negative size") {
    SceneText s(kPlate);
    const int line = s.replace("size_mm", "size_mm = [80, -80, 120]");
    check_bad_scene(dir, s.text(), {at(line), "size_mm"});
  }
  SUBCASE("negative standoff") {
    SceneText s(kPlate);
    const int line = s.replace("standoff_mm", "standoff_mm = -320");
    check_bad_scene(dir, s.text(), {at(line), "standoff_mm"});
  }
  SUBCASE("wrong type") {
    SceneText s(kPlate);
    const int line = s.replace("fan_deg", "fan_deg = \"wide\"");
    check_bad_scene(dir, s.text(), {at(line), "fan_deg", "number"});
  }
  SUBCASE("NaN number") {
    SceneText s(kPlate);
    const int line = s.replace("speed_mm_s", "speed_mm_s = nan");
    check_bad_scene(dir, s.text(), {at(line), "speed_mm_s", "finite"});
  }
  SUBCASE("unknown camera ID") {
    SceneText s(kPlate);
    const int line = s.replace("camera = ", "camera = \"basler-aca1300-999um\"");
    check_bad_scene(dir, s.text(), {at(line), "basler-aca1300-999um"});
  }
  SUBCASE("unknown lens ID") {
    SceneText s(kPlate);
    const int line = s.replace("lens = ", "lens = \"computar-nope\"");
    check_bad_scene(dir, s.text(), {at(line), "computar-nope"});
  }
  SUBCASE("TOML syntax error") {
    SceneText s(kPlate);
    const int line = s.replace("[motion]", "[motion");
    check_bad_scene(dir, s.text(), {at(line)});
  }
  SUBCASE("no camera") {
    SceneText s(kPlate);
    for (const char* k : {"[[camera]]", "camera = ", "lens = ", "standoff_mm", "tilt_deg", "side", "target_mm"})
      s.replace(k, "");
    check_bad_scene(dir, s.text(), {file, "camera"});
  }
  SUBCASE("ROI outside the sensor") {
    SceneText s(kPlate);  // the camera has 1024 rows (catalogue)
    const int line = s.replace("side", "roi_rows = [1000, 100]");
    check_bad_scene(dir, s.text(), {at(line), "roi_rows"});
  }
  SUBCASE("frame rate above what the catalogue camera reaches with its ROI") {
    // basler-aca1300-200um: 1024 rows at 200 Hz full frame (catalogue); 1000 Hz needs an ROI.
    SceneText s(kPlate);
    s.replace("frame_rate_hz", "frame_rate_hz = 1000");
    check_bad_scene(dir, s.text(), {file, "basler-aca1300-200um", "Hz", "roi_rows"});
  }
  SUBCASE("image frame past the last frame (fails while outputs are being written)") {
    SceneText s(kPlate);
    s.add("[output]");
    s.add("images = [0, 999999]");
    check_bad_scene(dir, s.text(), {file, "images", "999999"});
  }
  SUBCASE("image frame listed twice (would write one file twice)") {
    SceneText s(kPlate);
    s.add("[output]");
    const int line = s.add("images = [1, 1]");
    check_bad_scene(dir, s.text(), {at(line), "images", "twice"});
  }
  SUBCASE("missing scene file") {
    const fs::path out = dir.path / "out";
    const Run r = lts_sim({(dir.path / "absent.toml").string(), "--out", out.string()}, dir.path);
    CAPTURE(r.err);
    CHECK(r.status == 2);
    CHECK(count_lines(r.err) == 1);
    CHECK(r.err.find("absent.toml") != std::string::npos);
    CHECK(snapshot(out).empty());
  }
}
