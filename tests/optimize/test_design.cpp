// Tests of the design optimizer (lts_optimize) and lts-design.
#include <doctest/doctest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "lts/calc/design.hpp"
#include "lts/catalog/catalog.hpp"
#include "detail.hpp"  // optimize/src: the search's steps
#include "lts/optimize/design.hpp"
#include "lts/sim/mesh.hpp"
#include "lts/sim/requirements.hpp"
#include "lts/sim/scene.hpp"

using namespace lts;
namespace fs = std::filesystem;

namespace {

const sim::Mesh& plate() {
  static const sim::Mesh m = sim::load_mesh(fs::path(LTS_SOURCE_DIR) / "examples/plate.obj");
  return m;
}
const sim::Mesh& blade() {
  static const sim::Mesh m = sim::load_mesh(fs::path(LTS_SOURCE_DIR) / "examples/blade.obj");
  return m;
}

// Runs lts-design; returns the exit status, stderr in err. ctest runs each test case as its own
// process, two at a time: the stderr file is named by process id (a shared name let one case
// read the other's message, as CI did).
int run_cli(const std::string& args, std::string& err) {
  const fs::path exe = fs::path(LTS_BINARY_DIR) / "bin/lts-design";
  REQUIRE_MESSAGE(fs::exists(exe), "build lts-design first: " << exe);
  const fs::path err_file = fs::temp_directory_path() / ("lts_design_test_err." + std::to_string(::getpid()) + ".txt");
  const std::string cmd = exe.string() + " " + args + " -q > /dev/null 2> " + err_file.string();
  const int status = std::system(cmd.c_str());
  std::ifstream in(err_file);
  std::stringstream ss;
  ss << in.rdbuf();
  err = ss.str();
  in.close();
  fs::remove(err_file);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The plate's pair: IDS UI-3160CP (1920 x 1200, 4.8 um) + Kowa LM16JC10M (16 mm, MOD 150 mm).
optimize::DesignRequest plate_request(double pz) {
  optimize::DesignRequest q;
  q.pz_mm = pz;
  q.camera_ids = {"ids-ui-3160cp-m-gl"};
  q.lens_ids = {"kowa-lm16jc10m"};
  q.top = 1;
  q.max_evals = 20;
  return q;
}

// A part placed as lts-design places it, its simulator, and what the sizing reads of it.
struct PlacedPart {
  sim::Placement placement;
  sim::Simulator simulator;
  optimize::PartInfo part;
  PlacedPart(const sim::Mesh& mesh, const optimize::DesignRequest& q, int threads)
      : placement(optimize::centred_placement(mesh)),
        simulator(mesh, placement, {}, optimize::coverage_spec(q), threads),
        part(optimize::part_info(simulator, placement)) {}
};

}  // namespace

TEST_CASE("cycle_time_s is L/v + 2v/a, as the simulator's trajectory") {
  // Hand calculation: 100 mm at 50 mm/s with 500 mm/s^2: 2 s + 2 * 0.1 s = 2.2 s.
  CHECK(optimize::cycle_time_s(100, 50, 500) == doctest::Approx(2.2).epsilon(1e-12).scale(0));
  CHECK(optimize::cycle_time_s(100, 50, 0) == doctest::Approx(2.0).epsilon(1e-12).scale(0));
  sim::MotionSpec m;
  sim::PassSpec p;
  p.speed = 50;
  p.accel = 500;
  m.passes = {p};
  m.frame_rate_hz = 100;
  Eigen::AlignedBox3d b(Eigen::Vector3d(-10, -50, 0), Eigen::Vector3d(10, 50, 5));
  CHECK(sim::make_trajectory(m, b).cycle_time_s == doctest::Approx(2.2).epsilon(1e-12).scale(0));
}

TEST_CASE("max_frame_rate_hz interpolates the camera's frame time between integer rows") {
  const auto& cam = catalog::Catalog::builtin().camera("ids-ui-3160cp-m-gl");
  for (int rows : {1, 7, 100, 1200}) CHECK(optimize::max_frame_rate_hz(cam, rows) == doctest::Approx(cam.max_frame_rate_hz(rows)));
  const double t = 0.5 / cam.max_frame_rate_hz(100) + 0.5 / cam.max_frame_rate_hz(101);
  CHECK(optimize::max_frame_rate_hz(cam, 100.5) == doctest::Approx(1 / t).epsilon(1e-12).scale(0));
}

TEST_CASE("mark_pareto_front keeps the points no other beats in both ps_z and cycle time") {
  std::vector<optimize::ParetoPoint> p = {
      {"a", 0, 0.01, 10, false, false}, {"b", 0, 0.02, 5, false, false}, {"c", 0, 0.02, 6, false, false},
      {"d", 0, 0.03, 7, false, false},  {"e", 0, 0.04, 1, false, false}};
  optimize::mark_pareto_front(p);
  CHECK(p[0].on_front);
  CHECK(p[1].on_front);
  CHECK_FALSE(p[2].on_front);  // b is finer-or-equal and faster
  CHECK_FALSE(p[3].on_front);
  CHECK(p[4].on_front);
  const std::string svg = optimize::pareto_svg(p, 0.02);
  CHECK(svg.find("<svg") == 0);
  CHECK(svg.find("<path") != std::string::npos);
  // Every point named in the picture, not only in a tooltip: five well-spaced points have room.
  for (const char* name : {">a</text>", ">b</text>", ">c</text>", ">d</text>", ">e</text>"})
    CHECK_MESSAGE(svg.find(name) != std::string::npos, name);
  CHECK(svg.find("chosen:") == std::string::npos);
  CHECK(optimize::pareto_csv(p).find("\"b\",0,0.02,5,estimate,1") != std::string::npos);
  p[1].verified = true;
  CHECK(optimize::pareto_svg(p, 0.02, "b").find("<title>chosen: b</title>") != std::string::npos);
}

TEST_CASE("scene_to_toml reads back to the same scene") {
  const auto& dev = catalog::Catalog::builtin();
  optimize::DesignRequest q = plate_request(0.05);
  q.rig = optimize::Rig::dual;
  q.coverage_target = "top,sides";
  const PlacedPart placed(plate(), q, 1);
  const optimize::PartInfo& part = placed.part;
  optimize::Pair pair{&dev.camera("ids-ui-3160cp-m-gl"), &dev.lens("kowa-lm16jc10m")};
  const optimize::Sizing sz = optimize::size_pair(pair, nullptr, nullptr, part, q);
  REQUIRE(sz.design);
  sim::Scene a = optimize::make_scene(*sz.design, pair, part, q, "plate.obj");
  a.requirements.pz_mm = 0.05;
  const sim::Scene b = sim::parse_scene(sim::scene_to_toml(a), "roundtrip.toml", dev);
  CHECK(b.part_mesh == fs::path("plate.obj"));
  CHECK(b.part.rotate_deg == a.part.rotate_deg);
  CHECK(b.part.translate_mm == a.part.translate_mm);
  REQUIRE(b.cameras.size() == 2);
  for (int k = 0; k < 2; ++k) {
    CHECK(b.cameras[k].camera_id == "ids-ui-3160cp-m-gl");
    CHECK(b.cameras[k].standoff_mm == a.cameras[k].standoff_mm);  // shortest round-trip text: exact
    CHECK(b.cameras[k].tilt_deg == a.cameras[k].tilt_deg);
    CHECK(b.cameras[k].side == a.cameras[k].side);
    CHECK(b.cameras[k].roi_rows == a.cameras[k].roi_rows);
    CHECK(b.cameras[k].target_mm == a.cameras[k].target_mm);
  }
  CHECK(b.laser.origin_mm == a.laser.origin_mm);
  CHECK(b.laser.fan_deg == a.laser.fan_deg);
  REQUIRE(b.motion.passes.size() == 1);
  CHECK(b.motion.passes[0].speed == a.motion.passes[0].speed);
  CHECK(b.motion.frame_rate_hz == a.motion.frame_rate_hz);
  CHECK(*b.motion.passes[0].start == *a.motion.passes[0].start);
  CHECK(b.coverage.target == "groups");
  CHECK(b.coverage.groups == std::vector<std::string>{"top", "sides"});
  CHECK(b.housing.size_mm == a.housing.size_mm);
  CHECK(b.requirements.pz_mm == 0.05);
}

TEST_CASE("size_pair follows the calculator: eq. 13 standoff (or the lens MOD), tilt asin(PS_V / pz)") {
  const auto& dev = catalog::Catalog::builtin();
  const optimize::DesignRequest q = plate_request(0.05);
  const PlacedPart placed(plate(), q, 1);
  CHECK(placed.placement.rotate_deg.z() == 90);  // plate 100 x 80: the 80 mm side goes along the laser line
  const optimize::PartInfo& part = placed.part;
  CHECK(part.width_x_mm == doctest::Approx(80));
  CHECK(part.target_z_min_mm == doctest::Approx(10));  // "up": the top face only
  optimize::Pair pair{&dev.camera("ids-ui-3160cp-m-gl"), &dev.lens("kowa-lm16jc10m")};
  const optimize::Sizing sz = optimize::size_pair(pair, nullptr, nullptr, part, q);
  REQUIRE(sz.design);
  calc::DesignKnowns k;
  k.hres = 1920;
  k.vres = 1200;
  k.pixel_um = 4.8;
  k.f_mm = 16;
  k.fov_x_mm = 80 * q.fov_margin;
  k.pz_mm = 0.05;
  const calc::DesignResult eq13 = calc::solve(k);
  // Focused thin lens (DESIGN.md "Optics"): eq. 13 gives d = f (1 + fov / s) = 16 (1 + 84 / 9.216)
  // = 161.83 mm, beyond the Kowa LM16JC10M's MOD of 150 mm.
  CHECK(eq13.d_mm == doctest::Approx(16 * (1 + 84 / 9.216)).epsilon(1e-12).scale(0));
  const double d = std::max(eq13.d_mm, 150.0);
  CHECK(sz.design->standoff_mm == doctest::Approx(d).epsilon(1e-9).scale(0));
  const double ps_v = 4.8e-3 * (d - 16) / 16;  // pitch (d - f) / f
  CHECK(std::sin(sz.design->tilt_deg * M_PI / 180) == doctest::Approx(ps_v / (0.97 * 0.05)).epsilon(1e-9).scale(0));
}

// The aperture lts-design picks (DESIGN.md "Optics"): target heights -5..5 mm about the working
// point at standoff 300 and tilt 30 lie at camera depths 300 -+ 5 cos 30 = 295.670 .. 304.330 mm;
// the smallest N whose depth of field (c = 4.8 um) holds both is the one whose near limit is the
// nearer depth (the far one is then farther: blur grows faster in front than behind).
TEST_CASE("choose_aperture: the smallest F-number whose depth of field holds the target's heights") {
  const auto& dev = catalog::Catalog::builtin();
  const optimize::Pair pair{&dev.camera("ids-ui-3160cp-m-gl"), &dev.lens("kowa-lm16jc10m")};  // f 16, F1.8-16
  optimize::Design d;
  d.standoff_mm = 300;
  d.tilt_deg = 30;
  d.roi_rows = 1200;  // the whole sensor: 0.55 * 1200 * 0.0852 / 0.5 = 112 mm of heights, not binding
  optimize::PartInfo part;
  part.target_z_min_mm = -5;
  part.target_z_max_mm = 5;
  const double z_near = 300 - 5 * std::cos(30 * M_PI / 180), z_far = 300 + 5 * std::cos(30 * M_PI / 180);
  const optimize::Aperture a = optimize::choose_aperture(d, pair, part);
  // Independent: N from near = d f^2 / (f^2 + N c (d - f)) = z_near, N = f^2 (d - z) / (c z (d - f)).
  const double n_expected = 256 * (300 - z_near) / (4.8e-3 * z_near * 284);  // 2.745
  CHECK(a.f_number == doctest::Approx(n_expected).epsilon(1e-12).scale(0));
  CHECK(a.covers);
  CHECK(a.dof_near_mm == doctest::Approx(z_near).epsilon(1e-12).scale(0));
  CHECK(a.dof_far_mm >= z_far);
  // A flat target at the working point needs no depth: the lens' widest aperture, F1.8.
  part.target_z_min_mm = part.target_z_max_mm = 0;
  CHECK(optimize::choose_aperture(d, pair, part).f_number == 1.8);
  // Heights of -+60 mm need N ~ 33 > F16: the lens' smallest aperture, and it does not cover.
  part.target_z_min_mm = -60;
  part.target_z_max_mm = 60;
  const optimize::Aperture deep = optimize::choose_aperture(d, pair, part);
  CHECK(deep.f_number == 16);
  CHECK_FALSE(deep.covers);
  // Only the ROI's heights count: 100 rows see 0.55 * 100 * 0.0852 / 0.5 = 9.37 mm each way.
  d.roi_rows = 100;
  const double h = 0.55 * 100 * 4.8e-3 * 284 / 16 / 0.5, z = 300 - h * std::cos(30 * M_PI / 180);
  CHECK(optimize::choose_aperture(d, pair, part).f_number ==
        doctest::Approx(256 * (300 - z) / (4.8e-3 * z * 284)).epsilon(1e-12).scale(0));
}

TEST_CASE("plate: the optimizer meets every constraint in the verified simulation, near the calculator") {
  // px pins the lateral resolution to the calculator's design (ps_x at the eq. 13 / MOD standoff);
  // with py = ps_x the optimizer should land on that standoff (a larger one breaks px, a smaller
  // one only slows the scan) and at or above the calculator's tilt.
  optimize::DesignRequest q = plate_request(0.05);
  // Focused thin lens: eq. 13 gives d = f (1 + fov / s) = 16 (1 + 84 / 9.216) = 161.83 mm for 84 mm,
  // beyond the MOD (150 mm); ps_x = pitch (d - f) / f.
  const double d_calc = 16 * (1 + 84 / 9.216);
  const double ps_x_calc = 4.8e-3 * (d_calc - 16) / 16;
  q.px_mm = ps_x_calc * 1.02;
  const optimize::DesignReport r = optimize::run_design(plate(), catalog::Catalog::builtin(), q);
  REQUIRE(r.ranked.size() == 1);
  const optimize::Candidate& c = r.ranked[0];
  REQUIRE(c.verified);
  CHECK(c.feasible);
  CHECK(c.verified->ps_z_mm <= 0.05);
  CHECK(c.verified->coverage >= 0.99);
  CHECK(sim::within_max(c.verified->ps_x_mm, *q.px_mm));  // the feasibility test's own comparison: at px
  CHECK(c.verified->clearance_mm >= q.housing.clearance_mm);
  CHECK(c.design.frame_rate_hz <= c.pair.camera->max_frame_rate_hz(c.design.roi_rows));
  CHECK(c.design.standoff_mm == doctest::Approx(d_calc).epsilon(0.03).scale(0));
  const double beta_calc = std::asin(ps_x_calc / 0.05) * 180 / M_PI;  // PS_V = ps_x (square pixels)
  CHECK(c.design.tilt_deg >= beta_calc - 1.0);
  CHECK(c.verified->cycle_time_s <= c.estimate.cycle_time_s * 1.001);
  CHECK(c.verified->cycle_time_s > 0);
}

TEST_CASE("tighter pz never gives a faster cycle, the same seed gives the same ranking") {
  optimize::DesignRequest q = plate_request(0.08);
  q.lens_ids = {"kowa-lm16jc10m", "computar-m3514-mp"};
  q.top = 2;
  const auto& dev = catalog::Catalog::builtin();
  const optimize::DesignReport loose = optimize::run_design(plate(), dev, q);
  const optimize::DesignReport again = optimize::run_design(plate(), dev, q);
  q.pz_mm = 0.05;
  const optimize::DesignReport tight = optimize::run_design(plate(), dev, q);
  REQUIRE_FALSE(loose.ranked.empty());
  REQUIRE_FALSE(tight.ranked.empty());
  CHECK(tight.ranked[0].verified->cycle_time_s >= loose.ranked[0].verified->cycle_time_s * (1 - 1e-9));
  REQUIRE(again.ranked.size() == loose.ranked.size());
  for (std::size_t i = 0; i < loose.ranked.size(); ++i) {
    CHECK(again.ranked[i].design.lens_id == loose.ranked[i].design.lens_id);
    CHECK(again.ranked[i].design.standoff_mm == loose.ranked[i].design.standoff_mm);
    CHECK(again.ranked[i].design.tilt_deg == loose.ranked[i].design.tilt_deg);
    CHECK(again.ranked[i].design.roi_rows == loose.ranked[i].design.roi_rows);
    CHECK(again.ranked[i].verified->cycle_time_s == loose.ranked[i].verified->cycle_time_s);
  }
}

TEST_CASE("blade: a dual rig covers more of the target than the single rig at the same settings") {
  const auto& dev = catalog::Catalog::builtin();
  optimize::DesignRequest q;
  q.pz_mm = 0.08;
  q.py_mm = 0.25;  // coarse profile spacing keeps the full-fidelity runs short
  const PlacedPart placed(blade(), q, 0);
  optimize::Pair pair{&dev.camera("flir-bfs-u3-120s4m"), &dev.lens("fujinon-hf35ha-1b")};
  const optimize::Sizing sz = optimize::size_pair(pair, nullptr, nullptr, placed.part, q);
  REQUIRE(sz.design);
  const optimize::Evaluator ev{&placed.simulator, &placed.part, &q};
  optimize::Design single = *sz.design, dual = *sz.design;
  single.cameras = 1;
  dual.cameras = 2;
  const optimize::Performance p1 = ev.evaluate(single, pair, q.verify);
  const optimize::Performance p2 = ev.evaluate(dual, pair, q.verify);
  MESSAGE("blade coverage: single " << p1.coverage << ", dual " << p2.coverage);
  CHECK(p2.coverage > p1.coverage + 0.005);
  CHECK(p2.points > p1.points);
}

TEST_CASE("lts-design: exit 3 with the binding constraint and nearest miss for an infeasible pz") {
  std::string err;
  CHECK(run_cli("--part examples/plate.obj --pz 0.0005", err) == 3);
  // Hand check of the nearest miss is in size_pair: PS_V / sin(75 deg) at the pair's standoff.
  CHECK(err.find("no pair reaches pz 0.0005 mm; best is ") != std::string::npos);
  CHECK(err.find(" mm with ") != std::string::npos);
  CHECK(err.find(" + ") != std::string::npos);
  CHECK(std::count(err.begin(), err.end(), '\n') == 1);
}

TEST_CASE("lts-design: a note names the noise when no ranked design measures to pz in noise") {
  // The plate's pair at pz 0.05 (ps_z 0.0485 mm): at its own aperture the speckle sigma_z is
  // 0.0042 mm and nothing is noted; at F22 with the 660 nm widest-fan laser it is 0.0527 mm, above
  // pz (Dorsch et al. 1994, lambda / (2 pi sin u sin beta), sin u = (f / N) / 2d), and the note says
  // so; left to choose its laser, lts-design takes a blue one within pz and notes nothing.
  const fs::path exe = fs::path(LTS_BINARY_DIR) / "bin/lts-design";
  const fs::path out = fs::temp_directory_path() / ("lts_design_note." + std::to_string(::getpid()) + ".txt");
  auto run = [&](const std::string& extra) {
    const std::string cmd = exe.string() + " --part " + (fs::path(LTS_SOURCE_DIR) / "examples/plate.obj").string() +
                            " --pz 0.05 --cameras ids-ui-3160cp-m-gl --lenses kowa-lm16jc10m --top 1 -q " + extra +
                            " > " + out.string() + " 2>&1";
    REQUIRE(std::system(cmd.c_str()) == 0);
    std::ifstream in(out);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  CHECK(run("").find("note:") == std::string::npos);
  CHECK(run("--f-number 22").find("note:") == std::string::npos);
  const std::string f22 = run("--f-number 22 --laser prophotonix-3dpro-660-130-60");
  CAPTURE(f22);
  CHECK(f22.find("note: no ranked design measures to pz 0.05 mm in noise; #1's speckle sigma_z is 0.0527 mm (1.1 x pz)") !=
        std::string::npos);
  fs::remove(out);
}

TEST_CASE("lts-design: the note names speckle as the next limit when the best line width would leave it above pz") {
  // The blade's Ranger3-60 with the LM75HC at 1000 mm, 13.79 deg, N 7.5 and the 405 nm StingRay:
  // its 1.60 px line (the 0.92 px diffraction blur at the working F-number 7.5 x 1000 / 925 = 8.11
  // included) binds (peak sigma_z 0.0550 mm), a wider line would leave 0.0059 mm, but the
  // speckle, lambda / (2 pi sin u sin beta) with sin u = (f / N) / (2 d) = 0.005, is
  // 405e-6 / (2 pi 0.005 sin 13.79 deg) = 0.0541 mm at the table's rounded N and tilt (0.0539 mm
  // at the design's own): still above pz 0.02, so the note says speckle would then bind.
  const fs::path exe = fs::path(LTS_BINARY_DIR) / "bin/lts-design";
  const fs::path out = fs::temp_directory_path() / ("lts_design_next." + std::to_string(::getpid()) + ".txt");
  const std::string cmd = exe.string() + " --part " + (fs::path(LTS_SOURCE_DIR) / "examples/blade.obj").string() +
                          " --pz 0.02 --cameras sick-ranger3-60 --lenses kowa-lm75hc --top 1 -q > " + out.string() +
                          " 2>&1";
  REQUIRE(std::system(cmd.c_str()) == 0);
  std::ifstream in(out);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  CAPTURE(text);
  CHECK(text.find("#1's peak sigma_z is 0.0550 mm") != std::string::npos);
  CHECK(text.find("; speckle (0.0539 mm) would then bind") != std::string::npos);
  fs::remove(out);
}

TEST_CASE("lts-design: exit 2 for bad input") {
  std::string err;
  CHECK(run_cli("--part examples/plate.obj --pz -1", err) == 2);
  CHECK(err.find("--pz") != std::string::npos);
  CHECK(run_cli("--part examples/no_such_part.obj --pz 0.05", err) == 2);
  CHECK(err.find("no_such_part.obj") != std::string::npos);
  CHECK(run_cli("--part examples/plate.obj --pz 0.05 --cameras no-such-camera", err) == 2);
  CHECK(err.find("no-such-camera") != std::string::npos);
  CHECK(run_cli("--part examples/plate.obj", err) == 2);  // --pz is required
  CHECK(run_cli("--part examples/plate.obj --pz 0.05 --rig triple", err) == 2);
}

TEST_CASE("blade: a whole-sensor scan's rows_needed is the ROI that keeps its coverage, fewer rows lose it") {
  // The search sets the ROI from Performance::rows_needed (design.hpp): the smallest centred ROI
  // holding every target point a whole-sensor scan saw. At that ROI the same scan sees the same
  // target points (coverage equal to the whole sensor's; within 1e-4, since this camera's rolling
  // shutter times each row from the ROI's first, so the skew differs between the two ROIs by up to
  // speed x row_time x first row); 20% fewer rows cut the line's ends off.
  // Full fidelity: the cheap one's coverage radius saturates the blade's coverage at 1.
  const auto& dev = catalog::Catalog::builtin();
  optimize::DesignRequest q;
  q.pz_mm = 0.02;
  q.py_mm = 0.1;  // the main job's setting (lts-design's default py = 5 pz)
  const PlacedPart placed(blade(), q, 0);
  optimize::Pair pair{&dev.camera("basler-daa3840-45uc"), &dev.lens("computar-m5018-mp2")};
  const optimize::Sizing sz = optimize::size_pair(pair, nullptr, nullptr, placed.part, q);
  REQUIRE(sz.design);
  const optimize::Evaluator ev{&placed.simulator, &placed.part, &q};
  optimize::Design whole = *sz.design;
  whole.side = optimize::choose_side(whole, pair, ev).first;
  whole.roi_first = 0;
  whole.roi_rows = pair.camera->vres;
  const optimize::Performance pw = ev.evaluate(whole, pair, q.verify);
  REQUIRE(pw.rows_needed > 0);
  CHECK(pw.rows_needed < pair.camera->vres);
  auto at_rows = [&](int rows) {
    optimize::Design d = whole;
    d.roi_rows = rows;
    d.roi_first = (pair.camera->vres - rows) / 2;
    return ev.evaluate(d, pair, q.verify);
  };
  const optimize::Performance pn = at_rows(pw.rows_needed);
  MESSAGE("rows_needed " << pw.rows_needed << ": coverage " << pn.coverage << " (whole sensor " << pw.coverage << ")");
  CHECK(pn.coverage == doctest::Approx(pw.coverage).epsilon(1e-4).scale(0));
  CHECK(pn.rows_needed == pw.rows_needed);  // the same target points, so the same span
  const optimize::Performance pf = at_rows(static_cast<int>(0.8 * pw.rows_needed));
  CHECK(pf.coverage < pw.coverage - 0.01);
}

TEST_CASE("plate: each design's speckle and peak sigma_z by the closed forms, --sigma-z drops what it exceeds") {
  optimize::DesignRequest q = plate_request(0.05);
  q.snr = 20;
  q.peak = calc::PeakDetector::gaussian_fit;
  const auto& dev = catalog::Catalog::builtin();
  const optimize::DesignReport r = optimize::run_design(plate(), dev, q);
  REQUIRE(r.ranked.size() == 1);
  const optimize::Candidate& c = r.ranked[0];
  const catalog::Laser& laser = dev.laser(c.design.laser_id);
  const catalog::Lens& lens = *c.pair.lens;
  // By hand (DESIGN.md "Stripe noise from physics"): sin u = (f / N) / 2d, speckle
  // lambda / (2 pi sin u sin beta) with N the design's aperture (choose_aperture); ps_v = (d - f)
  // pixel / f (the lens focused at d), the line seen w cos beta / ps_v wide (1.35 px here) and
  // with the lens' diffraction blur 1.68 lambda N_w / pixel in quadrature (N_w = N (1 + m) =
  // N d / (d - f), the working F-number of the lens focused at d), the
  // Gaussian fit's sigma_v at that width and SNR calc::peak_sigma_v_px (its model is validated in
  // tests/calc and tests/sim; here the design's wiring), peak sigma_z = sigma_v ps_v / sin beta.
  const double d = c.design.standoff_mm, beta = c.design.tilt_deg * M_PI / 180, f = lens.f_mm;
  const double n = optimize::choose_aperture(c.design, c.pair, r.part).f_number;
  const double sin_u = (f / n) / (2 * d);
  const double speckle = laser.wavelength_nm * 1e-6 / (2 * M_PI * sin_u * std::sin(beta));
  const double ps_v = (d - f) * c.pair.camera->pixel_um * 1e-3 / f;
  const double w = calc::line_width_at_mm(laser.line_width_mm, laser.line_width_vs_distance, c.design.laser_height_mm);
  const double n_w = n * d / (d - f);
  const double blur_px = 1.68 * laser.wavelength_nm * 1e-3 * n_w / c.pair.camera->pixel_um;
  const double w_px = std::max(calc::kMinLineWidthPx, std::hypot(w * std::cos(beta) / ps_v, blur_px));
  REQUIRE(c.stripe.blur_width_px);
  CHECK(*c.stripe.blur_width_px == doctest::Approx(blur_px).epsilon(1e-12).scale(0));
  CHECK(*c.stripe.line_width_px == doctest::Approx(w_px).epsilon(1e-12).scale(0));
  const double peak = calc::peak_sigma_v_px(calc::PeakDetector::gaussian_fit, w_px, 20) * ps_v / std::sin(beta);
  REQUIRE(c.stripe.speckle_sigma_z_mm);
  REQUIRE(c.stripe.peak_sigma_z_mm);
  CHECK(*c.stripe.speckle_sigma_z_mm == doctest::Approx(speckle).epsilon(1e-9).scale(0));
  CHECK(*c.stripe.peak_sigma_z_mm == doctest::Approx(peak).epsilon(1e-9).scale(0));
  CHECK(c.stripe.pixel_ps_z_mm == c.verified->ps_z_mm);
  CHECK(c.stripe.binding == calc::binding_limit(c.verified->ps_z_mm, peak, speckle));
  // A --sigma-z just below the design's binding sigma drops it (counted), one just above keeps it
  // and leaves the ranking as without --sigma-z.
  const double binding = std::max(speckle, peak);
  q.sigma_z_mm = binding * 0.999;
  const optimize::DesignReport tight = optimize::run_design(plate(), dev, q);
  CHECK(tight.ranked.empty());
  CHECK(tight.dropped.count("verified: sigma_z") == 1);
  q.sigma_z_mm = binding * 1.001;
  const optimize::DesignReport loose = optimize::run_design(plate(), dev, q);
  REQUIRE(loose.ranked.size() == 1);
  CHECK(loose.ranked[0].design.standoff_mm == c.design.standoff_mm);
  CHECK(loose.ranked[0].design.tilt_deg == c.design.tilt_deg);
  CHECK(loose.dropped.count("verified: sigma_z") == 0);
}

// Scheimpflug in lts-design (DESIGN.md "Optics"): no catalogue lens has scheimpflug_adapter yet, so
// a test entry, a copy of the Kowa LM16JC10M with the flag. The example above (standoff 300, tilt
// 30, heights -5..5 mm) needs F2.745 untilted; with the sensor tilted only the line's width counts:
// w = 0.2 mm lies 0.1 / sin 30 = 0.2 mm either side along the axis, N >= 256 * 0.2 / (4.8e-3 *
// 299.8 * 284) = 0.125, so the lens' widest F1.8; a 10 mm wide line would need
// 256 * 10 / (4.8e-3 * 290 * 284) = 6.476. The tilt is atan(m / tan 30), m = 16 / 284.
TEST_CASE("Scheimpflug: a lens with a tilt adapter takes its widest aperture, the scene carries the tilt") {
  const auto& dev = catalog::Catalog::builtin();
  catalog::Lens tilt_lens = dev.lens("kowa-lm16jc10m");
  tilt_lens.scheimpflug_adapter = true;
  const optimize::Pair pair{&dev.camera("ids-ui-3160cp-m-gl"), &tilt_lens};
  optimize::Design d;
  d.standoff_mm = 300;
  d.tilt_deg = 30;
  d.roi_rows = 1200;
  d.line_width_mm = 0.2;
  d.laser_fan_deg = 30;
  d.laser_height_mm = 300;
  d.speed_mm_s = 100;
  d.frame_rate_hz = 1000;
  optimize::PartInfo part;
  part.table_bounds = Eigen::AlignedBox3d(Eigen::Vector3d(-10, -10, 0), Eigen::Vector3d(10, 10, 10));
  part.target_z_min_mm = -5;
  part.target_z_max_mm = 5;
  const double n_plain = 256 * (300 - (300 - 5 * std::cos(30 * M_PI / 180))) /
                         (4.8e-3 * (300 - 5 * std::cos(30 * M_PI / 180)) * 284);
  CHECK(optimize::choose_aperture(d, pair, part).f_number == doctest::Approx(n_plain).epsilon(1e-12).scale(0));
  CHECK(optimize::scheimpflug_deg(d, pair) == 0.0);
  d.scheimpflug = true;
  CHECK(optimize::choose_aperture(d, pair, part).f_number == 1.8);
  d.line_width_mm = 10;
  CHECK(optimize::choose_aperture(d, pair, part).f_number ==
        doctest::Approx(256.0 * 10 / (4.8e-3 * 290 * 284)).epsilon(1e-12).scale(0));
  d.line_width_mm = 0.2;
  const double tilt = std::atan(16.0 / 284 / std::tan(30 * M_PI / 180)) * 180 / M_PI;  // 5.57 deg
  CHECK(optimize::scheimpflug_deg(d, pair) == doctest::Approx(tilt).epsilon(1e-12).scale(0));
  // The scene: the camera's scheimpflug_deg, written and read back (a test lens is not in the
  // catalogue the reader resolves, so the round trip uses explicit f_mm).
  optimize::DesignRequest q = plate_request(0.05);
  sim::Scene s = optimize::make_scene(d, pair, part, q, "plate.obj");
  REQUIRE(s.cameras.size() == 1);
  CHECK(s.cameras[0].scheimpflug_deg == doctest::Approx(tilt).epsilon(1e-12).scale(0));
  CHECK(s.cameras[0].f_number == 1.8);
  s.cameras[0].lens_id.clear();
  s.cameras[0].lens.reset();
  const sim::Scene back = sim::parse_scene(sim::scene_to_toml(s), "roundtrip.toml", dev);
  CHECK(back.cameras[0].scheimpflug_deg == s.cameras[0].scheimpflug_deg);
  CHECK(sim::make_camera(back.cameras[0]).K.tilt.on);
}

// End to end on the plate with the test lens in a catalogue: the design tilts its sensor, the
// simulator verifies it with the tilted sensor; --no-scheimpflug (request.scheimpflug = false) does not.
TEST_CASE("Scheimpflug: lts-design's plate design with a tilt-adapter lens is verified on the tilted sensor") {
  catalog::Catalog dev = catalog::Catalog::builtin();
  dev.add_toml("lenses",
               "[[lens]]\nid = \"test-kowa-lm16-tilt\"\nvendor = \"Kowa\"\nmodel = \"LM16JC10M (test entry)\"\n"
               "f_mm = 16\nmount = \"C\"\nformat = \"2/3\"\nf_number_min = 1.8\nf_number_max = 16\nmod_mm = 150\n"
               "scheimpflug_adapter = true\nsource = \"test entry: the Kowa LM16JC10M with a tilt adapter\"\n"
               "unverified = true\n",
               "test_lenses.toml");
  optimize::DesignRequest q = plate_request(0.05);
  q.lens_ids = {"test-kowa-lm16-tilt"};
  const optimize::DesignReport r = optimize::run_design(plate(), dev, q);
  REQUIRE(r.ranked.size() == 1);
  const optimize::Candidate& c = r.ranked[0];
  CHECK(c.feasible);
  CHECK(c.design.scheimpflug);
  const double m = 16 / (c.design.standoff_mm - 16);
  const double tilt = std::atan(m / std::tan(c.design.tilt_deg * M_PI / 180)) * 180 / M_PI;
  CHECK(optimize::scheimpflug_deg(c.design, c.pair) == doctest::Approx(tilt).epsilon(1e-12).scale(0));
  const sim::Scene s = optimize::make_scene(c.design, c.pair, r.part, q, "plate.obj");
  CHECK(s.cameras[0].scheimpflug_deg == doctest::Approx(tilt).epsilon(1e-12).scale(0));
  CHECK(s.cameras[0].f_number == 1.8);
  REQUIRE(c.verified);
  CHECK(c.verified->coverage >= 0.99);
  q.scheimpflug = false;
  const optimize::DesignReport off = optimize::run_design(plate(), dev, q);
  REQUIRE(off.ranked.size() == 1);
  CHECK_FALSE(off.ranked[0].design.scheimpflug);
  CHECK(optimize::scheimpflug_deg(off.ranked[0].design, off.ranked[0].pair) == 0.0);
}

// The rolling shutter's skew per design (DESIGN.md "Rolling shutter"): speed * row_time * ROI rows,
// 0 for a global shutter.
TEST_CASE("rolling_skew_mm: speed x row_time x ROI rows for a rolling camera, 0 for a global one") {
  const auto& dev = catalog::Catalog::builtin();
  const catalog::Camera* rolling = nullptr;
  for (const auto& cam : dev.cameras())
    if (cam.shutter == catalog::Shutter::rolling && cam.row_time_us > 0) rolling = &cam;
  REQUIRE(rolling);
  optimize::Design d;
  d.speed_mm_s = 250;
  d.roi_rows = 40;
  const optimize::Pair rp{rolling, &dev.lens("kowa-lm16jc10m")};
  CHECK(optimize::rolling_skew_mm(d, rp) == doctest::Approx(250 * rolling->row_time_us * 1e-6 * 40).epsilon(1e-12).scale(0));
  const optimize::Pair gp{&dev.camera("ids-ui-3160cp-m-gl"), &dev.lens("kowa-lm16jc10m")};
  REQUIRE(gp.camera->shutter == catalog::Shutter::global);
  CHECK(optimize::rolling_skew_mm(d, gp) == 0.0);
}

// ---- The laser of each design (DESIGN.md "Choosing the laser") ----------------------------------

namespace {

// The stripe figures of the plate's pair with one catalogue laser, by hand (DESIGN.md "Stripe noise
// from physics"), at the geometry size_pair gives it: the laser hung where its fan covers 1.1 x
// the part's width at the lowest target surface, or at its focus distance, or 50 mm above the
// part's top, whichever is highest; its line width there; speckle lambda / (2 pi sin u sin beta)
// with sin u = (f / N) / 2d (Dorsch et al. 1994); the centre of gravity's sigma_v at the width seen,
// w cos beta / ps_v with ps_v = pixel (d - f) / f, and the light budget's snr S / sqrt(S + r^2),
// S = 0.5 full well (calc::peak_sigma_v_px: its model is validated in tests/calc and tests/sim);
// peak sigma_z = sigma_v ps_v / sin beta; the noise the larger of the two.
struct HandLaser {
  const catalog::Laser* laser = nullptr;
  double laser_height_mm = 0, speckle_mm = 0, peak_mm = 0, noise_mm = 0, cycle_s = 0;
};
HandLaser hand_laser(const catalog::Laser& l, const optimize::Pair& pair, const optimize::PartInfo& part,
                     const optimize::DesignRequest& q) {
  const optimize::Sizing s = optimize::size_pair(pair, &l, nullptr, part, q);
  REQUIRE(s.design);
  HandLaser h;
  h.laser = &l;
  const double wz = part.working_point_mm.z();
  h.laser_height_mm = std::max({0.55 * part.width_x_mm / std::tan(0.5 * l.fan_deg * M_PI / 180) + (wz - part.target_z_min_mm),
                                l.working_distance_mm, part.table_bounds.max().z() - wz + 50});
  CHECK(s.design->laser_height_mm == doctest::Approx(h.laser_height_mm).epsilon(1e-12).scale(0));
  const double d = s.design->standoff_mm, beta = s.design->tilt_deg * M_PI / 180, f = pair.lens->f_mm;
  const double n = *q.f_number;
  const double sin_u = (f / n) / (2 * d);
  h.speckle_mm = l.wavelength_nm * 1e-6 / (2 * M_PI * sin_u * std::sin(beta));
  const double w = calc::line_width_at_mm(l.line_width_mm, l.line_width_vs_distance, h.laser_height_mm);
  const double ps_v = pair.camera->pixel_um * 1e-3 * (d - f) / f;
  const double w_px = std::max(calc::kMinLineWidthPx, w * std::cos(beta) / ps_v);
  const double well = 0.5 * pair.camera->full_well_e.value_or(10000), read = pair.camera->read_noise_e.value_or(10);
  const double snr = well / std::sqrt(well + read * read);
  h.peak_mm = calc::peak_sigma_v_px(calc::PeakDetector::centre_of_gravity, w_px, snr) * ps_v / std::sin(beta);
  h.noise_mm = std::max(h.speckle_mm, h.peak_mm);
  h.cycle_s = s.estimate.cycle_time_s;  // the objective: the sizing's (the laser's light budget)
  return h;
}

}  // namespace

// The plate's pair at pz 0.05 and F22 (a deep depth of field asked for): with the 660 nm lasers the
// speckle sigma_z at the sized design exceeds pz (0.0518 mm; with the widest-fan laser, the default
// before lasers were chosen, 0.0527 mm at the refined design); a 405 or 450 nm laser leaves
// 405 / 660 or 450 / 660 of it, within pz. choose_laser must pick, of the lasers within pz, the
// fastest (the light budget at F22 makes the cycle time differ: 0.28 s with the 100 mW 450 nm
// laser, 1.34 s with the 40 mW 405 nm one), then the quietest, as the hand calculation orders them.
TEST_CASE("choose_laser: a shorter wavelength brings the plate's F22 design within pz, the pick as by hand") {
  const auto& dev = catalog::Catalog::builtin();
  optimize::DesignRequest q = plate_request(0.05);
  q.f_number = 22;
  const PlacedPart placed(plate(), q, 1);
  const optimize::Pair pair{&dev.camera("ids-ui-3160cp-m-gl"), &dev.lens("kowa-lm16jc10m")};
  const optimize::Devices devices = optimize::resolve_devices(dev, q);
  REQUIRE(devices.lasers.size() == dev.lasers().size());
  std::vector<HandLaser> hand;
  for (const auto& l : dev.lasers()) hand.push_back(hand_laser(l, pair, placed.part, q));
  for (const HandLaser& h : hand)
    MESSAGE(h.laser->id << ": speckle " << h.speckle_mm << " peak " << h.peak_mm << " cycle " << h.cycle_s);
  // The builder's order, written out: within pz the least cycle time, then the least noise; if no
  // laser is within pz, the least noise.
  const HandLaser* want = nullptr;
  for (const HandLaser& h : hand) {
    if (!sim::within_max(h.noise_mm, q.pz_mm)) continue;
    if (!want || h.cycle_s < want->cycle_s || (h.cycle_s == want->cycle_s && h.noise_mm < want->noise_mm)) want = &h;
  }
  REQUIRE(want);  // the scenario: some laser is within pz ...
  CHECK(want->laser->wavelength_nm < 500);  // ... a blue one
  const HandLaser& widest = *std::max_element(hand.begin(), hand.end(), [](const HandLaser& a, const HandLaser& b) {
    return a.laser->fan_deg < b.laser->fan_deg;
  });
  CHECK_FALSE(sim::within_max(widest.noise_mm, q.pz_mm));  // ... and the widest fan's is not
  CHECK(widest.speckle_mm == doctest::Approx(0.0518).epsilon(1e-3).scale(0));  // at the sized design

  const std::optional<optimize::Sized> got = optimize::choose_laser(pair, devices.lasers, {nullptr}, placed.part, q);
  REQUIRE(got);
  CHECK(got->laser->id == want->laser->id);
  CHECK(got->sizing.design->laser_id == want->laser->id);
  CHECK(got->sizing.design->laser_wavelength_nm == want->laser->wavelength_nm);
  CHECK(got->stripe.sigma_z_mm == doctest::Approx(want->noise_mm).epsilon(1e-9).scale(0));
  REQUIRE(got->stripe.speckle_sigma_z_mm);
  CHECK(*got->stripe.speckle_sigma_z_mm == doctest::Approx(want->speckle_mm).epsilon(1e-9).scale(0));

  // Within pz before faster: of the two Coherent lasers, the 660 nm one is faster (its 50 mW and
  // 30 deg fan against 40 mW over 45 deg) but above pz; the 405 nm one within it is chosen.
  const HandLaser& red = hand[0];
  const HandLaser& blue = hand[1];
  REQUIRE(red.laser->id == "coherent-stingray-660-50-30");
  REQUIRE(blue.laser->id == "coherent-stingray-405-40-45");
  REQUIRE(red.cycle_s < blue.cycle_s);
  REQUIRE_FALSE(sim::within_max(red.noise_mm, q.pz_mm));
  REQUIRE(sim::within_max(blue.noise_mm, q.pz_mm));
  const std::optional<optimize::Sized> pick2 =
      optimize::choose_laser(pair, {red.laser, blue.laser}, {nullptr}, placed.part, q);
  REQUIRE(pick2);
  CHECK(pick2->laser == blue.laser);

  // Every laser above pz (F40: speckle 40 / 22 of the above, 0.058 mm at 405 nm): the quietest,
  // whatever its speed.
  optimize::DesignRequest tight = q;
  tight.f_number = 40;
  std::vector<HandLaser> hand_tight;
  for (const auto& l : dev.lasers()) hand_tight.push_back(hand_laser(l, pair, placed.part, tight));
  const HandLaser* quietest = nullptr;
  for (const HandLaser& h : hand_tight) {
    CHECK_FALSE(sim::within_max(h.noise_mm, tight.pz_mm));
    if (!quietest || h.noise_mm < quietest->noise_mm) quietest = &h;
  }
  const std::optional<optimize::Sized> got_tight =
      optimize::choose_laser(pair, devices.lasers, {nullptr}, placed.part, tight);
  REQUIRE(got_tight);
  CHECK(got_tight->laser->id == quietest->laser->id);
  CHECK(got_tight->stripe.sigma_z_mm == doctest::Approx(quietest->noise_mm).epsilon(1e-9).scale(0));
}

// End to end: lts-design's plate design at F22 gets a laser within pz, its stripe figures and scene
// are that laser's; --laser forces the widest-fan 660 nm laser back, whose noise is above pz.
TEST_CASE("run_design: each design's own laser in its stripe, scene and price, and --laser forces one") {
  const auto& dev = catalog::Catalog::builtin();
  optimize::DesignRequest q = plate_request(0.05);
  q.f_number = 22;
  const optimize::DesignReport r = optimize::run_design(plate(), dev, q);
  REQUIRE(r.ranked.size() == 1);
  const optimize::Candidate& c = r.ranked[0];
  REQUIRE_FALSE(c.design.laser_id.empty());
  const catalog::Laser& laser = dev.laser(c.design.laser_id);
  CHECK(laser.wavelength_nm < 500);
  CHECK(c.design.laser_wavelength_nm == laser.wavelength_nm);
  CHECK(c.design.laser_fan_deg == laser.fan_deg);
  CHECK_FALSE(optimize::noise_above_pz(c, q));
  const calc::WorkingPointNoise own = optimize::stripe_figures(c.pair, c.design, &laser, c.verified->ps_z_mm, q, r.part);
  CHECK(c.stripe.sigma_z_mm == own.sigma_z_mm);
  const sim::Scene scene = optimize::make_scene(c.design, c.pair, r.part, q, "plate.obj");
  CHECK(scene.laser.catalog_id == laser.id);
  CHECK(scene.laser.wavelength_nm == laser.wavelength_nm);

  q.laser_id = "prophotonix-3dpro-660-130-60";
  const optimize::Devices forced = optimize::resolve_devices(dev, q);
  REQUIRE(forced.lasers.size() == 1);
  CHECK(forced.lasers[0]->id == q.laser_id);
  const optimize::DesignReport rf = optimize::run_design(plate(), dev, q);
  REQUIRE(rf.ranked.size() == 1);
  CHECK(rf.ranked[0].design.laser_id == q.laser_id);
  CHECK(optimize::noise_above_pz(rf.ranked[0], q));
  REQUIRE(rf.ranked[0].stripe.speckle_sigma_z_mm);
  CHECK(*rf.ranked[0].stripe.speckle_sigma_z_mm == doctest::Approx(0.0527).epsilon(2e-3).scale(0));
}

// A colour camera sees each candidate laser through that laser's Bayer channel (calc::line_pitch:
// red or blue 2 x 2 pixels, green 1 x 2); the price counts the design's own laser.
TEST_CASE("choose_laser: a colour camera's line pitch and the price follow the laser") {
  const auto& dev = catalog::Catalog::builtin();
  catalog::Laser green = dev.laser("coherent-stingray-660-50-30");
  green.id = "test-green-520";
  green.wavelength_nm = 520;
  green.price_eur = 900;
  const catalog::Laser& red = dev.laser("coherent-stingray-660-50-30");
  const catalog::Laser& blue = dev.laser("coherent-stingray-405-40-45");
  catalog::Camera cam = dev.camera("basler-daa3840-45uc");
  REQUIRE(cam.colour != catalog::Colour::mono);
  cam.price_eur = 500;
  catalog::Lens lens = dev.lens("computar-m5018-mp2");
  lens.price_eur = 300;
  const optimize::Pair pair{&cam, &lens};
  struct Want { const catalog::Laser* laser; int u, v; };
  for (const Want& w : {Want{&red, 2, 2}, Want{&blue, 2, 2}, Want{&green, 1, 2}}) {
    const optimize::Pair p = optimize::with_laser(pair, w.laser);
    CHECK(p.line_pitch_u_px == w.u);
    CHECK(p.line_pitch_v_px == w.v);
  }
  const optimize::Pair mono = optimize::with_laser({&dev.camera("ids-ui-3160cp-m-gl"), &lens}, &blue);
  CHECK(mono.line_pitch_u_px == 1);
  CHECK(mono.line_pitch_v_px == 1);

  optimize::DesignRequest q;
  q.pz_mm = 0.1;
  const PlacedPart placed(plate(), q, 1);
  for (const catalog::Laser* l : std::vector<const catalog::Laser*>{&red, &green}) {
    const std::optional<optimize::Sized> s = optimize::choose_laser(pair, {l}, {nullptr}, placed.part, q);
    REQUIRE(s);
    CHECK(s->laser == l);
    CHECK(s->pair.line_pitch_u_px == (l == &green ? 1 : 2));
    CHECK(s->pair.line_pitch_v_px == 2);
    // ps_x: the pixel footprint at the standoff times the channel's column pitch (paper eq. 16)
    const double d = s->sizing.design->standoff_mm, f = lens.f_mm;
    const double ps_x = cam.sensor_w_mm() / cam.hres * (d - f) / f * (l == &green ? 1 : 2);
    CHECK(s->sizing.estimate.ps_x_mm == doctest::Approx(ps_x).epsilon(1e-12).scale(0));
    REQUIRE(s->price);
    CHECK(*s->price == doctest::Approx(500 + 300 + l->price_eur.value_or(0)).epsilon(1e-12).scale(0));
  }
  const std::optional<double> two = optimize::price_of(pair, 2, &green, nullptr);
  REQUIRE(two);
  CHECK(*two == doctest::Approx(2 * (500 + 300) + 900).epsilon(1e-12).scale(0));
}

// The main job's request (pz 0.02 mm, py 0.1 mm) for the one pair the laser tests below use:
// the Photonfocus 3D03 with the LM16HC, the best design only.
namespace {
optimize::DesignRequest photonfocus_3d03_request() {
  optimize::DesignRequest q;
  q.pz_mm = 0.02;
  q.py_mm = 0.1;
  q.camera_ids = {"photonfocus-mv1-d2048x1088-3d03-g2"};
  q.lens_ids = {"kowa-lm16hc"};
  q.top = 1;
  return q;
}
}  // namespace

// The laser chosen again after NLopt (DESIGN.md "Choosing the laser"): the blade's Photonfocus 3D03
// with the LM16HC is sized at 250 mm and F6.1, where the 405 nm StingRay's 0.1 mm line is the
// quietest; refined to 325 mm and F3.5, the speckle falls with N and a narrow line's peak sigma_z
// grows with the footprint, so there the 3D PRO's 0.25 mm 660 nm line is the quietest (0.087 mm
// against 0.139 mm). Every laser is above pz, so the design must end with the laser of the least
// noise at its final geometry, by hand for each catalogue laser.
TEST_CASE("run_design: the laser is chosen again at the refined design, by hand at its geometry") {
  const auto& dev = catalog::Catalog::builtin();
  const optimize::DesignRequest q = photonfocus_3d03_request();
  const optimize::DesignReport r = optimize::run_design(blade(), dev, q);
  REQUIRE(r.ranked.size() == 1);
  const optimize::Candidate& c = r.ranked[0];
  // At the sized design the closed form chose another laser than the one the design ends with.
  const optimize::Devices devices = optimize::resolve_devices(dev, q);
  const optimize::Pair pair{&dev.camera(q.camera_ids[0]), &dev.lens(q.lens_ids[0])};
  const std::optional<optimize::Sized> sized = optimize::choose_laser(pair, devices.lasers, devices.axes, r.part, q);
  REQUIRE(sized);
  CHECK(sized->laser->id != c.design.laser_id);
  // By hand at the final geometry (hand_laser's formulas; the aperture the design's, choose_aperture).
  const double d = c.design.standoff_mm, beta = c.design.tilt_deg * M_PI / 180, f = pair.lens->f_mm;
  const double n = optimize::choose_aperture(c.design, c.pair, r.part).f_number;
  const double ps_v = pair.camera->pixel_um * 1e-3 * (d - f) / f;
  const double well = 0.5 * pair.camera->full_well_e.value_or(10000), read = pair.camera->read_noise_e.value_or(10);
  const double snr = well / std::sqrt(well + read * read);
  const double wz = r.part.working_point_mm.z();
  const catalog::Laser* quietest = nullptr;
  double least = 0;
  for (const auto& l : dev.lasers()) {
    const double h = std::max({0.55 * r.part.width_x_mm / std::tan(0.5 * l.fan_deg * M_PI / 180) + (wz - r.part.target_z_min_mm),
                               l.working_distance_mm, r.part.table_bounds.max().z() - wz + 50});
    const double speckle = l.wavelength_nm * 1e-6 / (2 * M_PI * (f / n) / (2 * d) * std::sin(beta));
    // the line seen: its geometric width with the lens' diffraction in quadrature (1/e^2 width
    // 4 x 0.42 lambda N, Zhang, Zerubia & Olivo-Marin 2007), floored; the peak detector under the
    // light budget's shot and read noise (shot fraction A / (A + r^2))
    const double geometric = calc::line_width_at_mm(l.line_width_mm, l.line_width_vs_distance, h) * std::cos(beta) / ps_v;
    const double diffraction = 4 * 0.42 * l.wavelength_nm * 1e-3 * n / pair.camera->pixel_um;
    const double w_px = std::max(calc::kMinLineWidthPx, std::hypot(geometric, diffraction));
    const double peak = calc::peak_sigma_v_px(calc::PeakDetector::centre_of_gravity, w_px,
                                              calc::PeakNoise{snr, well / (well + read * read)}) *
                        ps_v / std::sin(beta);
    const double noise = std::max(speckle, peak);
    CHECK_FALSE(sim::within_max(noise, q.pz_mm));
    MESSAGE(l.id << ": speckle " << speckle << " peak " << peak);
    if (!quietest || noise < least) quietest = &l, least = noise;
    if (l.id == c.design.laser_id) {
      CHECK(c.design.laser_height_mm == doctest::Approx(h).epsilon(1e-12).scale(0));
      CHECK(c.stripe.sigma_z_mm == doctest::Approx(noise).epsilon(1e-9).scale(0));
    }
  }
  CHECK(c.design.laser_id == quietest->id);
  CHECK(c.feasible);
  CHECK(c.design.laser_wavelength_nm == quietest->wavelength_nm);
}

namespace {

// The built-in cameras, lenses and axes with two lasers: the 405 nm StingRay at 2 mW (its 45 deg
// fan, 0.1 mm width and 200 mm focus as the catalogue's 40 mW one) and the Z-Laser ZM18 (660 nm,
// 50 mW, 0.2 mm, 250 mm).
catalog::Catalog dim_and_zm18_catalog() {
  const fs::path dir = fs::temp_directory_path() / ("lts_retune_catalog." + std::to_string(::getpid()));
  fs::create_directories(dir);
  for (const char* f : {"cameras.toml", "lenses.toml", "axes.toml"})
    fs::copy_file(fs::path(LTS_SOURCE_DIR) / "catalog/data" / f, dir / f, fs::copy_options::overwrite_existing);
  {
    std::ofstream out(dir / "lasers.toml");
    out << "[[laser]]\nid = \"test-405-dim\"\nvendor = \"Test\"\nmodel = \"StingRay 405 nm at 2 mW\"\n"
           "wavelength_nm = 405\nfan_deg = 45\npower_mw = 2\nlaser_class = \"3B\"\nline_width_mm = 0.1\n"
           "working_distance_mm = 200\nsource = \"test\"\nunverified = true\n\n"
           "[[laser]]\nid = \"zlaser-zm18-660-50-45\"\nvendor = \"Z-Laser\"\nmodel = \"ZM18 660 nm 50 mW\"\n"
           "wavelength_nm = 660\nfan_deg = 45\npower_mw = 50\nlaser_class = \"3B\"\nline_width_mm = 0.2\n"
           "working_distance_mm = 250\nsource = \"test\"\nunverified = true\n";
  }
  catalog::Catalog dev = catalog::Catalog::load_dir(dir);
  fs::remove_all(dir);
  return dev;
}

}  // namespace

// The pair tuned again after a re-choice (DESIGN.md "Choosing the laser", "Tuned again"). A
// catalogue of two lasers: the 405 nm StingRay at 2 mW (a dim line; its 45 deg fan, 0.1 mm width and
// 200 mm focus as the catalogue's 40 mW one) and the Z-Laser ZM18 (660 nm, 50 mW). The Photonfocus
// 3D03 with the LM16HC is sized with the dim 405 nm line (the quieter at the sized geometry);
// NLopt, tuning for its 301 us exposure, takes the standoff out to ~388 mm, where the blur limit
// (0.5 py / exposure, ~1660 Hz) binds; there the ZM18 is the quieter and is chosen again. Its own
// exposure (~18.5 us) frees the frame rate up to the camera's readout at the design's rows: a
// design kept at the dim laser's frame rate (only capped for the new laser, not tuned for it) scans
// at less than half the speed it could. Checked by hand at the reported design: the laser's
// height, its light budget's exposure at the reported standoff (calc::light_budget, the camera
// equation), the best frame rate (readout at the rows, blur limit, axis, L a / 2) and the cycle
// time L / v + 2 v / a.
TEST_CASE("run_design: a re-chosen laser's design is tuned again for it, its frame rate and cycle by hand") {
  const catalog::Catalog dev = dim_and_zm18_catalog();
  const optimize::DesignRequest q = photonfocus_3d03_request();
  const optimize::DesignReport r = optimize::run_design(blade(), dev, q);
  REQUIRE(r.ranked.size() == 1);
  const optimize::Candidate& c = r.ranked[0];
  REQUIRE(c.feasible);
  REQUIRE(c.verified);
  // The re-choice happened: sized with the dim laser, ranked with the ZM18.
  const optimize::Devices devices = optimize::resolve_devices(dev, q);
  const optimize::Pair pair{&dev.camera(q.camera_ids[0]), &dev.lens(q.lens_ids[0])};
  const std::optional<optimize::Sized> sized = optimize::choose_laser(pair, devices.lasers, devices.axes, r.part, q);
  REQUIRE(sized);
  REQUIRE(sized->laser->id == "test-405-dim");
  REQUIRE(c.design.laser_id == "zlaser-zm18-660-50-45");
  const catalog::Laser& laser = dev.laser(c.design.laser_id);
  const catalog::Camera& cam = *pair.camera;
  const double d = c.design.standoff_mm, f = pair.lens->f_mm;
  // A laser hung as size_pair hangs it (the fan covering 1.1 x the width, its focus distance, or
  // 50 mm above the part's top), and its light budget at the reported standoff at the aperture the
  // pair is sized with (the sizing fixes it: choose_aperture at the sized design).
  const double wz = r.part.working_point_mm.z();
  auto height = [&](const catalog::Laser& l) {
    return std::max({0.55 * r.part.width_x_mm / std::tan(0.5 * l.fan_deg * M_PI / 180) + (wz - r.part.target_z_min_mm),
                     l.working_distance_mm, r.part.table_bounds.max().z() - wz + 50});
  };
  auto exposure = [&](const catalog::Laser& l) {
    const optimize::Sizing s = optimize::size_pair(optimize::with_laser(pair, &l), &l, sized->axis, r.part, q);
    REQUIRE(s.design);
    calc::LightBudgetInput in;
    in.laser_power_mw = l.power_mw;
    in.fan_deg = l.fan_deg;
    in.laser_distance_mm = height(l);
    in.line_width_mm = l.line_width_mm;  // at or beyond its focus: the focused width
    in.wavelength_nm = l.wavelength_nm;
    in.f_number = optimize::choose_aperture(*s.design, pair, r.part).f_number;
    in.magnification = f / (d - f);
    in.pixel_um = cam.pixel_um;
    in.quantum_efficiency = cam.quantum_efficiency_at(l.wavelength_nm).value_or(calc::kDefaultQuantumEfficiency);
    in.full_well_e = cam.full_well_e.value_or(calc::kDefaultFullWellE);
    return calc::light_budget(in).exposure_us;
  };
  CHECK(c.design.laser_height_mm == doctest::Approx(height(laser)).epsilon(1e-12).scale(0));
  const double exposure_us = exposure(laser);
  CHECK(c.design.exposure_us == doctest::Approx(exposure_us).epsilon(1e-9).scale(0));
  // The best frame rate at the design's rows: the camera's readout, the blur limit
  // speed x exposure <= py / 2 (fps <= 0.5 / exposure), the axis' speed / py, sqrt(L a / 2) / py.
  const catalog::Axis& axis = dev.axis(c.design.axis_id);
  const double py = *q.py_mm;
  const double fps = std::min({cam.max_frame_rate_hz(c.design.roi_rows), 0.5e6 / exposure_us, axis.max_speed / py,
                               std::sqrt(r.part.length_y_mm * axis.max_accel / 2) / py});
  MESSAGE("standoff " << d << " mm, tilt " << c.design.tilt_deg << " deg, rows " << c.design.roi_rows << ", exposure "
                      << exposure_us << " us, fps " << c.design.frame_rate_hz << " (by hand " << fps << ")");
  CHECK(c.design.frame_rate_hz == doctest::Approx(fps).epsilon(1e-9).scale(0));
  // The dim laser's blur limit at this standoff, which a design not tuned for the ZM18 would keep:
  // less than half of it.
  CHECK(fps > 2 * 0.5e6 / exposure(*sized->laser));
  CHECK(c.design.speed_mm_s == doctest::Approx(py * fps).epsilon(1e-9).scale(0));
  const double v = py * fps;
  CHECK(c.verified->cycle_time_s == doctest::Approx(r.part.length_y_mm / v + 2 * v / axis.max_accel).epsilon(1e-6).scale(0));
  CHECK(sim::within_max(c.verified->ps_z_mm, q.pz_mm));
  CHECK(sim::within_min(c.verified->coverage, q.coverage_min));
}

// The re-tune of a design verified without refinement (fill's, or --no-refine): its geometry kept,
// the frame rate the closed form's for the new laser (size_pair's rule, finalize_design: the
// camera's rate at the rows and the blur limit of the laser's exposure, the speed within the axis;
// no acceleration optimum), then verified. The blade's 3D03 + LM16HC sized with the dim 405 nm line
// at 388 mm (its blur limit), rechosen to the ZM18: its frame rate by hand, higher than the dim
// line's, and the design verified with the ZM18.
TEST_CASE("retune_for_laser: a closed-form design with the re-chosen laser at that laser's frame rate, by hand") {
  const catalog::Catalog dev = dim_and_zm18_catalog();
  optimize::DesignRequest q;
  q.pz_mm = 0.02;
  q.py_mm = 0.1;
  q.refine = false;
  q.camera_ids = {"photonfocus-mv1-d2048x1088-3d03-g2"};
  q.lens_ids = {"kowa-lm16hc"};
  const PlacedPart placed(blade(), q, 0);
  const optimize::Devices devices = optimize::resolve_devices(dev, q);
  const optimize::Pair pair{&dev.camera(q.camera_ids[0]), &dev.lens(q.lens_ids[0])};
  const std::optional<optimize::Sized> sized = optimize::choose_laser(pair, devices.lasers, devices.axes, placed.part, q);
  REQUIRE(sized);
  REQUIRE(sized->laser->id == "test-405-dim");
  const optimize::Evaluator ev{&placed.simulator, &placed.part, &q};
  // The closed-form design as repairs might leave it, moved to where the ZM18 is the quieter (the
  // refined design's geometry of the test above: 388 mm, the least tilt); at the sized geometry
  // the closed form's order holds and nothing is chosen again.
  optimize::Design moved = *sized->sizing.design;
  moved.standoff_mm = 388.0;
  moved.tilt_deg = q.tilt_min_deg;
  moved.side = +1;  // the screen's side for this pair (the root platform hides the root from the other)
  optimize::Candidate c = optimize::refine_pair(sized->pair, sized->sizing, sized->axis, ev, &moved);
  REQUIRE(c.feasible);
  c.stripe = optimize::stripe_figures(c.pair, c.design, sized->laser, c.verified->ps_z_mm, q, placed.part);
  c.price_eur = sized->price;
  const catalog::Axis* axis = sized->axis;
  REQUIRE(axis);
  const std::optional<optimize::Rechoice> r =
      optimize::rechoose_laser(c, sized->laser, axis, devices.lasers, placed.part, q, false);
  REQUIRE(r);
  REQUIRE(r->laser->id == "zlaser-zm18-660-50-45");
  const optimize::Candidate t = optimize::retune_for_laser(*r, c.design, axis, ev);
  REQUIRE(t.verified);
  CHECK(t.design.laser_id == r->laser->id);
  CHECK(t.design.standoff_mm == c.design.standoff_mm);
  CHECK(t.design.tilt_deg == c.design.tilt_deg);
  CHECK(t.design.roi_rows == c.design.roi_rows);
  CHECK(t.nlopt_evals == 0);
  // The ZM18's exposure at the standoff: its sizing's (the same standoff: the closed form's is the
  // laser's own), by calc::light_budget at the sizing's aperture; the frame rate and speed by hand.
  const catalog::Laser& l = *r->laser;
  const double d = t.design.standoff_mm, f = pair.lens->f_mm;
  const double wz = placed.part.working_point_mm.z();
  calc::LightBudgetInput in;
  in.laser_power_mw = l.power_mw;
  in.fan_deg = l.fan_deg;
  in.laser_distance_mm = std::max({0.55 * placed.part.width_x_mm / std::tan(0.5 * l.fan_deg * M_PI / 180) +
                                       (wz - placed.part.target_z_min_mm),
                                   l.working_distance_mm, placed.part.table_bounds.max().z() - wz + 50});
  in.line_width_mm = l.line_width_mm;
  in.wavelength_nm = l.wavelength_nm;
  in.f_number = optimize::choose_aperture(*r->sizing.design, r->pair, placed.part).f_number;
  in.magnification = f / (d - f);
  in.pixel_um = pair.camera->pixel_um;
  in.quantum_efficiency = pair.camera->quantum_efficiency_at(l.wavelength_nm).value_or(calc::kDefaultQuantumEfficiency);
  in.full_well_e = pair.camera->full_well_e.value_or(calc::kDefaultFullWellE);
  const double exposure_us = calc::light_budget(in).exposure_us;
  CHECK(t.design.exposure_us == doctest::Approx(exposure_us).epsilon(1e-9).scale(0));
  double fps = std::min(pair.camera->max_frame_rate_hz(t.design.roi_rows), 0.5e6 / exposure_us);
  if (*q.py_mm * fps > axis->max_speed) fps = axis->max_speed / *q.py_mm;
  MESSAGE("dim line " << c.design.frame_rate_hz << " Hz, ZM18 " << t.design.frame_rate_hz << " Hz (by hand " << fps << ")");
  CHECK(t.design.frame_rate_hz == doctest::Approx(fps).epsilon(1e-9).scale(0));
  CHECK(t.design.frame_rate_hz > 1.5 * c.design.frame_rate_hz);
  CHECK(t.design.speed_mm_s == doctest::Approx(*q.py_mm * fps).epsilon(1e-9).scale(0));
  // Its stripe figures and price are the ZM18's at its verified ps_z.
  const calc::WorkingPointNoise own = optimize::stripe_figures(t.pair, t.design, r->laser, t.verified->ps_z_mm, q, placed.part);
  CHECK(t.stripe.sigma_z_mm == own.sigma_z_mm);
  CHECK(t.stripe.sigma_z_mm < c.stripe.sigma_z_mm);
}
