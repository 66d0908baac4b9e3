// End-to-end: lts-design and lts-sim on real CAD files (occt-misc, gmsh-doc; scripts/install-deps.sh):
// the part's size line, --list-groups, --units, a design or the binding constraint, and the
// mesher's memory budget (--max-memory) in both programs.
#include <doctest/doctest.h>

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

struct Out {
  int status = -1;
  std::string text;  // stdout and stderr
};

Out run(const std::string& args) {
  const std::string cmd = std::string(LTS_BINARY_DIR) + "/bin/" + args + " 2>&1";
  Out o;
  FILE* p = ::popen(cmd.c_str(), "r");
  REQUIRE(p != nullptr);
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) o.text.append(buf, n);
  const int w = ::pclose(p);
  o.status = WIFEXITED(w) ? WEXITSTATUS(w) : -1;
  return o;
}

const std::string kScrew = "/usr/share/opencascade/data/step/screw.step";
const std::string kComponent8 = "/usr/share/doc/gmsh-doc/doc/gmsh/demos/boolean/component8.step.gz";
const std::string kHammer = "/usr/share/opencascade/data/iges/hammer.iges";

}  // namespace

TEST_CASE("lts-design --list-groups on screw.step: its 10 B-rep faces, named by the file's product") {
  if (!std::filesystem::exists(kScrew)) return;
  const Out o = run("lts-design --part " + kScrew + " --list-groups --deflection 0.05");
  CHECK(o.status == 0);
  CHECK(o.text.rfind("group ", 0) == 0);
  CHECK(o.text.find("the product name/face10 ") != std::string::npos);
  CHECK(o.text.find("the product name/face11 ") == std::string::npos);
}

TEST_CASE("lts-design on screw.step and component8.step.gz: size line in mm, then a design (0) or the binding constraint (3)") {
  if (!std::filesystem::exists(kScrew) || !std::filesystem::exists(kComponent8)) return;
  const std::string cheap = " --pz 0.05 -q --cameras basler-daa1440-220um --no-refine";
  const Out a = run("lts-design --part " + kScrew + cheap);
  CHECK((a.status == 0 || a.status == 3));
  // 19.84 x 19.99 x 42.3 mm (the file's millimetres, B-rep bounding box 19.84 x 20 x 42.3).
  CHECK(a.text.find("units file (the file's unit, millimetre), z up, tessellated at 0.0125 mm; size 19.84 x 19.99 x 42.3 mm") !=
        std::string::npos);
  if (a.status == 3) CHECK(a.text.find("no pair meets every constraint; nearest: ") != std::string::npos);
  const Out b = run("lts-design --part " + kComponent8 + cheap + " --units in");
  CHECK((b.status == 0 || b.status == 3));
  CHECK(b.text.find("units in (given)") != std::string::npos);
  CHECK(b.text.find("size 938.5 x 828.9 x 812.8 mm") != std::string::npos);  // 25.4 x (36.95, 32.63, 32)
  CHECK(b.text.find("1e+09") == std::string::npos);
}

TEST_CASE("lts-design on hammer.iges: 38 m in the file's own mm, warned, scaled by --scale") {
  if (!std::filesystem::exists(kHammer)) return;
  const Out o = run("lts-design --part " + kHammer + " --list-groups --deflection 20");
  CHECK(o.status == 0);
  const Out w = run("lts-design --part " + kHammer + " --pz 2 --deflection 20 -q --cameras basler-daa1440-220um --no-refine");
  CHECK(w.text.find("warning: " + kHammer + ": the part is 3.843e+04 mm across, larger than 5 m, read in the file's own unit: "
                      "if that is not the file's unit, give --units, or --scale (0.01 makes it 384.3 mm)") != std::string::npos);
  const Out s = run("lts-design --part " + kHammer + " --pz 2 --deflection 20 -q --cameras basler-daa1440-220um --no-refine --scale 0.01");
  CHECK(s.text.find("size 131.8 x 42.88 x 384.3 mm") != std::string::npos);
  CHECK(s.text.find("warning") == std::string::npos);
}

TEST_CASE("lts-sim --max-memory stops the CAD mesher: screw.step at 0.0003 mm refused at a 2 MB budget, met at 2 GB") {
  if (!std::filesystem::exists(kScrew)) return;
  // screw.step at 0.0003 mm is about 106 k triangles, which OpenCASCADE's mesher builds with some
  // 40 MB more resident memory (tests/cad/test_cad_import.cpp, bench_cad): 2 MB over what lts-sim
  // holds must stop it, whether the part is only listed or scanned; 2 GB must not.
  const std::filesystem::path scene = std::string(LTS_BINARY_DIR) + "/test_cad_max_memory.toml";
  {
    std::ofstream f(scene);
    f << "[part]\nmesh = \"" << kScrew << "\"\ndeflection_mm = 0.0003\n\n"
      << "[[laser]]\norigin_mm = [0, 0, 400]\nfan_deg = 30\nsamples = 256\n\n"
      << "[[camera]]\ncamera = \"basler-aca1300-200um\"\nlens = \"computar-m1614-mp2\"\nstandoff_mm = 320\n"
      << "tilt_deg = 30\nside = \"-y\"\ntarget_mm = [0, 0, 20]\n\n"
      << "[motion]\nspeed_mm_s = 40\naccel_mm_s2 = 1000\nframe_rate_hz = 200\n";
  }
  const std::string stopped = "lts-sim: " + kScrew + ": tessellating at a deflection of 0.0003 mm was stopped at ";
  for (const char* how : {" --list-groups", " --json -q"}) {
    CAPTURE(how);
    const Out tight = run("lts-sim " + scene.string() + how + " --max-memory 2M");
    CHECK(tight.status == 2);
    CHECK(tight.text.find(stopped) != std::string::npos);
    CHECK(tight.text.find("--max-memory") != std::string::npos);
  }
  const Out roomy = run("lts-sim " + scene.string() + " --list-groups --max-memory 2G");
  CHECK(roomy.status == 0);
  CHECK(roomy.text.find("the product name/face10 ") != std::string::npos);
  std::filesystem::remove(scene);
}
