// run_uncertainty: the scene's features on the ideal scan; noise-only trials (trials.cpp), or with
// instance variation (paper 3.3) every trial re-traces a part with a drawn placement.
#include <algorithm>
#include <chrono>
#include <memory>

#include <fmt/format.h>

#include "detail.hpp"
#include "kinds.hpp"
#include "lts/calc/gum.hpp"
#include "lts/uncertainty/kinds.hpp"
#include "lts/uncertainty/uncertainty.hpp"

namespace lts::uncertainty {
namespace detail {
namespace {

using namespace lts::sim;

Mesh placed(const Mesh& mesh, const Placement& p) {
  Mesh out = mesh;
  const Eigen::Isometry3d T = placement_transform(p);
  for (auto& v : out.vertices_mm) v = T * p.scale.cwiseProduct(v);
  return out;
}

// The placement of instance trial t: scale x (1 + N(0, scale_sigma)), translate + N(0, sigma),
// rotate + N(0, sigma) (Scene::instance).
Placement instance_placement(const Scene& scene, std::uint64_t seed, std::size_t t) {
  const InstanceVariation& iv = scene.instance;
  const std::uint64_t ki = stream_key(seed, t, NoiseStream::instance);
  Placement pl = scene.part;
  pl.scale *= 1.0 + iv.scale_sigma * normal_deviate(ki, 0);
  for (int a = 0; a < 3; ++a) {
    pl.translate_mm[a] += iv.translate_sigma_mm[a] * normal_deviate(ki, 1 + a);
    pl.rotate_deg[a] += iv.rotate_sigma_deg[a] * normal_deviate(ki, 4 + a);
  }
  return pl;
}

// The instance trials, one after another (each scan uses every thread). The ideal values and the
// "not enough data" verdicts come from the nominal scan (eng0).
class InstanceTrials {
 public:
  InstanceTrials(const Simulator& sim, const ScanResult& ideal, const std::vector<CameraModel>& cameras,
                 const LaserModel& laser, const Trajectory& trajectory, const Scene& scene, const McOptions& opt,
                 const std::vector<FeatureReference>& refs, const std::vector<std::pair<int, int>>& groups,
                 const std::vector<char>& active, std::size_t n_quantities)
      : values(n_quantities), sim_(sim), cameras_(cameras), laser_(laser), trajectory_(trajectory), scene_(scene),
        opt_(opt), refs_(refs), groups_(groups), active_(active), out_(n_quantities) {
    for (const auto& f : scene.fixtures) {
      PartUnits units = f.units;
      units.deflection_mm /= f.placement.scale.cwiseAbs().maxCoeff();  // in the scaled fixture, as prepare_scene
      fixtures_.push_back(placed(load_part(f.mesh, units), f.placement));
    }
    samples_part = samples_in_part(sim, scene.part);
    radius_ = sample_radius(ideal);
    if (!samples_part.empty() && radius_ > 0 && opt.sample_std_trials > 0)
      grid_ = std::make_unique<SampleGrid>(samples_part, radius_);
    acc.init(samples_part.size());
    so_.coverage = false;
    so_.clearance = false;
    so_.frame_stride = opt.frame_stride;
    so_.samples_override = opt.samples_override;
    so_.physics_noise = &scene.noise;  // the physics model: each point's sigma made by the scan
  }

  // Runs trials values[0].size() .. t1 - 1.
  void run_to(std::size_t t1) {
    for (std::size_t t = values[0].size(); t < t1; ++t) {
      const Placement pl = instance_placement(scene_, opt_.seed, t);
      Simulator st(sim_.part_cad(), pl, fixtures_, scene_.coverage, opt_.threads);
      ScanResult scan = st.scan(cameras_, laser_, trajectory_, scene_.housing, so_);
      const bool with_samples = t < opt_.sample_std_trials;
      const PointModel m = build_point_model(sim_.part_cad(), scan, scene_.part, pl, cameras_, laser_, trajectory_,
                                             with_samples ? samples_part : std::vector<Eigen::Vector3d>{},
                                             with_samples ? grid_.get() : nullptr, radius_);
      Engine eng(m, scene_.features, refs_, groups_, scene_.noise);
      eng.set_active(active_);
      eng.trial(opt_.seed, t, s_, out_.data());
      for (std::size_t q = 0; q < out_.size(); ++q) values[q].push_back(out_[q]);
      if (with_samples) sample_trial(m, t);
    }
  }

  std::vector<std::vector<double>> values;  // [quantity][trial]
  std::vector<Eigen::Vector3d> samples_part;
  SampleAccum acc;

 private:
  // The deviation of trial t's points from their CAD triangle planes (the same noise draw as the
  // trial).
  void sample_trial(const PointModel& m, std::size_t t) {
    NoiseModel tn(scene_.noise);
    tn.set_point_sigma(m.sigma_v_px);
    std::vector<Eigen::Vector3d> D;
    frame_offsets_into(tn, m.M_part_from_rig, m.velocity_rig_mm_s, opt_.seed, t, D);
    const NoiseModel::PointSampler draw = tn.point_sampler(NoiseModel::keys(opt_.seed, t));
    for (std::size_t i = 0; i < m.ideal_mm.size(); ++i) {
      const int smp = m.sample[i];
      if (smp < 0) continue;
      const double a = draw(i);
      const double d = m.normal[i].dot(m.ideal_mm[i] + m.dp_dv_mm[i] * a + D[m.frame[i]]) - m.plane_d_mm[i];
      acc.s1[smp] += d, acc.s2[smp] += d * d, acc.n[smp] += 1;
      if (t == 0) acc.points[smp] += 1;
    }
  }

  const Simulator& sim_;
  const std::vector<CameraModel>& cameras_;
  const LaserModel& laser_;
  const Trajectory& trajectory_;
  const Scene& scene_;
  const McOptions& opt_;
  const std::vector<FeatureReference>& refs_;
  const std::vector<std::pair<int, int>>& groups_;
  const std::vector<char>& active_;
  std::vector<Mesh> fixtures_;
  double radius_ = 0;
  std::unique_ptr<SampleGrid> grid_;
  ScanOptions so_;
  Scratch s_;
  std::vector<double> out_;
};

}  // namespace
}  // namespace detail

UncertaintyResult run_uncertainty(const sim::Simulator& sim, const sim::ScanResult& ideal,
                                  const std::vector<sim::CameraModel>& cameras, const sim::LaserModel& laser,
                                  const sim::Trajectory& trajectory, const sim::Scene& scene,
                                  const McOptions& opt) {
  using namespace detail;
  if (scene.features.empty())
    throw sim::InputError(fmt::format("{}: the scene names no [[feature]]", scene.file.string()));
  check_features(scene);
  const sim::Mesh& cad = sim.part_cad();
  std::vector<FeatureReference> refs;
  std::vector<std::pair<int, int>> groups;
  for (const auto& f : scene.features) {
    refs.push_back(feature_reference(cad, f));
    groups.emplace_back(cad.group_index(f.group), kind_of(f).needs_group2 ? cad.group_index(f.group2) : -1);
  }
  const PointModel nominal = make_point_model(sim, ideal, scene.part, cameras, laser, trajectory);
  if (!(opt.instance_variation && scene.instance.any()))
    return run_trials(nominal, scene.features, refs, groups, scene.noise, opt);

  UncertaintyResult res;
  res.seed = opt.seed;
  res.instance_variation = true;
  res.adaptive = opt.adaptive;
  res.coverage_probability = opt.coverage_probability;
  Engine eng0(nominal, scene.features, refs, groups, scene.noise);
  init_features(res, scene.features, eng0);
  const std::vector<char> active = active_of(res, eng0);
  eng0.set_active(active);
  res.points_per_trial = eng0.points_per_trial();
  InstanceTrials run(sim, ideal, cameras, laser, trajectory, scene, opt, refs, groups, active, eng0.n_quantities());
  const auto t0 = std::chrono::steady_clock::now();
  in_arena(opt.threads, [&] {
    if (opt.adaptive) {
      run_adaptive(res, eng0, run.values, opt, [&](std::size_t t1) { run.run_to(t1); });
    } else {
      res.trials = std::max(opt.trials, calc::gum::min_trials(opt.coverage_probability));
      run.run_to(res.trials);
    }
  });
  res.seconds = seconds_since(t0);
  res.trials_per_s = res.seconds > 0 ? double(res.trials) / res.seconds : 0.0;
  finish_features(res, run.values, eng0, opt);
  finish_samples(res, run.samples_part, run.acc);
  return res;
}

}  // namespace lts::uncertainty
