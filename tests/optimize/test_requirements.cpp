// lts-design against DESIGN.md "Requirements: one meaning each": the search and the verification
// agree on py on curved parts (an analytic sphere and cylinder), and lts-sim's checks on the same
// scene give the same numbers; the station's limits; the ranking's filters and per-camera rows;
// the messages (nearest miss, outputs checked first, SIGTERM).
#include <doctest/doctest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "../sim/analytic_meshes.hpp"
#include "lts/catalog/catalog.hpp"
#include "detail.hpp"  // optimize/src: the search's steps
#include "lts/optimize/design.hpp"
#include "lts/sim/requirements.hpp"
#include "lts/sim/scene.hpp"

using namespace lts;
namespace fs = std::filesystem;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct Placed {
  sim::Placement placement;
  sim::Simulator simulator;
  optimize::PartInfo part;
  Placed(const sim::Mesh& mesh, const optimize::DesignRequest& q)
      : placement(optimize::centred_placement(mesh)),
        simulator(mesh, placement, {}, optimize::coverage_spec(q), 2),
        part(optimize::part_info(simulator, placement)) {}
};

// Runs lts-design with args; stdout and stderr into out / err; returns the exit status.
int run_cli(const std::string& args, std::string& out, std::string& err) {
  const fs::path exe = fs::path(LTS_BINARY_DIR) / "bin/lts-design";
  REQUIRE_MESSAGE(fs::exists(exe), "build lts-design first: " << exe);
  const std::string tag = std::to_string(::getpid());
  const fs::path o = fs::temp_directory_path() / ("lts_req_out." + tag), e = fs::temp_directory_path() / ("lts_req_err." + tag);
  const int status = std::system((exe.string() + " " + args + " -q > " + o.string() + " 2> " + e.string()).c_str());
  auto slurp = [](const fs::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  out = slurp(o);
  err = slurp(e);
  fs::remove(o);
  fs::remove(e);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The search (cheap fidelity) and the verification (full) of the sized design of one pair on a
// part: both report ps_y = py exactly (speed / frame rate), the surface spacing above it, and
// lts-sim's checks of make_scene's scene pass py with the verification's very number.
void search_and_verify_agree(const sim::Mesh& mesh, double min_surface_ratio) {
  const auto& dev = catalog::Catalog::builtin();
  optimize::DesignRequest q;
  q.pz_mm = 0.05;
  q.py_mm = 0.25;
  const Placed placed(mesh, q);
  const optimize::Pair pair{&dev.camera("ids-ui-3160cp-m-gl"), &dev.lens("kowa-lm16jc10m")};
  const optimize::Sizing sz = optimize::size_pair(pair, nullptr, nullptr, placed.part, q);
  REQUIRE(sz.design);
  const optimize::Evaluator ev{&placed.simulator, &placed.part, &q};
  const optimize::Performance cheap = ev.evaluate(*sz.design, pair, q.search);
  const optimize::Performance full = ev.evaluate(*sz.design, pair, q.verify);
  REQUIRE(full.points > 1000);
  CHECK(sz.estimate.ps_y_mm == doctest::Approx(0.25).epsilon(1e-12).scale(0));
  CHECK(cheap.ps_y_mm == doctest::Approx(0.25).epsilon(1e-9).scale(0));
  CHECK(full.ps_y_mm == doctest::Approx(0.25).epsilon(1e-9).scale(0));
  // The curved surface: its 3D spacing along the scan is larger, and reported apart.
  MESSAGE("ps_surface p95 " << full.ps_surface_mm << " mm for py 0.25 mm");
  CHECK(full.ps_surface_mm > min_surface_ratio * 0.25);
  CHECK(optimize::check_constraints(full, *sz.design, pair, nullptr, q).find("ps_y") == std::string::npos);
  // lts-sim on the scene lts-design writes: the same ps_y, passing.
  sim::Scene scene = optimize::make_scene(*sz.design, pair, placed.part, q, {});
  scene.requirements.py_mm = 0.25;
  const auto [cams, laser, traj] = sim::scan_setup(scene, placed.simulator);
  sim::ScanOptions o;
  o.quantile = scene.requirements.quantile;
  const sim::ScanResult r = placed.simulator.scan(cams, laser, traj, scene.housing, o);
  const auto checks = sim::check_requirements(r.metrics, scene.requirements, scene.housing);
  bool py_seen = false;
  for (const auto& c : checks)
    if (c.name == "py") {
      py_seen = true;
      CHECK(c.pass);
      CHECK(c.value == full.ps_y_mm);
    }
  CHECK(py_seen);
}

}  // namespace

TEST_CASE("sphere: search and verification agree on py (speed / profile rate), ps_surface is apart") {
  // A sphere of radius 30 mm on the table: slopes along the scan reach 80 deg on the target, so the
  // old definition (the 3D spacing's p95) read 1.5-2.6 x py there and failed every design.
  search_and_verify_agree(test::sphere_mesh(30, Eigen::Vector3d(0, 0, 30)), 1.3);
}

TEST_CASE("cylinder across the scan: search and verification agree on py") {
  // Axis along X (the laser line), so the surface slopes along the scan (Y) as on the sphere.
  // 40 mm long, 60 mm across: lts-design's placement keeps the narrower side (the axis) along X.
  search_and_verify_agree(test::cylinder_x_mesh(30, -20, 20, 30), 1.3);
}

TEST_CASE("envelope_excess_mm: the camera's housing outside the box, by hand") {
  // Camera at standoff 300 mm, tilt 60 deg, side -y, from the working point (0, 0, wz): centre
  // (0, -300 sin 60, wz + 300 cos 60) = (0, -259.81, wz + 150); housing 40 x 40 x 90 reaches
  // y = -279.81; an envelope 400 wide in y ends at -200: 79.81 mm outside.
  optimize::DesignRequest q;
  q.envelope_mm = Eigen::Vector3d(400, 400, 1000);
  optimize::PartInfo part;
  part.working_point_mm = Eigen::Vector3d(0, 0, 10);
  optimize::Design d;
  d.standoff_mm = 300;
  d.tilt_deg = 60;
  d.side = -1;
  d.laser_height_mm = 200;
  CHECK(optimize::envelope_excess_mm(d, part, q) == doctest::Approx(300 * std::sin(60 * kDeg) + 20 - 200).epsilon(1e-9).scale(0));
  q.envelope_mm = Eigen::Vector3d(1000, 1000, 150);  // now the laser's housing top (10 + 200 + 45) binds
  CHECK(optimize::envelope_excess_mm(d, part, q) == doctest::Approx(10 + 200 + 45 - 150).epsilon(1e-9).scale(0));
  q.envelope_mm = Eigen::Vector3d::Zero();
  CHECK(optimize::envelope_excess_mm(d, part, q) < 0);
}

TEST_CASE("station limits: --tilt-max bounds the sizing and the search, --standoff-max drops pairs") {
  // The plate's pair, focused thin lens (DESIGN.md "Optics"): eq. 13 puts it at d = f (1 + 84 / s)
  // = 16 (1 + 84 / 9.216) = 161.83 mm, beyond the lens MOD (150 mm): PS_V = 4.8 um x (d - 16) / 16
  // = 0.04375 mm, so pz 0.08 needs sin(tilt) >= 0.04375 / (0.97 x 0.08): 34.3 deg; at --tilt-max 30
  // the best ps_z is 0.04375 / sin 30 = 0.0875 mm > pz.
  const auto& dev = catalog::Catalog::builtin();
  const sim::Mesh plate = sim::load_mesh(fs::path(LTS_SOURCE_DIR) / "examples/plate.obj");
  optimize::DesignRequest q;
  q.pz_mm = 0.08;
  q.tilt_max_deg = 40;
  const Placed placed(plate, q);
  const optimize::Pair pair{&dev.camera("ids-ui-3160cp-m-gl"), &dev.lens("kowa-lm16jc10m")};
  const optimize::Sizing sz = optimize::size_pair(pair, nullptr, nullptr, placed.part, q);
  REQUIRE(sz.design);
  CHECK(sz.design->standoff_mm == doctest::Approx(16 * (1 + 84 / 9.216)).epsilon(1e-9).scale(0));
  CHECK(sz.design->tilt_deg == doctest::Approx(std::asin(0.04375 / (0.97 * 0.08)) / kDeg).epsilon(1e-6).scale(0));
  CHECK(optimize::search_box(pair, sz, placed.part, q).hi[1] == 40);
  q.tilt_max_deg = 30;
  const optimize::Sizing steep = optimize::size_pair(pair, nullptr, nullptr, placed.part, q);
  REQUIRE_FALSE(steep.design);
  CHECK(steep.best_ps_z_mm == doctest::Approx(0.0875).epsilon(1e-9).scale(0));
  CHECK(steep.detail.find("at --tilt-max 30 deg") != std::string::npos);
  q.tilt_max_deg = 40;
  // --standoff-min = --standoff-max = the sizing's standoff: the search box is that one standoff,
  // not the 0.1 % above it it used to open (a nearest miss then reported 1001 mm at --standoff-max
  // 1000).
  q.standoff_min_mm = q.standoff_max_mm = sz.design->standoff_mm;
  const optimize::Sizing pinned = optimize::size_pair(pair, nullptr, nullptr, placed.part, q);
  REQUIRE(pinned.design);
  const optimize::SearchBox box = optimize::search_box(pair, pinned, placed.part, q);
  CHECK(box.hi[0] == q.standoff_max_mm);
  CHECK(box.lo[0] == q.standoff_max_mm);
  q.standoff_min_mm = 50;
  q.standoff_max_mm = 120;
  const optimize::Sizing far = optimize::size_pair(pair, nullptr, nullptr, placed.part, q);
  CHECK_FALSE(far.design);
  CHECK(far.reason == "standoff beyond --standoff-max");
  CHECK(far.detail.find("standoff 162 mm") != std::string::npos);
  CHECK(far.detail.find("> --standoff-max 120 mm") != std::string::npos);
}

TEST_CASE("filters: --mono, --global-shutter and --vendor leave out exactly those cameras") {
  const auto& dev = catalog::Catalog::builtin();
  optimize::DesignRequest q;
  q.pz_mm = 0.05;
  q.mono_only = true;
  q.global_shutter_only = true;
  int colour = 0, rolling_mono = 0;
  for (const auto& c : dev.cameras()) {
    colour += c.colour != catalog::Colour::mono;
    rolling_mono += c.colour == catalog::Colour::mono && c.shutter != catalog::Shutter::global;
  }
  const optimize::Enumeration e = optimize::enumerate_pairs(dev, q);
  REQUIRE_FALSE(e.pairs.empty());
  for (const auto& p : e.pairs) {
    CHECK(p.camera->colour == catalog::Colour::mono);
    CHECK(p.camera->shutter == catalog::Shutter::global);
  }
  CHECK(e.filtered.at("camera not mono (--mono)") == colour);
  CHECK(e.filtered.at("camera not global shutter (--global-shutter)") == rolling_mono);
  q.mono_only = q.global_shutter_only = false;
  q.vendors = {"Basler"};
  for (const auto& p : optimize::enumerate_pairs(dev, q).pairs) CHECK(p.camera->vendor == "Basler");
  q.vendors = {"no-such-vendor"};
  CHECK_THROWS_WITH_AS(optimize::enumerate_pairs(dev, q), doctest::Contains("--vendor"), optimize::RequestError);
}

TEST_CASE("ranking: one design per camera model by default, every lens with --per-camera 0") {
  const auto& dev = catalog::Catalog::builtin();
  const sim::Mesh plate = sim::load_mesh(fs::path(LTS_SOURCE_DIR) / "examples/plate.obj");
  optimize::DesignRequest q;
  q.pz_mm = 0.08;
  q.py_mm = 0.4;
  q.camera_ids = {"ids-ui-3160cp-m-gl"};
  q.lens_ids = {"kowa-lm16jc10m", "computar-m3514-mp"};
  q.top = 5;
  q.max_evals = 12;
  const optimize::DesignReport one = optimize::run_design(plate, dev, q);
  q.per_camera = 0;
  const optimize::DesignReport all = optimize::run_design(plate, dev, q);
  REQUIRE(all.ranked.size() == 2);  // both lenses work for this camera
  CHECK(one.ranked.size() == 1);
  CHECK(one.ranked[0].design.lens_id == all.ranked[0].design.lens_id);  // the best lens is kept
}

TEST_CASE("lts-design: outputs that cannot be written are refused before the search (exit 2, not 3)") {
  // --pz 0.0005 has no feasible pair (exit 3 after the search): exit 2 shows the check came first.
  std::string out, err;
  CHECK(run_cli("--part examples/plate.obj --pz 0.0005 --json examples/plate.obj/r.json", out, err) == 2);
  CHECK(err.find("--json: examples/plate.obj/r.json: ") == 0 + std::string("lts-design: ").size());
  CHECK(err.find("is not a folder") != std::string::npos);
  CHECK(out.empty());
  CHECK(run_cli("--part examples/plate.obj --pz 0.0005 --out examples/plate.obj", out, err) == 2);
  // The output set refuses it first (sim::output_folder, before the lock is taken).
  CHECK(err.find("--out examples/plate.obj: exists and is not a folder") != std::string::npos);
  CHECK(run_cli("--part examples/plate.obj --pz 0.0005 --pareto examples", out, err) == 2);
  CHECK(err.find("--pareto") != std::string::npos);
  CHECK(run_cli("--part examples/plate.obj --pz 0.0005 --report examples/plate.obj/r.html", out, err) == 2);
  CHECK(err.find("--report: examples/plate.obj/r.html: ") == std::string("lts-design: ").size());
  CHECK(run_cli("--part examples/plate.obj --pz 0.0005 --report examples", out, err) == 2);
  CHECK(err.find("--report: examples is a folder") != std::string::npos);
}

TEST_CASE("lts-design: the nearest miss names its binding constraint, and --out writes exactly that design") {
  // One pair, a coverage it cannot reach (the whole surface, bottom included).
  const fs::path dir = fs::temp_directory_path() / ("lts_req_near." + std::to_string(::getpid()));
  fs::remove_all(dir);
  std::string out, err;
  const int rc = run_cli("--part examples/plate.obj --pz 0.08 --py 0.4 --cameras ids-ui-3160cp-m-gl --lenses "
                         "kowa-lm16jc10m --target all --max-evals 10 --out " + dir.string() + " --json " +
                         (dir.string() + ".json"), out, err);
  CHECK(rc == 3);
  CHECK(std::count(err.begin(), err.end(), '\n') == 1);
  const std::regex re("nearest: ids-ui-3160cp-m-gl \\+ kowa-lm16jc10m at ([0-9.]+) mm, tilt ([0-9.]+) deg, "
                      "([0-9]+)\\+([0-9]+) rows: coverage ([0-9.]+) < 0.9900");
  std::smatch m;
  REQUIRE_MESSAGE(std::regex_search(err, m, re), err);
  const sim::Scene scene = sim::read_scene(dir / "scene.toml", catalog::Catalog::builtin());
  REQUIRE(scene.cameras.size() == 1);
  CHECK(scene.cameras[0].lens_id == "kowa-lm16jc10m");
  CHECK(std::abs(scene.cameras[0].standoff_mm - std::stod(m[1])) < 0.051);
  CHECK(std::abs(scene.cameras[0].tilt_deg - std::stod(m[2])) < 0.0051);
  CHECK(scene.cameras[0].roi_rows[0] == std::stoi(m[3]));
  CHECK(scene.cameras[0].roi_rows[1] == std::stoi(m[4]));
  // The coverage the message names is the one the scene's re-simulation measures (printed line).
  std::smatch c;
  REQUIRE_MESSAGE(std::regex_search(out, c, std::regex("nearest miss: .*scene.toml \\(lts-sim .*: coverage ([0-9.]+),")), out);
  CHECK(c[1].str() == m[5].str());
  // The dropped table names whole constraints ("search: no" was a cut label).
  std::ifstream jin(dir.string() + ".json");
  const nlohmann::json j = nlohmann::json::parse(jin);
  const std::set<std::string> kinds = {"no points measured", "housing collides with the part", "envelope", "ps_z",
                                       "ps_y", "ps_x", "ps_surface", "coverage", "clearance", "frame rate", "speed"};
  int labelled = 0;
  for (const auto& [key, n] : j.at("dropped").items())
    for (const std::string pre : {"search: ", "verified: "})
      if (key.rfind(pre, 0) == 0) {
        CAPTURE(key);
        CHECK(kinds.count(key.substr(pre.size())) == 1);
        ++labelled;
      }
  CHECK(labelled >= 1);
  CHECK(j.at("nearest").at("lens") == "kowa-lm16jc10m");
  CHECK(j.at("settings").at("standoff_mm") == nlohmann::json::array({50.0, 1000.0}));
  CHECK(j.at("settings").at("tilt_deg") == nlohmann::json::array({10.0, 75.0}));
  CHECK(j.at("settings").at("envelope_mm") == nlohmann::json::array({1500.0, 1500.0, 1200.0}));
  fs::remove(dir.string() + ".json");
  fs::remove_all(dir);
}

TEST_CASE("constraint_kind: whole constraint names for the dropped table") {
  CHECK(optimize::constraint_kind("no points measured (search)") == "no points measured");  // was "no"
  CHECK(optimize::constraint_kind("housing collides with the part") == "housing collides with the part");
  CHECK(optimize::constraint_kind("ps_z p95 0.0203 mm > pz 0.02 mm, coverage 0.9 < 0.99") == "ps_z");
  CHECK(optimize::constraint_kind("frame rate 200 Hz > 150 Hz at 800 rows") == "frame rate");
  CHECK(optimize::constraint_kind("envelope: a device is 12 mm outside") == "envelope");
}

TEST_CASE("lts-design: SIGTERM and SIGINT print one line") {
  for (int sig : {SIGTERM, SIGINT}) {
    CAPTURE(sig);
    const fs::path exe = fs::path(LTS_BINARY_DIR) / "bin/lts-design";
    const fs::path err = fs::temp_directory_path() / ("lts_req_sig." + std::to_string(::getpid()));
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      std::freopen("/dev/null", "w", stdout);
      std::freopen(err.c_str(), "w", stderr);
      ::execl(exe.c_str(), exe.c_str(), "--part", "examples/blade.obj", "--pz", "0.02", "-q", nullptr);
      ::_exit(127);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(800));
    ::kill(pid, sig);
    int status = 0;
    ::waitpid(pid, &status, 0);
    CHECK(WIFSIGNALED(status));
    if (WIFSIGNALED(status)) CHECK(WTERMSIG(status) == sig);
    std::ifstream in(err);
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string text = ss.str();
    CHECK(std::count(text.begin(), text.end(), '\n') == 1);
    CHECK(text.find(sig == SIGTERM ? "lts-design: terminated (SIGTERM)" : "lts-design: interrupted (SIGINT)") == 0);
    fs::remove(err);
  }
}

TEST_CASE("DesignRequest::check: values and IDs refused before anything is loaded") {
  const auto& dev = catalog::Catalog::builtin();
  optimize::DesignRequest q;
  q.pz_mm = 0.05;
  CHECK_NOTHROW(q.check(dev));
  q.tilt_max_deg = 95;
  CHECK_THROWS_WITH_AS(q.check(), doctest::Contains("--tilt-max"), optimize::RequestError);
  q.tilt_max_deg = 75;
  q.laser_id = "no-such-laser";
  CHECK_NOTHROW(q.check());  // values only
  CHECK_THROWS_WITH_AS(q.check(dev), doctest::Contains("--laser"), optimize::RequestError);
  q.laser_id.clear();
  q.lens_ids = {"no-such-lens"};
  CHECK_THROWS_WITH_AS(q.check(dev), doctest::Contains("no-such-lens"), optimize::RequestError);
  // lts-design checks the request before it loads the part: a missing part file is not reached.
  std::string out, err;
  CHECK(run_cli("--part examples/no_such_part.obj --pz 0.05 --tilt-max 95", out, err) == 2);
  CHECK(err.find("--tilt-max") != std::string::npos);
  CHECK(err.find("no_such_part") == std::string::npos);
}

TEST_CASE("plate, sparse scan: the screen and the verification agree on coverage (spacing vs radius)") {
  // py = 4 mm along the plate's 100 mm: 26 profiles, fewer than the search fidelity's 120 frames,
  // so the cheap run traces every profile (stride 1, 384 laser samples). Closed form: profiles py
  // apart with a coverage radius r cover min(1, 2 r / py) of the flat top between them. The full
  // fidelity's radius is 1.5 max(median ps_x, median ps_surface) = 1.5 py = 6 mm: all of it. The
  // screen's radius was 1.5 length / 120 = 1.25 mm: 2.5 / 4 = 0.625 of it, a sparse scan read as
  // holes. It is now bounded below by 1.5 py.
  const auto& dev = catalog::Catalog::builtin();
  const sim::Mesh plate = sim::load_mesh(fs::path(LTS_SOURCE_DIR) / "examples/plate.obj");
  optimize::DesignRequest q;
  q.pz_mm = 0.08;
  q.py_mm = 4;
  const Placed placed(plate, q);
  REQUIRE(placed.part.length_y_mm == doctest::Approx(100));
  const optimize::Pair pair{&dev.camera("ids-ui-3160cp-m-gl"), &dev.lens("kowa-lm16jc10m")};
  const optimize::Sizing sz = optimize::size_pair(pair, nullptr, nullptr, placed.part, q);
  REQUIRE(sz.design);
  const double r = optimize::search_coverage_radius_mm(placed.part, *sz.design, q.search);
  CHECK(r >= 1.5 * 4 * (1 - 1e-9));
  const optimize::Evaluator ev{&placed.simulator, &placed.part, &q};
  const optimize::Performance cheap = ev.evaluate(*sz.design, pair, q.search);
  const optimize::Performance full = ev.evaluate(*sz.design, pair, q.verify);
  MESSAGE("coverage: screen " << cheap.coverage << ", verified " << full.coverage << " (radius " << r << " mm)");
  REQUIRE(full.points > 1000);
  CHECK(full.ps_y_mm == doctest::Approx(4).epsilon(1e-9).scale(0));
  CHECK(full.coverage > 0.99);  // 2 r / py >= 1 with the full radius
  CHECK(cheap.coverage == doctest::Approx(full.coverage).epsilon(0.01).scale(0));
}

TEST_CASE("lts-design: the nearest miss names the height range when it is what binds") {
  // The blade stood on its edge (--rotate-deg 90 0 0: 140 x 20 x 50 mm) under a SICK Ranger3
  // (6 um pixels, 832 rows) with a 25 mm lens at the standoff d the message prints: PS_V = 6 um x
  // (d - 25) / 25 (focused thin lens), so at --tilt-min 45 the target's height range H needs
  // H sin 45 / PS_V rows (DESIGN.md triangulation model): more than the sensor has, whatever pz. The
  // message rounds d to whole mm: that moves the closed form by up to rows * 0.5 / (d - 25), plus
  // one for the rows' rounding.
  std::string out, err;
  const int rc = run_cli("--part examples/blade.obj --rotate-deg 90 0 0 --pz 0.05 --cameras sick-ranger3-60 --lenses "
                         "computar-v2528-mpy --tilt-min 45", out, err);
  CHECK(rc == 3);
  CHECK(std::count(err.begin(), err.end(), '\n') == 1);
  const std::regex re("no pair is feasible; nearest: sick-ranger3-60 \\+ computar-v2528-mpy: the target's height "
                      "range ([0-9.]+) mm needs ([0-9]+) rows at tilt 45.0 deg and ([0-9]+) mm; the sensor has 832");
  std::smatch m;
  REQUIRE_MESSAGE(std::regex_search(err, m, re), err);
  const double H = std::stod(m[1]), d = std::stod(m[3]);
  const double rows = H * std::sin(45 * kDeg) / (0.006 * (d - 25) / 25);
  CHECK(std::abs(std::stod(m[2]) - rows) <= rows * 0.5 / (d - 25) + 1.0);
  CHECK(std::stod(m[2]) > 832);
}

TEST_CASE("refine_pair: a 3D camera's sub-pixel step sets the tilt NLopt searches (Ranger3 on the plate)") {
  // Ranger3 (6 um, Hi3D step 1/16 px) + 25 mm lens at its 100 mm MOD: PS_V = 0.024 mm, so pz
  // 0.08 needs sin(tilt) >= 0.024 / 16 / 0.08 = 0.019 (1.1 deg): below --tilt-min, so every
  // tilt the search tries is the 10 deg bound, the fewest rows and fastest frames. Without the
  // step the search's tilt variable started at sin(tilt) = 0.85 x 0.024 / 0.08 (14.8 deg) and up:
  // on the 2CylinderEngine that corner (63-75 deg) held 1% of the target.
  const auto& dev = catalog::Catalog::builtin();
  const sim::Mesh plate = sim::load_mesh(fs::path(LTS_SOURCE_DIR) / "examples/plate.obj");
  optimize::DesignRequest q;
  q.pz_mm = 0.08;
  q.py_mm = 0.4;
  q.max_evals = 10;
  const Placed placed(plate, q);
  const optimize::Pair pair{&dev.camera("sick-ranger3-60"), &dev.lens("computar-v2528-mpy")};
  REQUIRE(pair.camera->v_step_px() == doctest::Approx(0.0625));
  const optimize::Sizing sz = optimize::size_pair(pair, nullptr, nullptr, placed.part, q);
  REQUIRE(sz.design);
  const optimize::Evaluator ev{&placed.simulator, &placed.part, &q};
  const optimize::Candidate c = optimize::refine_pair(pair, sz, nullptr, ev);
  CAPTURE(c.violation);
  CHECK(c.feasible);
  CHECK(c.design.tilt_deg == doctest::Approx(10).epsilon(1e-6).scale(0));
}

TEST_CASE("ranking: a design whose stripe noise exceeds pz ranks after one within pz, then by cycle time") {
  // The blade's two fastest verified designs at --pz 0.02 (lts-design --part examples/blade.obj
  // --pz 0.02): the Ranger3-60 with a 75 mm lens at 1000 mm and 13.8 deg, cycle 0.150 s, speckle
  // sigma_z 0.0878 mm, four times pz; the Ranger E55 with a 16 mm lens at 287.5 mm, cycle 0.155 s,
  // speckle 0.0165 mm. The slower one measures to pz; the faster one's noise undoes it.
  optimize::DesignRequest q;
  q.pz_mm = 0.02;
  optimize::Candidate far, near;
  far.estimate.cycle_time_s = 0.150;
  far.stripe.sigma_z_mm = 0.0878;
  near.estimate.cycle_time_s = 0.155;
  near.stripe.sigma_z_mm = 0.0165;
  CHECK(optimize::noise_above_pz(far, q));
  CHECK_FALSE(optimize::noise_above_pz(near, q));
  CHECK(optimize::ranks_before(near, far, q));
  CHECK_FALSE(optimize::ranks_before(far, near, q));
  // Both within a coarser pz (0.1 mm): cycle time alone, the faster first.
  q.pz_mm = 0.1;
  CHECK(optimize::ranks_before(far, near, q));
  CHECK_FALSE(optimize::ranks_before(near, far, q));
  // Both above pz: the smaller noise first, the nearest to what was asked (the slower one here).
  q.pz_mm = 0.01;
  CHECK(optimize::ranks_before(near, far, q));
  CHECK_FALSE(optimize::ranks_before(far, near, q));
  // ... and the same noise: cycle time.
  far.stripe.sigma_z_mm = near.stripe.sigma_z_mm;
  CHECK(optimize::ranks_before(far, near, q));
  far.stripe.sigma_z_mm = 0.0878;
  // At pz exactly (within the requirements' tolerance) a design is within.
  q.pz_mm = 0.0165;
  CHECK_FALSE(optimize::noise_above_pz(near, q));
  // The verified cycle time is the one ranked when there is one.
  q.pz_mm = 0.1;
  far.verified = optimize::Performance{};
  far.verified->cycle_time_s = 0.2;
  CHECK(optimize::ranks_before(near, far, q));
}
