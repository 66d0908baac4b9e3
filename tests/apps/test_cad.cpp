// End-to-end: lts-design and lts-sim on real CAD files (occt-misc, gmsh-doc; scripts/install-deps.sh):
// the part's size line, --list-groups, --units, a design or the binding constraint, and the
// mesher's memory budget (--max-memory) in both programs.
#include <doctest/doctest.h>

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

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
  // --deflection is meant in the scaled part: 0.2 mm of it is the 20 mm of the file above.
  const Out s = run("lts-design --part " + kHammer + " --pz 2 --deflection 0.2 -q --cameras basler-daa1440-220um --no-refine --scale 0.01");
  CHECK(s.text.find("size 131.8 x 42.88 x 384.3 mm") != std::string::npos);
  CHECK(s.text.find("warning") == std::string::npos);
}

TEST_CASE("lts-design on hammer.iges at --pz 0.02 (38 m, a 0.005 mm deflection): refused before meshing, in a second") {
  if (!std::filesystem::exists(kHammer)) return;
  // The estimate (about 1.7e7 triangles, 18 GB) passes a 4 GB budget: refused before meshing, the
  // size and the unit hint in the message. Before the estimate the mesher ran until the budget
  // (4 GB: some 20 s; the default 80 % of what is free: 106 s, 19 GB).
  const Out o = run("lts-design --part " + kHammer + " --pz 0.02 --max-memory 4G");
  CHECK(o.status == 2);
  CHECK(o.text.find("lts-design: " + kHammer + ": the part is 1.332e+04 x 4379 x 3.891e+04 mm: tessellating it at a "
                    "deflection of 0.005 mm would make about 1.6") != std::string::npos);
  CHECK(o.text.find("--max-memory") != std::string::npos);
  CHECK(o.text.find("larger than 5 m, read in the file's own unit") != std::string::npos);
  // A normal part at the same request is meshed.
  const Out screw = run("lts-design --part " + kScrew + " --pz 0.02 --max-memory 4G --list-groups");
  CHECK(screw.status == 0);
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
  // Refused before meshing on its estimate (about 0.26 M triangles, 0.28 GB), the budget named.
  const std::string stopped = "lts-sim: " + kScrew + ": the part is ";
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

namespace {

// The triangles --list-groups counts over all groups (a group's line: name, triangles, area, box;
// names may hold blanks, so the two numbers are read back from the box's "  [").
long listed_triangles(const std::string& text) {
  long total = 0;
  std::size_t at = text.find('\n');  // the header
  while (at != std::string::npos && at + 1 < text.size()) {
    const std::size_t end = text.find('\n', at + 1);
    const std::string line = text.substr(at + 1, end == std::string::npos ? std::string::npos : end - at - 1);
    at = end;
    const std::size_t box = line.rfind("  [");
    if (box == std::string::npos) continue;
    std::istringstream words(line.substr(0, box));
    std::vector<std::string> w;
    for (std::string s; words >> s;) w.push_back(s);
    if (w.size() >= 3) total += std::stol(w[w.size() - 2]);
  }
  return total;
}

}  // namespace

TEST_CASE("--deflection is meant in the part as scaled: --units and --scale tessellate screw.step as the same chord in mm") {
  if (!std::filesystem::exists(kScrew)) return;
  // screw.step is in mm. Read as cm (--units cm) or scaled by 10 (--scale 10), the part is 10 x
  // larger, so a deflection of 0.5 mm of that part is 0.05 mm of the file: OpenCASCADE must mesh it
  // exactly as --deflection 0.05 on the file as it is (the same triangles; before, the 0.5 went to
  // the mesher in the file's mm and gave a 10 x coarser faceting than the line said).
  const Out plain = run("lts-design --part " + kScrew + " --list-groups --deflection 0.05");
  REQUIRE(plain.status == 0);
  const long n = listed_triangles(plain.text);
  CHECK(n > 1000);  // 1 462 (tests/cad)
  const Out cm = run("lts-design --part " + kScrew + " --list-groups --deflection 0.5 --units cm");
  CHECK(cm.status == 0);
  CHECK(listed_triangles(cm.text) == n);
  const Out scaled = run("lts-design --part " + kScrew + " --list-groups --deflection 0.5 --scale 10");
  CHECK(scaled.status == 0);
  CHECK(listed_triangles(scaled.text) == n);
  // The coarser chord at the file's scale is a different (smaller) mesh: the count can tell.
  const Out coarse = run("lts-design --part " + kScrew + " --list-groups --deflection 0.5");
  CHECK(listed_triangles(coarse.text) < n);

  // lts-sim: [part] scale and units do the same to [part] deflection_mm.
  const std::filesystem::path scene = std::string(LTS_BINARY_DIR) + "/test_cad_deflection_scale.toml";
  auto write_scene = [&](const std::string& part_keys) {
    std::ofstream f(scene);
    f << "[part]\nmesh = \"" << kScrew << "\"\n" << part_keys << "\n\n"
      << "[[laser]]\norigin_mm = [0, 0, 400]\nfan_deg = 30\nsamples = 256\n\n"
      << "[[camera]]\ncamera = \"basler-aca1300-200um\"\nlens = \"computar-m1614-mp2\"\nstandoff_mm = 320\n"
      << "tilt_deg = 30\nside = \"-y\"\ntarget_mm = [0, 0, 20]\n\n"
      << "[motion]\nspeed_mm_s = 40\naccel_mm_s2 = 1000\nframe_rate_hz = 200\n";
  };
  for (const char* keys : {"deflection_mm = 0.5\nscale = 10", "deflection_mm = 0.5\nscale = [10, 2, 1]",
                           "deflection_mm = 0.5\nunits = \"cm\""}) {
    CAPTURE(keys);
    write_scene(keys);
    const Out s = run("lts-sim " + scene.string() + " --list-groups");
    CHECK(s.status == 0);
    CHECK(listed_triangles(s.text) == n);
  }
  std::filesystem::remove(scene);
}

TEST_CASE("lts-design on a part that nothing measures (bearing.iges, 0.122 mm in its stated mm): the hint names the part's size, not --rig dual") {
  // occt-misc bearing.iges says MM but holds metres: 0.122 mm across. Every scan measured no
  // point, and the nearest miss said "(try --rig dual)", which cannot help (main's lts-design).
  const std::string bearing = "/usr/share/opencascade/data/iges/bearing.iges";
  if (!std::filesystem::exists(bearing)) return;
  const Out o = run("lts-design --part " + bearing + " --pz 0.02 -q --cameras basler-aca1920-25uc");
  CHECK(o.status == 3);
  CHECK(o.text.find("smaller than 1 mm") != std::string::npos);  // the size warning
  CHECK(o.text.find("no points measured") != std::string::npos);
  CHECK(o.text.find("(nothing measured: check the part's size line, --units, --scale and --rotate-deg)") != std::string::npos);
  CHECK(o.text.find("try --rig dual") == std::string::npos);
}

TEST_CASE("lts-design --rig dual that still misses coverage (linkrods.step) names what is left to try") {
  // occt-misc linkrods.step, 5 x 1.5 x 2 mm: single rig 0.51 "(try --rig dual)", dual 0.66 and
  // before, no hint at all.
  const std::string linkrods = "/usr/share/opencascade/data/step/linkrods.step";
  if (!std::filesystem::exists(linkrods)) return;
  const Out o = run("lts-design --part " + linkrods + " --pz 0.02 -q --rig dual --cameras basler-aca1440-220um");
  CHECK(o.status == 3);
  CHECK(o.text.find("coverage 0.") != std::string::npos);
  CHECK(o.text.find("(two cameras still miss it: lower --coverage, or name the surfaces to measure with --target, see "
                    "--list-groups)") != std::string::npos);
  CHECK(o.text.find("try --rig dual") == std::string::npos);
}
