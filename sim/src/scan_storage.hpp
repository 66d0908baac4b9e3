#pragma once
// The storage stage of a scan (private to lts_sim): the blocks behind ScanArray, one frame's
// output buffers (FrameToken) and the scan's output arrays they are appended to in frame order
// (ScanOutput). Defined in scan_storage.cpp.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <type_traits>
#include <vector>

#if defined(__SSE2__) && defined(__x86_64__)
#include <emmintrin.h>
#endif

#include "lts/sim/simulator.hpp"

namespace lts::sim::detail {

static_assert(sizeof(Observation) == 56, "simulator.hpp documents 56-byte observations");

// Storage for scan arrays. Blocks of 16 MB and more are mapped in 2 MB pages where the kernel
// grants them (madvise MADV_HUGEPAGE): a first scan faults once per 2 MB, not once per 4 KB.
// Freed ones are kept (at most kScanStorageKeptBlocks) and handed to the next scan that fits in
// one (a kept block at most 4 times the size asked): its pages are already mapped, so a repeated
// scan (the optimizer, instance-variation Monte Carlo, benchmarks) writes its output without page
// faults.
inline constexpr std::size_t kScanStorageKeptBlocks = 4;
void* scan_storage_allocate(std::size_t bytes, std::size_t& granted_bytes);
void scan_storage_release(void* p, std::size_t bytes) noexcept;

// The scan's own access to a ScanArray's writing side (reserve, raw, set_size).
struct ScanArrayAccess {
  template <class T>
  static void reserve(ScanArray<T>& a, std::size_t n) { a.reserve(n); }
  template <class T>
  static T* raw(ScanArray<T>& a) noexcept { return a.raw(); }
  template <class T>
  static void set_size(ScanArray<T>& a, std::size_t n) noexcept { a.set_size(n); }
};

// Copies n T (plain data, a multiple of 8 bytes, 8-byte aligned) to dst with non-temporal stores
// where SSE2 has them: the scan's output (hundreds of MB, read again only by later passes) goes
// to memory without first being read into the cache. Fenced, so the pipeline's hand-over
// publishes it.
template <class T>
void stream_copy(const T* src, std::size_t n, T* dst) {
  static_assert(std::is_trivially_destructible_v<T>);  // plain data (Eigen types are, without being "trivially copyable")
#if defined(__SSE2__) && defined(__x86_64__)
  static_assert(sizeof(T) % 8 == 0 && alignof(T) >= 8);
  const char* s = reinterpret_cast<const char*>(src);
  char* d = reinterpret_cast<char*>(dst);
  std::size_t bytes = n * sizeof(T);
  auto put8 = [&] {
    long long bits;
    std::memcpy(&bits, s, 8);
    _mm_stream_si64(reinterpret_cast<long long*>(d), bits);
    s += 8, d += 8, bytes -= 8;
  };
  if (bytes >= 8 && reinterpret_cast<std::uintptr_t>(d) % 16 != 0) put8();
  for (; bytes >= 16; s += 16, d += 16, bytes -= 16)
    _mm_stream_si128(reinterpret_cast<__m128i*>(d), _mm_loadu_si128(reinterpret_cast<const __m128i*>(s)));
  if (bytes >= 8) put8();
  _mm_sfence();
#else
  std::uninitialized_copy(src, src + n, dst);
#endif
}

// One frame in flight through the pipeline: its observations and per-point resolution values,
// traced in parallel (FrameTracer), then appended in frame order (ScanOutput).
struct FrameToken {
  std::size_t fi = 0;  // index into the simulated frames
  std::vector<Observation> obs;
  std::vector<double> px;  // squared X spacing to the next column of the same profile
  std::vector<double> pz;  // |dZ_rig / dv| at each point (finite only)
  std::vector<float> sv, sz;  // the physics noise model's sigma_v (px), sigma_z (mm) per observation (ScanOptions::physics_noise)
  std::size_t rays = 0, occluded_laser = 0, occluded_camera = 0, outside_view = 0, out_of_focus = 0;
  std::size_t refined_rays = 0;  // of rays: traced by the fan's refinement
  double rolling_skew_max_mm = 0;  // rolling shutter: the frame's largest row-time shift
};

// The scan's output while frames are appended: the observations (into the ScanResult), the
// per-point ps_x / ps_z values, each simulated frame's first observation, and the ray counts
// (into the Metrics). reserve and append run between or in frame order; write in parallel. With
// the physics sigma, append also appends the frame's sigmas to the ScanResult's vectors (reserved
// for the upper bound: the one copy of them, made in order, 8 bytes a point).
class ScanOutput {
  ScanResult& result_;
  bool sigma_;  // with the physics noise model's sigmas (FrameToken sv, sz)
  std::size_t n_obs_ = 0, n_px_ = 0, n_pz_ = 0;

 public:
  struct Slot {  // a frame's place in the output
    FrameToken* token = nullptr;
    std::size_t obs = 0, px = 0, pz = 0;  // output offsets
  };
  ScanOutput(ScanResult& result, std::size_t n_frames, bool sigma = false)
      : result_(result), sigma_(sigma), frame_start(n_frames + 1, 0) {}
  // Capacity for `points` more observations (and values) after those appended.
  void reserve(std::size_t points) {
    ScanArrayAccess::reserve(result_.observations, n_obs_ + points);
    ScanArrayAccess::reserve(px, n_px_ + points);
    ScanArrayAccess::reserve(pz, n_pz_ + points);
    if (sigma_) {
      result_.sigma_v_px.reserve(n_obs_ + points);
      result_.sigma_z_mm.reserve(n_obs_ + points);
    }
  }
  // The next frame in order (token t): its offsets, frame_start and the ray counts.
  Slot append(FrameToken* t);
  // Copies the frame's buffers into place (non-temporal stores).
  void write(const Slot& slot);
  // The arrays' sizes: what was appended (no frame is being written).
  void finish();

  ScanArray<double> px, pz;               // see FrameToken
  std::vector<std::size_t> frame_start;  // observation offsets per simulated frame, and the end
};

}  // namespace lts::sim::detail
